"""The ARCADE exception hierarchy.

Every error raised by ARCADE is an :class:`ArcadeError`; the subclasses say
what went wrong, so callers can catch what they mean::

    try:
        q, _, _ = arm.ik(target)
    except arcade.IkError as e:
        print("unreachable:", e)
"""

from arcade._native import (
    ArcadeError,
    DatasetError,
    FileError,
    IkError,
    InputError,
    PlanningError,
    UrdfError,
    ValidationError,
)

__all__ = [
    "ArcadeError",
    "DatasetError",
    "FileError",
    "IkError",
    "InputError",
    "PlanningError",
    "UrdfError",
    "ValidationError",
]
