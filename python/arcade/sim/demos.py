"""The built-in demonstrations of the tasks as objects and as dataset files (the same episode and
file facts as ``arcade-cli demo``), for replay checks and for the study."""

from __future__ import annotations

import os
from typing import Any

from arcade import _native
from arcade.dataset import write_dataset
from arcade.sim.world import task_info


def builtin_demo(task: str, source: str = "ar", seed: int = 0) -> Any:
    """The built-in demonstration of ``task`` recorded as ``source`` (``ar`` or
    ``kinesthetic``), seeded, with its key poses: a native ``Demonstration``."""
    return _native.builtin_demo(task, source, seed)


def write_builtin_demo(
    path: str | os.PathLike[str], task: str, source: str = "ar", seed: int = 0
) -> Any:
    """Writes the built-in demonstration to a dataset file that ``arcade.generate`` /
    ``arcade-cli generate`` read as ``arcade-cli demo`` writes it (the held torso and the tip
    link in the file's metadata); returns the demonstration."""
    demo = builtin_demo(task, source, seed)
    info = task_info(task)
    write_dataset(
        path,
        [demo],
        meta={
            "task": info.name,
            "seed": seed,
            "extra": {
                "held_joints": {info.torso_joint: info.torso_height_m},
                "tip_link": "gripper_link",
                "tool": "arcade.sim",
            },
        },
        urdf=_native.Robot.fetch().urdf,
    )
    return demo
