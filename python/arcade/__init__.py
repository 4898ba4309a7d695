"""ARCADE: scalable demonstration collection and generation for imitation learning.

One demonstration of a robot-arm task becomes hundreds of validated
demonstrations (key poses, IK, RRT-Connect, DTW validation), and a Behavioral
Cloning policy is trained on them. The heavy lifting is in Rust
(``arcade._native``); this package is the Python API.
"""

from arcade import _native
from arcade.errors import (
    ArcadeError,
    DatasetError,
    FileError,
    IkError,
    InputError,
    PlanningError,
    UrdfError,
    ValidationError,
)
from arcade.robot import Group, Robot

__version__: str = _native.__version__

__all__ = [
    "ArcadeError",
    "DatasetError",
    "FileError",
    "Group",
    "IkError",
    "InputError",
    "PlanningError",
    "Robot",
    "UrdfError",
    "ValidationError",
    "__version__",
]
