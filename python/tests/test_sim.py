"""The simulator: one world with the planner, physical pushing and grasping, replay checks of
built-in and generated demonstrations for every task, metrics, determinism, bad input."""

from __future__ import annotations

import numpy as np
import pytest

# arcade.sim first: it picks MuJoCo's headless OpenGL backend before MuJoCo is imported.
pytest.importorskip("arcade.sim", exc_type=ImportError)

import mujoco

import arcade
from arcade import _native
from arcade.sim import (
    NO_NOISE,
    POUR_TILT_DEG,
    TASKS,
    StartNoise,
    TaskEnv,
    build_world,
    replay,
    replay_demo,
    rollout,
    task_info,
)
from arcade.sim.demos import builtin_demo, write_builtin_demo
from arcade.sim.metrics import segment_distance

#: What "completes its task" means for a replay: TCE bounds (m) per task.
REPLAY_TCE_M = {"reach": 0.005, "push": 0.025, "pick_and_place": 0.015}


@pytest.fixture(scope="module")
def envs() -> dict[str, TaskEnv]:
    return {t: TaskEnv(t) for t in TASKS}


def test_world_is_the_planners_robot_and_scene(envs):
    """The gripper_link pose in MuJoCo equals ARCADE's FK (torso held at the task's height) and
    the scene's objects sit where the scene file puts them, with its sizes."""
    rng = np.random.default_rng(0)
    for env in envs.values():
        info = env.world.task
        group = arcade.Robot.fetch().group("arm", held={info.torso_joint: info.torso_height_m})
        lo = np.maximum(group.lower, -np.pi)
        hi = np.minimum(group.upper, np.pi)
        for _ in range(20):
            q = rng.uniform(lo, hi)
            env.data.qpos[env.world.arm_qpos] = q
            mujoco.mj_kinematics(env.model, env.data)
            np.testing.assert_allclose(env.ee_pose(), group.fk(q), atol=1e-9)
        for o in info.scene["objects"]:
            body, qadr, geom = env.world.objects[o["name"]]
            np.testing.assert_allclose(env.model.body_pos[body], o["position"], atol=1e-12)
            assert (qadr >= 0) == bool(o["task_object"]), o["name"]
            size = env.model.geom_size[geom]
            if o["shape"]["type"] == "box":
                np.testing.assert_allclose(2 * size, o["shape"]["size"], atol=1e-12)
            elif o["shape"]["type"] == "cylinder":
                np.testing.assert_allclose(
                    [size[0], 2 * size[1]], [o["shape"]["radius"], o["shape"]["length"]]
                )
        # Nothing holds objects to the hand but contact: no equality constraints (welds).
        assert env.model.neq == 0
        robot = [
            b for b in range(1, env.model.nbody) if not env.model.body(b).name.startswith("obj_")
        ]
        assert len(robot) > 10 and all(env.model.body_gravcomp[b] == 1.0 for b in robot)


def test_gravity_compensated_position_control_holds_the_arm(envs):
    """With the targets at the start configuration, the arm stays there (gravity compensation
    and position actuators), and the finger actuators open and close the fingers."""
    env = envs["reach"]
    s0 = env.reset(seed=None)
    for _ in range(30):
        s = env.step(np.zeros(8))
    assert np.abs(s[:7] - s0[:7]).max() < 2e-3
    q_open = env.data.qpos[env.world.finger_qpos].copy()
    for _ in range(15):
        env.step(np.r_[np.zeros(7), 1.0] if env.gripper < 0.5 else np.zeros(8))
    q_closed = env.data.qpos[env.world.finger_qpos].copy()
    assert (q_open > 0.045).all() and (q_closed < 0.005).all()


@pytest.mark.parametrize("source", ["ar", "kinesthetic"])
@pytest.mark.parametrize("task", TASKS)
def test_replay_of_builtin_demos_completes_the_task(envs, task, source):
    env = envs[task]
    demo = builtin_demo(task, source, 0)
    r = replay_demo(env, demo)
    if task == "pouring":
        assert r.success, r.details
        assert r.details["max_tilt_deg"] >= POUR_TILT_DEG
        return
    assert r.tce_m < REPLAY_TCE_M[task], r.details
    if task in ("push", "pick_and_place"):
        start = np.asarray(r.details["start_object_position_m"])
        moved = np.linalg.norm(r.object_positions[-1] - start)
        assert moved > 0.2  # the cube was carried or pushed to the goal, 25-36 cm away
    if task == "pick_and_place":
        assert r.details["max_lift_m"] > 0.08  # lifted by the grasp, not dragged


def test_replay_with_the_gripper_kept_open_fails(envs):
    """The metrics see the physics: without closing the gripper, the cube is not carried and the
    bottle is not poured."""
    for task in ("pick_and_place", "pouring"):
        demo = builtin_demo(task, "ar", 0)
        r = replay(envs[task], demo.joints, np.zeros(len(demo), dtype=bool))
        if task == "pouring":
            assert r.success is False
        else:
            assert r.tce_m > 0.2


@pytest.fixture(scope="module")
def candidates(tmp_path_factory):
    d = tmp_path_factory.mktemp("cands")
    out = {}
    for task in TASKS:
        for source in ("ar", "kinesthetic"):
            demo_path = d / f"{task}_{source}.mcap"
            write_builtin_demo(demo_path, task, source, 0)
            cand_path = d / f"{task}_{source}_cand.mcap"
            report = arcade.generate(demo_path, cand_path, 4, seed=0)
            assert report["planned"] == 4
            out[(task, source)] = arcade.load_dataset(cand_path)
    return out


