"""Kinematics through the Python API, against reference poses and properties."""

import json
import pathlib

import numpy as np
import pytest

import arcade

DATA = pathlib.Path(__file__).parent / "data"
ORDER = [
    "torso_lift_joint",
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
]


@pytest.fixture(scope="module")
def robot():
    return arcade.Robot.fetch()


def reference_cases():
    return json.loads((DATA / "fk_reference.json").read_text()).items()


@pytest.mark.parametrize("name,case", list(reference_cases()))
def test_fk_matches_reference(robot, name, case):
    q = np.array([float(case["q"][j]) for j in ORDER])
    for tip in ["gripper_link", "wrist_roll_link"]:
        g = robot.group("arm_with_torso", tip=tip)
        T = g.fk(q)
        np.testing.assert_allclose(T[:3, 3], case[tip]["xyz"], atol=1e-9, rtol=0)
        np.testing.assert_allclose(T[:3, :3], case[tip]["R"], atol=1e-9, rtol=0)
    poses = robot.group("arm_with_torso").link_poses(q)
    i = robot.link_names.index("shoulder_pan_link")
    np.testing.assert_allclose(poses[i][:3, 3], case["shoulder_pan_link"]["xyz"], atol=1e-9, rtol=0)


def test_groups_and_limits(robot):
    assert robot.group_names() == ["arm", "arm_with_torso"]
    arm = robot.group("arm", held={"torso_lift_joint": 0.2})
    assert arm.dof == 7 and arm.joint_names[0] == "shoulder_pan_joint"
    assert np.isinf(arm.lower[2]) and np.isinf(arm.upper[2])  # upperarm_roll is continuous
    assert arm.upper[0] == pytest.approx(1.6056)
    # Holding the torso higher lifts the gripper by the same amount.
    low = robot.group("arm").fk(np.zeros(7))
    high = arm.fk(np.zeros(7))
    assert high[2, 3] - low[2, 3] == pytest.approx(0.2, abs=1e-12)


def test_batch_fk_and_jacobian(robot):
    g = robot.group("arm_with_torso")
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(g.lower), g.lower, -np.pi)
    hi = np.where(np.isfinite(g.upper), g.upper, np.pi)
    qs = rng.uniform(lo, hi, size=(64, g.dof))
    batch = g.fk_batch(qs)
    assert batch.shape == (64, 4, 4)
    for q, T in zip(qs, batch):
        np.testing.assert_array_equal(T, g.fk(q))
    q = qs[0]
    J = g.jacobian(q)
    h = 1e-6
    for k in range(g.dof):
        dq = np.zeros(g.dof)
        dq[k] = h
        v = (g.fk(q + dq)[:3, 3] - g.fk(q - dq)[:3, 3]) / (2 * h)
        np.testing.assert_allclose(J[:3, k], v, atol=1e-6)


def test_ik_round_trip(robot):
    arm = robot.group("arm")
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(arm.lower), arm.lower, -np.pi)
    hi = np.where(np.isfinite(arm.upper), arm.upper, np.pi)
    solved = 0
    for k in range(50):
        target = arm.fk(rng.uniform(lo, hi))
        q, pos_err, rot_err = arm.ik(target, rng_seed=k)
        T = arm.fk(q)
        assert np.linalg.norm(T[:3, 3] - target[:3, 3]) <= 1e-3
        assert pos_err <= 1e-3 and rot_err <= 1e-2
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)
        solved += 1
    assert solved == 50


def test_ik_failure_and_bad_inputs(robot):
    arm = robot.group("arm")
    with pytest.raises(arcade.IkError, match="residual"):
        arm.ik(np.array([3.0, 0.0, 0.8]), max_attempts=3)
    with pytest.raises(arcade.InputError, match="expected 7 values"):
        arm.fk(np.zeros(6))
    with pytest.raises(arcade.InputError, match="not finite"):
        arm.fk(np.array([0, 0, np.nan, 0, 0, 0, 0.0]))
    with pytest.raises(arcade.InputError):
        arm.fk_batch(np.zeros((3, 6)))
    with pytest.raises(arcade.InputError, match="orthonormal"):
        arm.ik(np.eye(4) * 2)
    with pytest.raises(arcade.UrdfError, match="unknown planning group"):
        robot.group("legs")
    with pytest.raises(arcade.FileError, match="missing.urdf"):
        arcade.Robot.from_urdf("missing.urdf")
    with pytest.raises(arcade.UrdfError, match="malformed URDF"):
        arcade.Robot.from_urdf_string("<robot name='x'><link name='a'>")
    assert issubclass(arcade.IkError, arcade.ArcadeError)


def test_urdf_round_trip_through_a_file(robot, tmp_path):
    path = tmp_path / "fetch.urdf"
    path.write_text(robot.urdf)
    again = arcade.Robot.from_urdf(path)
    q = np.linspace(-0.5, 0.5, 7)
    np.testing.assert_array_equal(again.group("arm").fk(q), robot.group("arm").fk(q))
