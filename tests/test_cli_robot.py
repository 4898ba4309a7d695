"""End to end: the `arcade-cli robot` binary and the Python package agree, and bad input exits 2."""

import json
import subprocess

import numpy as np
import pytest

import arcade


def run(cli, *args):
    return subprocess.run([cli, *args], check=False, capture_output=True, text=True)


def test_robot_json_matches_python_fk(cli):
    q = [0.3, -0.4, 0.5, 1.2, -0.2, 0.9, 0.1]
    r = run(cli, "robot", "--group", "arm", "--q", ",".join(map(str, q)), "--all-links")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["robot"] == "fetch"
    assert out["group"]["joints"][0] == "shoulder_pan_joint"
    assert [g["name"] for g in out["groups"]] == ["arm", "arm_with_torso"]
    arm = arcade.Robot.fetch().group("arm")
    T = arm.fk(np.array(q))
    np.testing.assert_allclose(out["fk"]["tip"]["xyz"], T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(out["fk"]["tip"]["R"], T[:3, :3], atol=1e-12)
    assert set(out["fk"]["links"]) == set(arcade.Robot.fetch().link_names)
    roll = next(j for j in out["joints"] if j["name"] == "upperarm_roll_joint")
    assert roll["type"] == "continuous" and roll["lower"] is None and roll["upper"] is None


def test_robot_ik_answer_reaches_the_target(cli):
    r = run(cli, "robot", "--ik", "0.7,0.2,0.9")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    np.testing.assert_allclose(out["ik"]["tip"]["xyz"], [0.7, 0.2, 0.9], atol=1e-3)


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--urdf", "does-not-exist.urdf"], "does-not-exist.urdf"),
        (["--q", "0,0,nan,0,0,0,0"], "not finite"),
        (["--q", "1,2"], "expected 7 values"),
        (["--group", "legs"], "unknown planning group"),
        (["--tip", "head_tilt_link"], "not a movable joint on the chain"),
        (["--hold", "elbow=1"], "unknown joint 'elbow'"),
        (["--ik", "3,0,0.8"], "IK failed"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(cli, args, needle):
    r = run(cli, "robot", *args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert "panicked" not in r.stderr


def test_malformed_urdf_names_the_file(cli, tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    r = run(cli, "robot", "--urdf", str(bad))
    assert r.returncode == 2 and "malformed URDF" in r.stderr and "broken.urdf" in r.stderr
    mimic = tmp_path / "mimic.urdf"
    mimic.write_text(
        "<robot name='m'><link name='a'/><link name='b'/>"
        "<joint name='j' type='revolute'><parent link='a'/><child link='b'/><axis xyz='0 0 1'/>"
        "<limit lower='-1' upper='1' effort='1' velocity='1'/><mimic joint='k'/></joint></robot>"
    )
    r = run(cli, "robot", "--urdf", str(mimic))
    assert r.returncode == 2 and "mimic joints are not supported" in r.stderr