@pytest.mark.parametrize("source", ["ar", "kinesthetic"])
@pytest.mark.parametrize("task", TASKS)
def test_replay_of_generated_candidates_completes_the_task(envs, candidates, task, source):
    ds = candidates[(task, source)]
    cands = [ep for ep in ds.episodes if ep.meta["role"] != "original"]
    assert len(cands) == 4
    results = [replay_demo(envs[task], ep) for ep in cands]
    if task == "pouring":
        for r in results:  # every candidate grasps the bottle and pours over the cup
            assert r.success, r.details
        return
    for r in results:
        assert r.tce_m < REPLAY_TCE_M[task], r.details


def test_reach_tce_of_a_robot_standing_still_is_the_distance_to_the_waypoints(envs):
    env = envs["reach"]
    demo = builtin_demo("reach", "ar", 0)
    q0 = demo.joints[0]
    r = replay(env, np.repeat(q0[None], 10, axis=0), np.zeros(10, dtype=bool), settle_s=0.0)
    info = env.world.task
    group = arcade.Robot.fetch().group("arm", held={info.torso_joint: info.torso_height_m})
    ee = group.fk(q0)[:3, 3]
    expected = np.mean([np.linalg.norm(ee - g) for g in info.goals])
    assert abs(r.tce_m - expected) < 3e-3


def test_segment_distance():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    assert segment_distance(pts, np.array([0.5, 0.2, 0.0])) == pytest.approx(0.2)
    assert segment_distance(pts, np.array([2.0, 0.0, 0.0])) == pytest.approx(1.0)
    assert segment_distance(pts[:1], np.array([0.0, 0.0, 3.0])) == pytest.approx(3.0)


class _LinearPolicy:
    """A stand-in policy with a seeded stochastic part (the interface of GaussianMLP.act)."""

    def __init__(self):
        self.w = np.random.default_rng(1).normal(0, 0.002, (8, 8))

    def act(self, state, deterministic=True, generator=None):
        import torch

        a = np.tanh(self.w @ state) * 0.01
        if not deterministic:
            a = a + 0.003 * torch.randn(8, generator=generator, dtype=torch.float64).numpy()
        a[7] = 0.0
        return a


def test_rollouts_are_deterministic_per_seed(envs):
    env = envs["push"]
    p = _LinearPolicy()
    a = rollout(env, p, seed=3, deterministic=False)
    b = rollout(env, p, seed=3, deterministic=False)
    c = rollout(env, p, seed=4, deterministic=False)
    np.testing.assert_array_equal(a.states, b.states)
    assert a.tce_m == b.tce_m
    assert not np.array_equal(a.states[0], c.states[0])
    # The stated start noise: no noise means the task's initial state exactly.
    s = env.reset(seed=5, noise=NO_NOISE)
    np.testing.assert_allclose(s[:7], builtin_demo("push", "ar", 0).joints[0], atol=1e-6)
    noisy = np.array([env.reset(seed=k, noise=StartNoise(0.01, 0.0))[:7] for k in range(200)])
    assert abs((noisy - s[:7]).std() - 0.01) < 0.001


def test_bad_input_is_a_clear_error(envs):
    env = envs["reach"]
    env.reset(seed=0)
    with pytest.raises(arcade.InputError, match="action"):
        env.step(np.full(8, np.nan))
    with pytest.raises(arcade.InputError, match="replay needs"):
        replay(env, np.zeros((5, 6)), np.zeros(5, dtype=bool))
    with pytest.raises(arcade.InputError, match="task"):
        task_info("juggling")
    with pytest.raises(arcade.InputError):
        StartNoise(-1.0, 0.0)
    urdf = _native.Robot.fetch().urdf.replace('name="wrist_roll_joint"', 'name="other_joint"')
    with pytest.raises(arcade.InputError, match="wrist_roll_joint"):
        build_world("reach", urdf=urdf)


_RENDER_SCRIPT = """
import sys
import numpy as np
from arcade.sim import TaskEnv, replay_demo
from arcade.sim.demos import builtin_demo
from arcade.sim.render import RenderError, frame_recorder, make_renderer, save_contact_sheet

env = TaskEnv("push")
try:
    renderer = make_renderer(env, 96, 72)
except RenderError as e:
    print(e)
    sys.exit(77)
with renderer:
    r = replay_demo(env, builtin_demo("push", "ar", 0), record_frames=frame_recorder(env, renderer))
assert len(r.frames) > 10 and r.frames[0].shape == (72, 96, 3), len(r.frames)
assert r.frames[0].std() > 5  # not a blank image
save_contact_sheet(sys.argv[1], r.frames)
"""


def test_rendering_where_supported(tmp_path):
    # In a process of its own: an OpenGL context (EGL, OSMesa) shares the process with torch and
    # rayon's threads in the rest of the session, and some drivers crash at teardown.
    import subprocess
    import sys

    out = tmp_path / "push.png"
    p = subprocess.run(
        [sys.executable, "-c", _RENDER_SCRIPT, str(out)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    if p.returncode == 77:
        pytest.skip(f"no offscreen rendering here: {p.stdout.strip()}")
    assert p.returncode == 0, p.stdout + p.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
