"""The MuJoCo world of a task, built from the same robot description and the same scene the
planner uses (``docs/simulation.md``).

:func:`build_world` reads the URDF text (the project's embedded Fetch by default, or a user's)
with :meth:`mujoco.MjSpec.from_string`, then edits the spec:

- the base is fixed (``base_link`` is the world frame, as in the scene files);
- joints outside the arm and the fingers are locked: the torso at the task's height (its body
  is moved by that much along the joint axis and the joint removed), the head, the wheels and
  the unactuated ``bellows_joint`` at 0;
- every robot body gets gravity compensation (``gravcomp = 1``);
- the seven arm joints get a PD controller each, from two actuators: a position actuator on
  the joint target (gains in :data:`ARM_GAINS`) and a velocity actuator on the target's rate
  (critically damped for the joint's inertia), force limited to the URDF's effort limits; the
  two fingers their own position actuators (closed target 0, open 0.05 m each, force limited
  to :data:`FINGER_FORCE_N`);
- robot geoms collide with the scene but not with each other (the planner checks
  self-collision; the conservative primitives of neighbouring links overlap);
- the scene's objects become geoms: obstacles (``task_object: false``) fixed to the world,
  task objects free bodies with a density of :data:`OBJECT_DENSITY` kg/m^3; fingers and task
  objects have high friction and torsional friction so that grasps hold physically (no weld).

Nothing about the robot is written here by hand: links, joints, limits, inertias and collision
shapes all come from the URDF, and object shapes and poses from the scene.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from arcade import _native
from arcade.errors import InputError

try:
    import mujoco
except ImportError as e:  # pragma: no cover - the `sim` extra is missing
    raise ImportError(
        "arcade.sim needs MuJoCo: pip install 'arcade[sim]' (or 'arcade[study]')"
    ) from e

#: Physics step limit (s); the actual step divides the control period evenly.
MAX_PHYSICS_STEP_S = 0.002
#: Position gains of the arm actuators (N m / rad), shoulder to wrist.
ARM_GAINS = (1500.0, 1500.0, 800.0, 800.0, 300.0, 300.0, 100.0)
#: Rotor inertia added to each arm joint (kg m^2), for a stiff, stable position loop.
ARM_ARMATURE = 0.05
#: Finger actuators: gain (N/m) and force limit (N) per finger.
FINGER_GAIN = 2000.0
FINGER_FORCE_N = 30.0
#: Finger joint target when the gripper is open (m, per finger; the URDF's upper limit).
FINGER_OPEN_M = 0.05
#: Density of task objects (kg/m^3): a 5 cm cube weighs 62.5 g, the bottle 254 g.
OBJECT_DENSITY = 500.0
#: Friction (sliding, torsional, rolling) of finger pads, of task objects and of obstacles.
FINGER_FRICTION = (1.5, 0.02, 0.0001)
OBJECT_FRICTION = (0.6, 0.005, 0.0001)
OBSTACLE_FRICTION = (0.6, 0.005, 0.0001)


@dataclass
class TaskInfo:
    """A task as the simulator needs it (:func:`task_info`)."""

    name: str
    scene: dict[str, Any]
    start_q: np.ndarray
    torso_height_m: float
    table_top_z_m: float
    arm_joints: list[str]
    torso_joint: str
    finger_joints: list[str]
    demo_rate_hz: float

    @property
    def goals(self) -> np.ndarray:
        """Goal positions (G, 3) in the base frame (m)."""
        return np.asarray(self.scene.get("goals", []), dtype=np.float64).reshape(-1, 3)

    @property
    def task_objects(self) -> list[dict[str, Any]]:
        """The scene objects the task moves (the first is pushed, picked or poured)."""
        return [o for o in self.scene["objects"] if o.get("task_object")]


def task_info(task: str, scene: str | None = None) -> TaskInfo:
    """The description of ``task`` (``reach``, ``push``, ``pick_and_place``, ``pouring``) from
    the native library, with its embedded scene, or with ``scene`` (a scene file or an
    embedded scene name) instead. Raises :class:`arcade.InputError` for an unknown task."""
    d = json.loads(_native.task_json(task))
    if scene is not None:
        d["scene"] = json.loads(_native.scene_json(str(scene)))
    return TaskInfo(
        name=d["name"],
        scene=d["scene"],
        start_q=np.asarray(d["start_q"], dtype=np.float64),
        torso_height_m=float(d["torso_height_m"]),
        table_top_z_m=float(d["table_top_z_m"]),
        arm_joints=list(d["arm_joints"]),
        torso_joint=d["torso_joint"],
        finger_joints=list(d["finger_joints"]),
        demo_rate_hz=float(d["demo_rate_hz"]),
    )


@dataclass
class World:
    """A compiled MuJoCo model of a task and the indices the environment needs."""

    model: Any
    task: TaskInfo
    control_dt_s: float
    substeps: int
    arm_qpos: np.ndarray
    arm_dof: np.ndarray
    arm_actuators: np.ndarray
    arm_velocity_actuators: np.ndarray
    finger_qpos: np.ndarray
    finger_actuators: np.ndarray
    arm_lower: np.ndarray
    arm_upper: np.ndarray
    ee_site: int
    finger_geoms: list[int]
    #: Scene object name -> (body id, first qpos address or -1 for fixed obstacles, geom id).
    objects: dict[str, tuple[int, int, int]] = field(default_factory=dict)

    @property
    def task_object(self) -> str | None:
        """Name of the object the task moves (the first task object), or None."""
        objs = self.task.task_objects
        return objs[0]["name"] if objs else None


def _quat(wxyz: Any) -> np.ndarray:
    q = np.asarray(wxyz, dtype=np.float64)
    n = np.linalg.norm(q)
    if not n > 0 or not np.isfinite(n):
        raise InputError(f"scene object orientation {list(q)} is not a usable quaternion")
    return q / n


def _axis_rotate(quat: np.ndarray, axis: np.ndarray) -> np.ndarray:
    out = np.zeros(3)
    mujoco.mju_rotVecQuat(out, np.asarray(axis, dtype=np.float64), quat)
    return out


def _lock_joint(spec: Any, name: str, value: float) -> None:
    """Removes joint ``name`` and moves its body to where the joint at ``value`` puts it."""
    j = spec.joint(name)
    if j is None:
        return
    body = j.parent
    axis = np.asarray(j.axis, dtype=np.float64)
    if j.type == mujoco.mjtJoint.mjJNT_SLIDE:
        body.pos = np.asarray(body.pos) + value * _axis_rotate(np.asarray(body.quat), axis)
    elif value != 0.0:
        rot = np.zeros(4)
        mujoco.mju_axisAngle2Quat(rot, axis, value)
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, np.asarray(body.quat, dtype=np.float64), rot)
        body.quat = q
    spec.delete(j)


def _robot_bodies(spec: Any) -> list[Any]:
    return [b for b in spec.bodies if b.name != "world"]


def build_world(
    task: str | TaskInfo,
    urdf: str | None = None,
    control_rate_hz: float | None = None,
) -> World:
    """The MuJoCo world of ``task`` (a name or a :class:`TaskInfo`), robot from ``urdf`` text
    (default: the embedded Fetch, ``arcade.Robot.fetch().urdf``), controlled at
    ``control_rate_hz`` (default: the demonstrations' rate, 30 Hz).

    Raises :class:`arcade.InputError` when the URDF lacks the task's joints or a scene object
    cannot be built (meshes are not supported by the simulator yet).
    """
    info = task_info(task) if isinstance(task, str) else task
    if urdf is None:
        urdf = _native.Robot.fetch().urdf
    rate = float(control_rate_hz or info.demo_rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise InputError(f"control rate must be positive, got {rate}")
    control_dt = 1.0 / rate
    substeps = max(1, math.ceil(control_dt / MAX_PHYSICS_STEP_S - 1e-9))

    spec = mujoco.MjSpec.from_string(urdf)
    spec.modelname = f"arcade_{info.name}"
    # Keep every body (scene obstacles included) addressable by name.
    spec.compiler.fusestatic = False
    spec.option.timestep = control_dt / substeps
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    names = {j.name for j in spec.joints}
    needed = [*info.arm_joints, *info.finger_joints]
    missing = [n for n in needed if n not in names]
    if missing:
        raise InputError(f"the robot description has no joint(s) {missing} (task {info.name})")
    # Lock everything that is not the arm or a finger.
    for j in list(spec.joints):
        if j.name in needed:
            continue
        _lock_joint(spec, j.name, info.torso_height_m if j.name == info.torso_joint else 0.0)

    finger_bodies = {spec.joint(n).parent.name for n in info.finger_joints}
    for b in _robot_bodies(spec):
        b.gravcomp = 1.0
        for g in b.geoms:
            # Robot geoms touch the scene (conaffinity of scene geoms is 1), not each other.
            g.contype, g.conaffinity = 1, 0
            g.rgba = [0.85, 0.85, 0.83, 1.0]
            if b.name in finger_bodies:
                g.friction = FINGER_FRICTION
                g.condim = 4
                g.rgba = [0.25, 0.25, 0.28, 1.0]
    # Arm: a position actuator (kp) and a velocity actuator (kv) per joint, a PD controller
    # that tracks the target's position and its rate (the target moves by the action every
    # control step): with the damping acting on the velocity error instead of the velocity, the
    # measured joints do not lag the targets (a position actuator's own damping would leave
    # them 1-2 control steps behind on the demonstrations' motions).
    arm_position, arm_velocity = [], []
    for k, n in enumerate(info.arm_joints):
        j = spec.joint(n)
        j.armature = ARM_ARMATURE
        effort = _urdf_effort(urdf, n)
        for kind in ("act", "vel"):
            a = spec.add_actuator()
            a.name = f"{kind}_{n}"
            a.target = n
            a.trntype = mujoco.mjtTrn.mjTRN_JOINT
            if kind == "act":
                # Critically damped for now: the compiler works out the damping from the
                # joint's inertia, which the velocity actuator then takes over.
                a.set_to_position(kp=ARM_GAINS[min(k, len(ARM_GAINS) - 1)], dampratio=1.0)
                arm_position.append(a)
            else:
                a.set_to_velocity(kv=1.0)
                arm_velocity.append(a)
            if effort is not None:
                a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                a.forcerange = [-effort, effort]
    for n in info.finger_joints:
        a = spec.add_actuator()
        a.name = f"act_{n}"
        a.target = n
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.set_to_position(kp=FINGER_GAIN, dampratio=1.0)
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.forcerange = [-FINGER_FORCE_N, FINGER_FORCE_N]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [0.0, FINGER_OPEN_M]
    # The end effector: the demonstrations' tip link, gripper_link.
    tip = spec.body("gripper_link")
    if tip is None:
        raise InputError("the robot description has no link 'gripper_link' (the task's tip)")
    site = tip.add_site()
    site.name = "ee"
    site.size = [0.005, 0.005, 0.005]
    site.rgba = [1, 0, 0, 1]
    site.group = 4

    # The scene.
    world = spec.worldbody
    light = world.add_light()
    light.pos = [0.5, 0.0, 2.5]
    light.dir = [0.0, 0.0, -1.0]
    floor = world.add_geom()
    floor.name = "floor"
    floor.type = mujoco.mjtGeom.mjGEOM_PLANE
    floor.size = [3.0, 3.0, 0.05]
    floor.rgba = [0.55, 0.58, 0.6, 1.0]
    for o in info.scene.get("objects", []):
        _add_object(spec, o)
    for k, g in enumerate(info.goals):
        s = world.add_site()
        s.name = f"goal_{k}"
        s.pos = g
        s.size = [0.01, 0.01, 0.01]
        s.rgba = [0.1, 0.8, 0.2, 0.6]
    model = spec.compile()
    for a_pos, a_vel in zip(arm_position, arm_velocity):
        kv = -float(
            model.actuator_biasprm[
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a_pos.name), 2
            ]
        )
        kp = float(a_pos.gainprm[0])
        a_pos.set_to_position(kp=kp, kv=0.0)
        a_vel.set_to_velocity(kv=kv)
    model = spec.compile()

    def jid(n: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)

    def aid(n: str, kind: str = "act") -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{kind}_{n}")

    arm = [jid(n) for n in info.arm_joints]
    fingers = [jid(n) for n in info.finger_joints]
    lower = np.array([model.jnt_range[j][0] if model.jnt_limited[j] else -np.inf for j in arm])
    upper = np.array([model.jnt_range[j][1] if model.jnt_limited[j] else np.inf for j in arm])
    finger_geoms = [
        g
        for g in range(model.ngeom)
        if model.geom_bodyid[g] in {model.jnt_bodyid[j] for j in fingers}
    ]
    objects: dict[str, tuple[int, int, int]] = {}
    for o in info.scene.get("objects", []):
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obj_{o['name']}")
        g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obj_{o['name']}")
        qadr = -1
        if b >= 0 and model.body_jntnum[b] > 0:
            qadr = int(model.jnt_qposadr[model.body_jntadr[b]])
        objects[o["name"]] = (b, qadr, g)
    return World(
        model=model,
        task=info,
        control_dt_s=control_dt,
        substeps=substeps,
        arm_qpos=np.array([model.jnt_qposadr[j] for j in arm]),
        arm_dof=np.array([model.jnt_dofadr[j] for j in arm]),
        arm_actuators=np.array([aid(n) for n in info.arm_joints]),
        arm_velocity_actuators=np.array([aid(n, "vel") for n in info.arm_joints]),
        finger_qpos=np.array([model.jnt_qposadr[j] for j in fingers]),
        finger_actuators=np.array([aid(n) for n in info.finger_joints]),
        arm_lower=lower,
        arm_upper=upper,
        ee_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "ee"),
        finger_geoms=finger_geoms,
        objects=objects,
    )


def _urdf_effort(urdf: str, joint: str) -> float | None:
    """The effort limit of ``joint`` in the URDF text (MjSpec does not carry it over)."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(urdf)
    except ET.ParseError:
        return None
    for j in root.iter("joint"):
        if j.get("name") == joint:
            lim = j.find("limit")
            if lim is not None and lim.get("effort") is not None:
                try:
                    v = float(lim.get("effort", "nan"))
                except ValueError:
                    return None
                return v if math.isfinite(v) and v > 0 else None
    return None


def _add_object(spec: Any, o: dict[str, Any]) -> None:
    shape = o["shape"]
    kind = shape.get("type")
    name = o["name"]
    task_object = bool(o.get("task_object"))
    parent = spec.worldbody
    body = parent.add_body()
    body.name = f"obj_{name}"
    body.pos = np.asarray(o["position"], dtype=np.float64)
    body.quat = _quat(o.get("orientation_wxyz", [1.0, 0.0, 0.0, 0.0]))
    if task_object:
        body.add_freejoint().name = f"obj_{name}"
    g = body.add_geom()
    g.name = f"obj_{name}"
    if kind == "box":
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.asarray(shape["size"], dtype=np.float64) / 2.0
    elif kind == "cylinder":
        g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        g.size = [float(shape["radius"]), float(shape["length"]) / 2.0, 0.0]
    elif kind == "sphere":
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [float(shape["radius"]), 0.0, 0.0]
    else:
        raise InputError(
            f"scene object '{name}': the simulator takes boxes, cylinders and spheres, not {kind!r}"
        )
    g.contype, g.conaffinity = 1, 1
    if task_object:
        g.density = OBJECT_DENSITY
        g.friction = OBJECT_FRICTION
        g.condim = 4
        g.rgba = [0.85, 0.25, 0.2, 1.0]
    else:
        g.friction = OBSTACLE_FRICTION
        g.rgba = [0.6, 0.45, 0.3, 1.0]
