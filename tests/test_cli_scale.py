"""End to end: `arcade-cli generate` and `arcade-cli scale` on the built-in demos, read back
with the official ROS 2 MCAP reader, and their bad-input handling."""

import json
import os
import pathlib
import struct
import subprocess

import pytest
from mcap_ros2.reader import read_ros2_messages


def run(cli, *args, **kw):
    return subprocess.run([cli, *map(str, args)], check=False, capture_output=True, text=True, **kw)


def episodes(path):
    out = []
    for m in read_ros2_messages(str(path), topics=["/arcade/episode"]):
        out.append(json.loads(m.ros_msg.data))
    return out


@pytest.fixture(scope="module")
def demo(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("demo") / "reach.mcap"
    r = run(cli, "demo", "--task", "reach", "-o", d)
    assert r.returncode == 0, r.stderr
    return d


def test_generate_writes_candidates_that_keep_the_key_poses(cli, demo, tmp_path):
    out = tmp_path / "cand.mcap"
    r = run(cli, "generate", demo, "-n", "4", "--seed", "5", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "candidates planned" in r.stdout
    eps = episodes(out)
    # The demonstration first (role original), then the candidates.
    assert eps[0]["role"] == "original" and eps[0]["id"] == "reach-ar"
    eps = eps[1:]
    assert 1 <= len(eps) <= 4
    demo_keys = episodes(demo)[0]["key_pose_indices"]
    for e in eps:
        assert e["source"] == "generated" and e["parent"] == "reach-ar" and e["seed"] == 5
        assert len(e["key_pose_indices"]) == len(demo_keys)
        assert set(demo_keys) <= set(e["waypoint_indices"])
    # Same seed, same file contents.
    again = tmp_path / "again.mcap"
    assert run(cli, "generate", demo, "-n", "4", "--seed", "5", "-o", again).returncode == 0
    a = [list(m.ros_msg.position) for m in read_ros2_messages(str(out), topics=["/joint_states"])]
    b = [list(m.ros_msg.position) for m in read_ros2_messages(str(again), topics=["/joint_states"])]
    assert a == b


def test_scale_on_the_embedded_default_marks_roles(cli, tmp_path):
    out = tmp_path / "scale.mcap"
    r = run(
        cli,
        "scale",
        "--beta",
        "1.05",
        "--task",
        "reach",
        "--target",
        "3",
        "--review-count",
        "6",
        "-o",
        out,
    )
    assert r.returncode == 0, r.stderr
    assert "rule-based reviewer" in r.stderr  # says which rule formed the accepted set
    eps = episodes(out)
    roles = [e["role"] for e in eps]
    assert roles[0] == "original"
    n_acc = roles.count("accepted")
    assert 2 <= n_acc <= 6
    assert roles.count("scaled") == 3
    assert roles == ["original"] + ["accepted"] * n_acc + ["scaled"] * 3
    scaled = [e["candidate_index"] for e in eps if e["role"] == "scaled"]
    assert scaled == sorted(scaled) and min(scaled) >= 6
    info = json.loads(run(cli, "inspect", out, "--json").stdout)
    assert info["meta"]["beta"] == 1.05
    assert info["meta"]["extra"]["counts"] == {"original": 1, "accepted": n_acc, "scaled": 3}
    # Two threads or one: the same file contents.
    one = tmp_path / "one.mcap"
    r = run(
        cli,
        "scale",
        "--beta",
        "1.05",
        "--task",
        "reach",
        "--target",
        "3",
        "--review-count",
        "6",
        "--threads",
        "1",
        "-o",
        one,
    )
    assert r.returncode == 0, r.stderr
    a = [list(m.ros_msg.position) for m in read_ros2_messages(str(out), topics=["/joint_states"])]
    b = [list(m.ros_msg.position) for m in read_ros2_messages(str(one), topics=["/joint_states"])]
    assert a == b


def test_scale_with_an_accepted_file(cli, demo, tmp_path):
    cand = tmp_path / "cand.mcap"
    assert run(cli, "generate", demo, "-n", "4", "-o", cand).returncode == 0
    out = tmp_path / "scale.mcap"
    r = run(
        cli,
        "scale",
        "--beta",
        "1.05",
        "--demo",
        demo,
        "--accepted",
        cand,
        "--target",
        "2",
        "-o",
        out,
    )
    assert r.returncode == 0, r.stderr
    eps = episodes(out)
    # Scaled candidates start after the reviewed ones of the same seed.
    assert min(e["candidate_index"] for e in eps if e["role"] == "scaled") >= 4


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--beta", "0"], "--beta 0 must be"),
        (["--beta", "nan"], "--beta NaN must be"),
        (["--target", "0"], "--target must be at least 1"),
        (["--task", "juggle"], "juggle"),
        (["--demo", "missing.mcap"], "missing.mcap"),
    ],
)
def test_scale_bad_input_exits_2_before_any_work(cli, tmp_path, args, needle):
    out = tmp_path / "scale.mcap"
    r = run(cli, "scale", *args, "-o", out, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and "panicked" not in r.stderr, r.stderr
    assert not out.exists()


def test_scale_refuses_an_accepted_set_of_other_joints(cli, demo, tmp_path):
    # A dataset of the arm_with_torso group is not an accepted set for an arm demo.
    bag = tmp_path / "k.bag.mcap"
    other = tmp_path / "other.mcap"
    assert (
        run(
            cli,
            "demo",
            "--task",
            "reach",
            "--source",
            "kinesthetic",
            "--save-bag",
            bag,
            "-o",
            tmp_path / "k.mcap",
        ).returncode
        == 0
    )
    r = run(cli, "import", bag, "--group", "arm_with_torso", "-o", other)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "scale.mcap"
    r = run(cli, "scale", "--demo", demo, "--accepted", other, "-o", out)
    assert r.returncode == 2
    assert "the accepted set has joints" in r.stderr and str(other) in r.stderr
    assert not out.exists()


def test_generate_from_a_demo_in_collision_is_a_clear_error(cli, demo, tmp_path):
    scene = tmp_path / "wall.yaml"
    scene.write_text(
        "name: wall\nframe: base_link\nobjects:\n"
        "  - name: wall\n    shape: {type: box, size: [2.0, 2.0, 2.0]}\n    position: [0.6, 0.0, 0.9]\n"
    )
    out = tmp_path / "c.mcap"
    r = run(cli, "generate", demo, "--scene", scene, "-o", out)
    assert r.returncode == 2
    assert "in collision" in r.stderr and "wall" in r.stderr
    assert not out.exists()


def write_box_stl(path, size):
    """A closed box as binary STL (12 triangles), centred on the origin."""
    hx, hy, hz = (s / 2 for s in size)
    v = [(x, y, z) for x in (-hx, hx) for y in (-hy, hy) for z in (-hz, hz)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    out = bytearray(b"box".ljust(80, b" ") + struct.pack("<I", len(faces)))
    for f in faces:
        out += struct.pack("<3f", 0, 0, 0)
        for i in f:
            out += struct.pack("<3f", *v[i])
        out += b"\0\0"
    path.write_bytes(bytes(out))


def test_generate_resolves_package_meshes_with_package_dir(cli, demo, tmp_path):
    """A URDF whose gripper collides as a package:// STL mesh: --package-dir finds it; without it
    the error is one line naming the mesh, and no output is written."""
    root = pathlib.Path(__file__).resolve().parents[1]
    urdf = (root / "crates/arcade-core/assets/fetch.urdf").read_text()
    box = '<geometry><box size="0.124 0.1282 0.0816"/></geometry>\n    </collision>'
    assert urdf.count(box) == 1
    mesh = '<geometry><mesh filename="package://grip_pkg/meshes/gripper.stl"/></geometry>\n    </collision>'
    mesh_urdf = tmp_path / "fetch_mesh.urdf"
    mesh_urdf.write_text(urdf.replace(box, mesh))
    (tmp_path / "pkgs/grip_pkg/meshes").mkdir(parents=True)
    write_box_stl(tmp_path / "pkgs/grip_pkg/meshes/gripper.stl", (0.124, 0.1282, 0.0816))
    env = {k: v for k, v in os.environ.items() if k != "ROS_PACKAGE_PATH"}

    out = tmp_path / "cand.mcap"
    args = ["generate", demo, "-n", "2", "--seed", "3", "--urdf", mesh_urdf, "-o", out]
    r = run(cli, *args, env=env)
    assert r.returncode == 2, r.stderr
    errors = [line for line in r.stderr.splitlines() if line.startswith("error")]
    assert len(errors) == 1 and "package://grip_pkg/meshes/gripper.stl" in errors[0], r.stderr
    assert "panicked" not in r.stderr
    assert not out.exists()

    r = run(cli, *args, "--package-dir", tmp_path / "pkgs", env=env)
    assert r.returncode == 0, r.stderr
    eps = episodes(out)
    assert len(eps) >= 2 and eps[0]["role"] == "original"
    # NAME=DIR maps one package directly.
    out2 = tmp_path / "cand2.mcap"
    r = run(cli, *args[:-1], out2, "--package-dir", f"grip_pkg={tmp_path / 'pkgs/grip_pkg'}", env=env)
    assert r.returncode == 0, r.stderr
    a = [list(m.ros_msg.position) for m in read_ros2_messages(str(out), topics=["/joint_states"])]
    b = [list(m.ros_msg.position) for m in read_ros2_messages(str(out2), topics=["/joint_states"])]
    assert a == b
    # The candidates file keeps the mesh URDF: `scale --demo` on it needs the package too.
    scaled = tmp_path / "scale.mcap"
    scale_args = ["scale", "--demo", out, "--target", "2", "--max-candidates", "30", "-o", scaled]
    r = run(cli, *scale_args, env=env)
    assert r.returncode == 2 and "package://grip_pkg/meshes/gripper.stl" in r.stderr, r.stderr
    assert not scaled.exists()
    r = run(cli, *scale_args, "--package-dir", tmp_path / "pkgs", env=env)
    assert r.returncode == 0, r.stderr
    assert any(e.get("role") == "original" for e in episodes(scaled))
    # And so does `review`.
    reviewed = tmp_path / "reviewed.mcap"
    review_args = ["review", "--auto", out, "-o", reviewed]
    r = run(cli, *review_args, env=env)
    assert r.returncode == 2 and "package://grip_pkg/meshes/gripper.stl" in r.stderr, r.stderr
    assert "panicked" not in r.stderr
    assert not reviewed.exists()
    r = run(cli, *review_args, "--package-dir", tmp_path / "pkgs", env=env)
    assert r.returncode == 0, r.stderr
    assert episodes(reviewed)[0]["role"] == "original"
