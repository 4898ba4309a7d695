"""The simulated task: state, action, start noise, and rollouts of policies and of recorded
joint trajectories (``docs/simulation.md``).

State and action are those of the datasets (``Demonstration.state_action``): the state is the
seven measured arm joint positions followed by the gripper state (0 open, 1 closed); the action
is the change of the state per control step (1 / 30 s at the demonstrations' rate). At each
step the arm's joint targets move by the action's first seven values (clipped to the joint
limits) and the position actuators track them for one control period. The gripper works the
same way: its command (in [0, 1]) moves by the action's last value, and the gripper is closed,
and its state 1, while the command is above 0.5 (0 otherwise); the fingers
close (target 0, force limited) or open (0.05 m each).

A rollout starts from the task's initial state (:func:`initial_configuration`: the first
configuration of the task's built-in AR demonstration, gripper open, the scene's objects where
the scene file puts them) plus seeded noise (:class:`StartNoise`: Gaussian on every arm joint
and on the task object's horizontal position), runs for the task's fixed horizon
(:data:`HORIZON_S`), and is the same for the same seed.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from arcade import _native
from arcade.errors import InputError
from arcade.sim.metrics import TaskMetrics, metrics_for
from arcade.sim.world import FINGER_OPEN_M, World, build_world

#: Fixed rollout horizon per task (s): about 1.4 times the built-in demonstration's length.
HORIZON_S = {"reach": 10.0, "push": 10.0, "pick_and_place": 12.0, "pouring": 20.0}


@dataclass(frozen=True)
class StartNoise:
    """Seeded noise on a rollout's initial state: Gaussian with standard deviation
    ``joint_std_rad`` on each arm joint and ``object_xy_std_m`` on the task object's x and y."""

    joint_std_rad: float = 0.01
    object_xy_std_m: float = 0.005

    def __post_init__(self) -> None:
        for name in ("joint_std_rad", "object_xy_std_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a non-negative number, got {v}")


NO_NOISE = StartNoise(0.0, 0.0)

_INITIAL: dict[str, tuple[np.ndarray, bool]] = {}


def initial_configuration(task: str) -> tuple[np.ndarray, bool]:
    """The task's initial state of the robot: the first arm configuration and gripper state of
    its built-in AR demonstration (seed 0), the same for every policy evaluated on the task."""
    if task not in _INITIAL:
        demo = _native.builtin_demo(task, "ar", 0)
        _INITIAL[task] = (np.asarray(demo.joints[0]), bool(demo.gripper_closed[0]))
    q, closed = _INITIAL[task]
    return q.copy(), closed


@dataclass
class Rollout:
    """What a rollout or a replay gives: the task's metrics and the recorded trajectory."""

    task: str
    seed: int | None
    #: Task Completion Error (m): Reach, Push, Pick-And-Place; None for Pouring.
    tce_m: float | None
    #: Pouring success (and, for the other tasks, None).
    success: bool | None
    #: Per-task details (per-waypoint distances, pour time, ...).
    details: dict[str, Any]
    #: (T + 1, 8) states seen, (T, 8) actions applied.
    states: np.ndarray
    actions: np.ndarray
    #: (T + 1, 3) end-effector (gripper_link) positions; (T + 1, 3) task object positions.
    ee_positions: np.ndarray
    object_positions: np.ndarray | None
    #: Control period (s).
    dt_s: float = 1.0 / 30.0
    frames: list[np.ndarray] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        """The numbers of this rollout as a JSON-friendly dict."""
        return {
            "task": self.task,
            "seed": self.seed,
            "tce_m": self.tce_m,
            "success": self.success,
            "steps": len(self.actions),
            **{k: v for k, v in self.details.items() if not isinstance(v, np.ndarray)},
        }


