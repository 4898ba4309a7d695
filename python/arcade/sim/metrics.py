"""Task Completion Error and Pouring-Water success, as the paper defines them
(``docs/simulation.md``).

- **3-Waypoints-Reach**: the mean over the three waypoints (the scene's goals) of the minimum
  distance from the end effector (the origin of ``gripper_link``, the point the demonstrations'
  poses give) to the waypoint during the rollout. The path between control steps is taken as
  straight, so the minimum is over segments, not only over the sampled points.
- **Push** and **Pick-And-Place**: the distance from the task object's centre to its goal (the
  scene's first goal, a point on the table) at the end of the rollout, in 3-D.
- **Pouring-Water**: success when, for at least :data:`POUR_HOLD_S` without a break, the
  bottle is grasped (both fingers touch it and it does not touch the table), held over the cup
  (its centre within :data:`POUR_OVER_CUP_M` of the cup's axis horizontally and above the cup's
  rim) and tilted at least :data:`POUR_TILT_DEG` from upright (its axis against the vertical).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from arcade.sim.world import World

if TYPE_CHECKING:
    from arcade.sim.env import TaskEnv

#: Pouring: how far from upright the bottle's axis must be (degrees).
POUR_TILT_DEG = 90.0
#: Pouring: for how long without a break (s).
POUR_HOLD_S = 0.5
#: Pouring: horizontal distance of the bottle's centre from the cup's axis (m).
POUR_OVER_CUP_M = 0.10


@dataclass
class MetricResult:
    tce_m: float | None
    success: bool | None
    details: dict[str, Any] = field(default_factory=dict)


class TaskMetrics:
    """Accumulates what a task's metric needs, one control step at a time."""

    def __init__(self, world: World):
        self.world = world

    def reset(self, env: TaskEnv) -> None:
        pass

    def update(self, env: TaskEnv) -> None:
        pass

    def result(self, env: TaskEnv) -> MetricResult:
        raise NotImplementedError


def segment_distance(points: np.ndarray, goal: np.ndarray) -> float:
    """Minimum distance from ``goal`` to the polyline through ``points`` (n, 3)."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 1:
        return float(np.linalg.norm(p[0] - goal))
    a, b = p[:-1], p[1:]
    ab = b - a
    denom = np.einsum("ij,ij->i", ab, ab)
    t = np.where(denom > 0, np.einsum("ij,ij->i", goal - a, ab) / np.maximum(denom, 1e-300), 0.0)
    closest = a + np.clip(t, 0.0, 1.0)[:, None] * ab
    return float(np.min(np.linalg.norm(closest - goal, axis=1)))


class ReachMetrics(TaskMetrics):
    def reset(self, env: TaskEnv) -> None:
        self.path = [env.ee_position()]

    def update(self, env: TaskEnv) -> None:
        self.path.append(env.ee_position())

    def result(self, env: TaskEnv) -> MetricResult:
        goals = self.world.task.goals
        path = np.asarray(self.path)
        d = [segment_distance(path, g) for g in goals]
        return MetricResult(
            float(np.mean(d)) if d else float("nan"),
            None,
            {"waypoint_min_distance_m": [float(x) for x in d]},
        )


class ObjectGoalMetrics(TaskMetrics):
    """Push and Pick-And-Place: the final object-to-goal distance."""

    def reset(self, env: TaskEnv) -> None:
        self.start = env.object_position()
        self.max_lift = 0.0

    def update(self, env: TaskEnv) -> None:
        p = env.object_position()
        if p is not None and self.start is not None:
            self.max_lift = max(self.max_lift, float(p[2] - self.start[2]))

    def result(self, env: TaskEnv) -> MetricResult:
        goal = self.world.task.goals[0]
        p = env.object_position()
        if p is None:
            return MetricResult(float("nan"), None, {"error": "the scene has no task object"})
        return MetricResult(
            float(np.linalg.norm(p - goal)),
            None,
            {
                "final_object_position_m": [float(x) for x in p],
                "start_object_position_m": [float(x) for x in self.start],
                "xy_distance_m": float(np.linalg.norm((p - goal)[:2])),
                "max_lift_m": self.max_lift,
            },
        )


class PouringMetrics(TaskMetrics):
    def __init__(self, world: World):
        super().__init__(world)
        m = world.model
        import mujoco

        objs = [o for o in world.task.scene["objects"] if o.get("task_object")]
        self.bottle = objs[0]["name"]
        self.bottle_geom = world.objects[self.bottle][2]
        self.half_length = float(objs[0]["shape"].get("length", 0.0)) / 2.0
        cup = [o for o in world.task.scene["objects"] if o["name"] == "cup"]
        goal = world.task.goals[0]
        if cup:
            c = cup[0]
            self.cup_axis = np.asarray(c["position"][:2], dtype=float)
            self.cup_rim_z = float(c["position"][2]) + float(c["shape"].get("length", 0.0)) / 2.0
        else:  # no cup object: the goal point stands for it
            self.cup_axis = np.asarray(goal[:2], dtype=float)
            self.cup_rim_z = float(goal[2])
        self.table_geoms = {
            g for name, (_, _, g) in world.objects.items() if name == "table" and g >= 0
        }
        self.finger_bodies = {int(m.geom_bodyid[g]) for g in world.finger_geoms}
        self.dt = world.control_dt_s
        self._mj = mujoco

    def reset(self, env: TaskEnv) -> None:
        self.run_s = 0.0
        self.best_run_s = 0.0
        self.max_tilt = 0.0
        self.grasped_steps = 0

    def _contacts(self, env: TaskEnv) -> tuple[bool, bool]:
        d, m = env.data, env.model
        fingers: set[int] = set()
        on_table = False
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self.bottle_geom not in (g1, g2):
                continue
            other = g2 if g1 == self.bottle_geom else g1
            if int(m.geom_bodyid[other]) in self.finger_bodies:
                fingers.add(int(m.geom_bodyid[other]))
            if other in self.table_geoms:
                on_table = True
        return len(fingers) == len(self.finger_bodies) and len(fingers) > 0, on_table

    def update(self, env: TaskEnv) -> None:
        body = self.world.objects[self.bottle][0]
        pos = env.data.xpos[body]
        axis = env.data.xmat[body].reshape(3, 3)[:, 2]
        tilt = float(np.degrees(np.arccos(np.clip(axis[2], -1.0, 1.0))))
        self.max_tilt = max(self.max_tilt, tilt)
        grasped, on_table = self._contacts(env)
        self.grasped_steps += int(grasped)
        over = (
            float(np.linalg.norm(pos[:2] - self.cup_axis)) <= POUR_OVER_CUP_M
            and float(pos[2]) > self.cup_rim_z
        )
        if grasped and not on_table and over and tilt >= POUR_TILT_DEG:
            self.run_s += self.dt
            self.best_run_s = max(self.best_run_s, self.run_s)
        else:
            self.run_s = 0.0

    def result(self, env: TaskEnv) -> MetricResult:
        return MetricResult(
            None,
            bool(self.best_run_s >= POUR_HOLD_S - 1e-9),
            {
                "pour_time_s": self.best_run_s,
                "max_tilt_deg": self.max_tilt,
                "grasped_s": self.grasped_steps * self.dt,
            },
        )


def metrics_for(world: World) -> TaskMetrics:
    """The metric of ``world``'s task."""
    name = world.task.name
    if name == "reach":
        return ReachMetrics(world)
    if name in ("push", "pick_and_place"):
        return ObjectGoalMetrics(world)
    if name == "pouring":
        return PouringMetrics(world)
    raise ValueError(f"no metric for task {name!r}")
