"""arcade.review: the browser review's server API from Python, and the rule-based reviewer."""

import json
import pathlib
import subprocess
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest

import arcade
from arcade import _native
from arcade import review as rv

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def files(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("review")
    demo, cands = d / "demo.mcap", d / "candidates.mcap"
    subprocess.run([cli, "demo", "--task", "reach", "--seed", "2", "-o", demo], check=True)
    subprocess.run(
        [cli, "generate", demo, "-n", "4", "--seed", "5", "-o", cands],
        check=True,
        capture_output=True,
    )
    return demo, cands


def with_bad_candidates(cands, out):
    """The candidates plus two bad ones: a joint jump and a detour of the end effector."""
    data = arcade.load_dataset(cands)
    # Candidates only: without the demonstration (role original) `generate` writes first.
    natives = [e for e in data.to_native() if e.meta["role"] != "original"]
    base = natives[0]
    joints = np.array(base.joints)
    mid = len(joints) // 2
    joints[mid, 0] += 0.5
    ee = np.array(base.ee_poses)
    detour = ee.copy()
    n = len(ee)
    detour[n // 4 : 3 * n // 4, 2, 3] += 0.25
    extra = []
    for suffix, j, p in [("jump", joints, ee), ("detour", np.array(base.joints), detour)]:
        meta = dict(base.meta)
        meta["id"] = f"{meta['id']}-{suffix}"
        extra.append(
            arcade.Demonstration(
                meta,
                base.joint_names,
                base.times_s,
                j,
                p,
                base.gripper_closed,
                base.finger_opening_m,
            )
        )
    arcade.write_dataset(out, natives + extra, meta=data.meta, urdf=data.urdf)
    return [e.meta["id"] for e in natives + extra]


def test_auto_review_rejects_with_reasons_and_writes_the_accepted(files, tmp_path):
    demo, cands = files
    mixed = tmp_path / "mixed.mcap"
    ids = with_bad_candidates(cands, mixed)
    out = tmp_path / "auto.mcap"
    report = rv.auto_review(mixed, out, demo)
    verdicts = {v["id"]: v["verdict"] for v in report["verdicts"]}
    assert list(verdicts) == ids
    jump, detour = verdicts[ids[-2]], verdicts[ids[-1]]
    assert not jump["accepted"]
    assert any("a joint jumps" in r for r in jump["reasons"]), jump["reasons"]
    assert not detour["accepted"]
    assert any("departs from the demo" in r for r in detour["reasons"]), detour["reasons"]
    accepted = [i for i in ids if verdicts[i]["accepted"]]
    assert report["accepted"] == len(accepted) >= 1
    written = arcade.load_dataset(out)
    assert [e.meta["id"] for e in written.episodes][1:] == accepted
    assert written.episodes[0].meta["role"] == "original"
    # A looser jump rule lets the jump through (the threshold is the rule's, not fixed).
    loose = rv.auto_review(mixed, tmp_path / "loose.mcap", demo, joint_step_ratio=20.0)
    jump = {v["id"]: v["verdict"] for v in loose["verdicts"]}[ids[-2]]
    assert not any("a joint jumps" in r for r in jump["reasons"]), jump["reasons"]
    with pytest.raises(TypeError, match="path_ration"):
        rv.auto_review(mixed, out, demo, path_ration=2.0)
    with pytest.raises(arcade.InputError, match="path_ratio"):
        rv.auto_review(mixed, out, demo, path_ratio=-1.0)


def test_arcade_review_auto_command_prints_why(files, tmp_path, capsys):
    demo, cands = files
    mixed = tmp_path / "mixed.mcap"
    ids = with_bad_candidates(cands, mixed)
    out = tmp_path / "auto.mcap"
    from arcade.cli import main

    assert main(["review", str(mixed), "--demo", str(demo), "-o", str(out), "--auto"]) == 0
    lines = capsys.readouterr().out.splitlines()
    jump = next(line for line in lines if ids[-2] in line)
    assert "rejected" in jump and "a joint jumps" in jump, jump
    assert lines[-1].startswith(f"wrote {out}")
    assert main(["review", str(mixed), "-o", str(out), "--auto"]) == 2
    assert "--demo" in capsys.readouterr().err


def ascii_box_stl(size):
    """A closed box centred on the origin, as ASCII STL text (12 facets)."""
    h = [s / 2 for s in size]
    corner = [(x, y, z) for x in (-h[0], h[0]) for y in (-h[1], h[1]) for z in (-h[2], h[2])]
    # Two triangles per face, corners by their index bits (x: 4, y: 2, z: 1).
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    lines = ["solid box"]
    for a, b, c, d in quads:
        for tri in ((a, b, c), (a, c, d)):
            lines += ["facet normal 0 0 0", "outer loop"]
            lines += [f"vertex {x} {y} {z}" for x, y, z in (corner[i] for i in tri)]
            lines += ["endloop", "endfacet"]
    return "\n".join(lines + ["endsolid box", ""])


def test_review_finds_package_meshes_with_package_dirs(files, cli, tmp_path, capsys, monkeypatch):
    """Candidates whose URDF collides the gripper as a package:// mesh: without package_dirs
    (and no ROS_PACKAGE_PATH) the review fails naming the mesh and writes nothing; with them
    (a folder of packages, or NAME=DIR) it works, from Python and from `arcade review`."""
    demo, _ = files
    urdf = (ROOT / "crates/arcade-core/assets/fetch.urdf").read_text()
    box = '<geometry><box size="0.124 0.1282 0.0816"/></geometry>\n    </collision>'
    assert urdf.count(box) == 1
    uri = "package://grip_pkg/meshes/gripper.stl"
    mesh_urdf = tmp_path / "fetch_mesh.urdf"
    mesh_urdf.write_text(
        urdf.replace(box, f'<geometry><mesh filename="{uri}"/></geometry>\n    </collision>')
    )
    pkgs = tmp_path / "pkgs"
    (pkgs / "grip_pkg/meshes").mkdir(parents=True)
    (pkgs / "grip_pkg/meshes/gripper.stl").write_text(ascii_box_stl((0.124, 0.1282, 0.0816)))
    cands = tmp_path / "mesh_candidates.mcap"
    subprocess.run(
        [
            cli,
            "generate",
            demo,
            "-n",
            "2",
            "--seed",
            "5",
            "--urdf",
            mesh_urdf,
            "--package-dir",
            pkgs,
            "-o",
            cands,
        ],
        check=True,
        capture_output=True,
    )
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    out = tmp_path / "auto.mcap"
    with pytest.raises(arcade.ArcadeError, match=uri):
        rv.auto_review(cands, out, demo)
    assert not out.exists()
    # The browser review opens without the mesh, but its rule-based check cannot run.
    blind = _native.ReviewSession(cands, tmp_path / "browser.mcap", demo=demo)
    assert any(uri in n for n in blind.notes), blind.notes

    report = rv.auto_review(cands, out, demo, package_dirs=[pkgs])
    assert report["reviewed"] == 2
    assert arcade.load_dataset(out).episodes[0].meta["role"] == "original"
    named = rv.auto_review(
        cands, tmp_path / "named.mcap", demo, package_dirs=[f"grip_pkg={pkgs / 'grip_pkg'}"]
    )
    assert [v["verdict"] for v in named["verdicts"]] == [v["verdict"] for v in report["verdicts"]]
    with pytest.raises(TypeError, match="list of folders"):
        rv.auto_review(cands, out, demo, package_dirs=str(pkgs))
    session = _native.ReviewSession(
        cands, tmp_path / "browser2.mcap", demo=demo, package_dirs=[str(pkgs)]
    )
    assert session.counts() == (2, 0, 0)
    assert not any(uri in n for n in session.notes), session.notes

    from arcade.cli import main

    cmd = ["review", str(cands), "--demo", str(demo), "-o", str(tmp_path / "cmd.mcap"), "--auto"]
    assert main(cmd) == 2
    assert uri in capsys.readouterr().err
    assert main([*cmd, "--package-dir", str(pkgs)]) == 0


def request(url, body=None, ctype="application/json"):
    data = (
        None if body is None else (body if isinstance(body, bytes) else json.dumps(body).encode())
    )
    req = urllib.request.Request(url, data=data, method="GET" if data is None else "POST")
    if data is not None:
        req.add_header("Content-Type", ctype)
    try:
        with urllib.request.urlopen(req, timeout=20) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def test_review_server_from_python(files, tmp_path):
    demo, cands = files
    out = tmp_path / "accepted.mcap"
    urls, result = [], {}

    def run():
        result["report"] = rv.review(cands, out, demo, on_url=urls.append)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    for _ in range(200):
        if urls:
            break
        t.join(0.05)
    (url,) = urls
    status, session = request(url + "api/session")
    assert status == 200
    assert session["counts"] == {"total": 4, "decided": 0, "accepted": 0}
    assert "table" in [o["name"] for o in session["scene"]["objects"]]
    status, cand = request(url + "api/candidates/1")
    assert status == 200 and len(cand["poses"]) == len(cand["times_s"])
    # Malformed requests are refused and change nothing.
    assert request(url + "api/decision", b"{bad json")[0] == 400
    assert request(url + "api/decision", {"index": 9, "decision": "accepted"})[0] == 404
    assert request(url + "api/decision", {"index": 0, "decision": "yes"})[0] == 400
    assert (
        request(url + "api/decision", {"index": 0, "decision": "accepted"}, "text/plain")[0] == 415
    )
    assert request(url + "api/finish", {})[0] == 409
    assert request(url + "../../etc/passwd")[0] == 404
    for i, d in enumerate(["rejected", "accepted", "accepted", "rejected"]):
        status, v = request(url + "api/decision", {"index": i, "decision": d})
        assert status == 200, v
    status, v = request(url + "api/finish", {})
    assert status == 200, v
    t.join(20)
    assert not t.is_alive()
    assert result["report"]["accepted"] == 2
    ids = [
        e.meta["id"] for e in arcade.load_dataset(cands).episodes if e.meta["role"] != "original"
    ]
    written = arcade.load_dataset(out)
    assert [e.meta["id"] for e in written.episodes][1:] == [ids[1], ids[2]]
    assert all(e.meta["role"] == "accepted" for e in written.episodes[1:])


def test_review_refuses_remote_addresses_without_the_flag(files, tmp_path):
    demo, cands = files
    with pytest.raises(arcade.InputError, match="--allow-remote"):
        rv.review(cands, tmp_path / "a.mcap", demo, host="0.0.0.0", on_url=None)
    with pytest.raises(arcade.InputError, match="not an IP address"):
        rv.review(cands, tmp_path / "a.mcap", demo, host="localhost:80", on_url=None)