class TaskEnv:
    """One task in MuJoCo: :meth:`reset`, :meth:`step`, :meth:`state`.

    ``task`` is a task name or a built :class:`~arcade.sim.world.World`; ``urdf`` the robot
    description (default: the embedded Fetch); ``horizon_s`` overrides :data:`HORIZON_S`.
    """

    def __init__(
        self,
        task: str | World,
        urdf: str | None = None,
        horizon_s: float | None = None,
    ):
        self.world = task if isinstance(task, World) else build_world(task, urdf=urdf)
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.name = self.world.task.name
        h = horizon_s if horizon_s is not None else HORIZON_S.get(self.name, 15.0)
        if not (np.isfinite(h) and h > 0):
            raise InputError(f"horizon must be positive, got {h} s")
        self.horizon_s = float(h)
        self.horizon_steps = round(self.horizon_s / self.world.control_dt_s)
        self.targets = np.zeros(len(self.world.arm_qpos))
        self.gripper = 0.0
        self.gripper_command = 0.0
        self.metrics: TaskMetrics = metrics_for(self.world)

    # -- state ------------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        return len(self.world.arm_qpos)

    @property
    def state_dim(self) -> int:
        return self.dof + 1

    def arm_q(self) -> np.ndarray:
        return self.data.qpos[self.world.arm_qpos].copy()

    def state(self) -> np.ndarray:
        """Measured arm joints, then the gripper state (0 / 1)."""
        return np.append(self.arm_q(), self.gripper)

    def ee_position(self) -> np.ndarray:
        return self.data.site_xpos[self.world.ee_site].copy()

    def ee_pose(self) -> np.ndarray:
        """The end effector (gripper_link) pose in the base frame, 4x4."""
        t = np.eye(4)
        t[:3, :3] = self.data.site_xmat[self.world.ee_site].reshape(3, 3)
        t[:3, 3] = self.data.site_xpos[self.world.ee_site]
        return t

    def object_position(self, name: str | None = None) -> np.ndarray | None:
        name = name or self.world.task_object
        if name is None:
            return None
        body = self.world.objects[name][0]
        return self.data.xpos[body].copy()

    # -- control ----------------------------------------------------------------------------
    def _apply_controls(self, target_rate: np.ndarray | None = None) -> None:
        self.data.ctrl[self.world.arm_actuators] = self.targets
        self.data.ctrl[self.world.arm_velocity_actuators] = (
            0.0 if target_rate is None else target_rate
        )
        opening = 0.0 if self.gripper > 0.5 else FINGER_OPEN_M
        self.data.ctrl[self.world.finger_actuators] = opening

    def reset(
        self,
        seed: int | None = None,
        noise: StartNoise | None = None,
        q0: np.ndarray | None = None,
        gripper_closed: bool | None = None,
    ) -> np.ndarray:
        """Puts the task in its initial state (``q0`` and ``gripper_closed``: the arm
        configuration and gripper state, default :func:`initial_configuration`) with ``noise``
        drawn from ``seed`` (default noise :class:`StartNoise()`; none when ``seed`` is None);
        returns the state."""
        mujoco.mj_resetData(self.model, self.data)
        if q0 is None or gripper_closed is None:
            q_init, closed_init = initial_configuration(self.name)
            q0 = q_init if q0 is None else q0
            gripper_closed = closed_init if gripper_closed is None else gripper_closed
        q = np.asarray(q0, dtype=float)
        if q.shape != (self.dof,) or not np.isfinite(q).all():
            raise InputError(f"initial configuration must be {self.dof} finite values, got {q}")
        noise = noise if noise is not None else StartNoise()
        if seed is not None:
            rng = np.random.default_rng(seed)
            q = q + rng.normal(0.0, noise.joint_std_rad, self.dof)
            dxy = rng.normal(0.0, noise.object_xy_std_m, 2)
        else:
            dxy = np.zeros(2)
        q = np.clip(q, self.world.arm_lower, self.world.arm_upper)
        self.data.qpos[self.world.arm_qpos] = q
        self.gripper = 1.0 if gripper_closed else 0.0
        self.gripper_command = self.gripper
        opening = 0.0 if gripper_closed else FINGER_OPEN_M
        self.data.qpos[self.world.finger_qpos] = opening
        obj = self.world.task_object
        if obj is not None:
            adr = self.world.objects[obj][1]
            if adr >= 0:
                self.data.qpos[adr : adr + 2] += dxy
        self.targets = q.copy()
        self._apply_controls()
        mujoco.mj_forward(self.model, self.data)
        # Let objects settle on the table with the arm held (a few milliseconds of contact).
        for _ in range(int(0.1 / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
        self.metrics.reset(self)
        return self.state()

    def step(self, action: np.ndarray) -> np.ndarray:
        """Applies one action (change of the state, (8,)) for one control period; returns the
        new state."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.state_dim,) or not np.isfinite(a).all():
            raise InputError(f"action must be {self.state_dim} finite values, got {a}")
        previous = self.targets
        self.targets = np.clip(
            self.targets + a[: self.dof], self.world.arm_lower, self.world.arm_upper
        )
        # Like the joint targets, the gripper command integrates the actions (a policy's
        # smooth estimate of the demonstrations' one-step switch adds up over a few steps).
        self.gripper_command = float(np.clip(self.gripper_command + a[self.dof], 0.0, 1.0))
        self.gripper = 1.0 if self.gripper_command > 0.5 else 0.0
        self._apply_controls((self.targets - previous) / self.world.control_dt_s)
        mujoco.mj_step(self.model, self.data, nstep=self.world.substeps)
        self.metrics.update(self)
        return self.state()

    # -- whole runs -------------------------------------------------------------------------
    def run(
        self,
        act: Callable[[np.ndarray, int], np.ndarray],
        steps: int,
        seed: int | None,
        record_frames: Callable[[TaskEnv], np.ndarray] | None = None,
        frame_every: int = 3,
    ) -> Rollout:
        """Runs ``act(state, step) -> action`` for ``steps`` control steps from the current
        state (after :meth:`reset`)."""
        states = [self.state()]
        actions = []
        ee = [self.ee_position()]
        obj = self.object_position()
        objs = [obj] if obj is not None else None
        frames = []
        if record_frames is not None:
            frames.append(record_frames(self))
        for t in range(steps):
            a = np.asarray(act(states[-1], t), dtype=np.float64)
            actions.append(a)
            states.append(self.step(a))
            ee.append(self.ee_position())
            if objs is not None:
                objs.append(self.object_position())
            if record_frames is not None and (t + 1) % frame_every == 0:
                frames.append(record_frames(self))
        result = self.metrics.result(self)
        return Rollout(
            task=self.name,
            seed=seed,
            tce_m=result.tce_m,
            success=result.success,
            details=result.details,
            states=np.asarray(states),
            actions=np.asarray(actions).reshape(-1, self.state_dim),
            ee_positions=np.asarray(ee),
            object_positions=None if objs is None else np.asarray(objs),
            dt_s=self.world.control_dt_s,
            frames=frames,
        )


def rollout(
    env: TaskEnv,
    policy: Any,
    seed: int,
    noise: StartNoise | None = None,
    deterministic: bool = True,
    record_frames: Callable[[TaskEnv], np.ndarray] | None = None,
) -> Rollout:
    """Rolls ``policy`` (a :class:`~arcade.policy.GaussianMLP`, or any object with
    ``act(state, deterministic=..., generator=...)``) out for the task's horizon from the initial
    state with start noise from ``seed``. With ``deterministic=False`` actions are sampled from
    the policy's Gaussian with a torch generator seeded by ``seed``."""
    env.reset(seed=seed, noise=noise)
    generator = None
    if not deterministic:
        import torch

        generator = torch.Generator(device="cpu")
        generator.manual_seed(int(seed))

    def act(state: np.ndarray, _t: int) -> np.ndarray:
        return policy.act(state, deterministic=deterministic, generator=generator)

    return env.run(act, env.horizon_steps, seed, record_frames=record_frames)


def replay(
    env: TaskEnv,
    joints: np.ndarray,
    gripper_closed: np.ndarray,
    settle_s: float = 1.0,
    record_frames: Callable[[TaskEnv], np.ndarray] | None = None,
) -> Rollout:
    """Executes a recorded joint trajectory (``joints`` (n, 7), ``gripper_closed`` (n,), one row
    per control step) as actions (its own differences) from its first configuration, without
    noise, then holds the last state for ``settle_s``. What the metrics say about it is
    whether the planner's world and the simulator's agree."""
    joints = np.asarray(joints, dtype=np.float64)
    g = np.asarray(gripper_closed, dtype=np.float64).reshape(-1)
    if joints.ndim != 2 or joints.shape[1] != env.dof or len(g) != len(joints) or not len(g):
        raise InputError(
            f"replay needs joints (n, {env.dof}) and gripper_closed (n,), got "
            f"{joints.shape} and {g.shape}"
        )
    states = np.column_stack([joints, g])
    actions = np.diff(states, axis=0)
    env.reset(seed=None, q0=joints[0], gripper_closed=bool(g[0] > 0.5))
    hold = round(settle_s / env.world.control_dt_s)
    zero = np.zeros(env.state_dim)

    def act(_state: np.ndarray, t: int) -> np.ndarray:
        return actions[t] if t < len(actions) else zero

    return env.run(act, len(actions) + hold, None, record_frames=record_frames)


def replay_demo(env: TaskEnv, demo: Any, settle_s: float = 1.0, **kw: Any) -> Rollout:
    """:func:`replay` of a ``Demonstration`` or a dataset ``Episode``."""
    return replay(env, demo.joints, demo.gripper_closed, settle_s=settle_s, **kw)
