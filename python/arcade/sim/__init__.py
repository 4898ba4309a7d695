"""Simulation of the paper's tasks in MuJoCo (``pip install 'arcade[sim]'``).

The world is built from the same robot description and scene files the planner uses
(:func:`build_world`); :class:`TaskEnv` runs policies (:func:`rollout`) and recorded joint
trajectories (:func:`replay`) in it and measures Task Completion Error (Reach, Push,
Pick-And-Place) or success (Pouring-Water). See ``docs/simulation.md``.
"""

import ctypes.util as _ctypes_util
import os as _os
import sys as _sys

# MuJoCo picks its OpenGL backend when it is first imported: headless machines render through
# EGL when it is installed (only rendering needs it; see arcade.sim.render).
if (
    "mujoco" not in _sys.modules
    and "MUJOCO_GL" not in _os.environ
    and not _os.environ.get("DISPLAY")
    and _sys.platform.startswith("linux")
    and _ctypes_util.find_library("EGL")
):
    _os.environ["MUJOCO_GL"] = "egl"

from arcade.sim.env import (
    HORIZON_S,
    NO_NOISE,
    Rollout,
    StartNoise,
    TaskEnv,
    initial_configuration,
    replay,
    replay_demo,
    rollout,
)
from arcade.sim.metrics import POUR_HOLD_S, POUR_OVER_CUP_M, POUR_TILT_DEG
from arcade.sim.world import TaskInfo, World, build_world, task_info

#: The tasks, by CLI name.
TASKS = ("reach", "push", "pick_and_place", "pouring")

__all__ = [
    "HORIZON_S",
    "NO_NOISE",
    "POUR_HOLD_S",
    "POUR_OVER_CUP_M",
    "POUR_TILT_DEG",
    "TASKS",
    "Rollout",
    "StartNoise",
    "TaskEnv",
    "TaskInfo",
    "World",
    "build_world",
    "initial_configuration",
    "replay",
    "replay_demo",
    "rollout",
    "task_info",
]
