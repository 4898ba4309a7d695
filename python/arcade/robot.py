"""Robot models and kinematics (forward, Jacobian, inverse), on NumPy arrays.

>>> import arcade, numpy as np
>>> robot = arcade.Robot.fetch()
>>> arm = robot.group("arm")
>>> pose = arm.fk(np.zeros(7))          # 4x4 pose of gripper_link in base_link
>>> q, pos_err, rot_err = arm.ik(pose)  # raises arcade.IkError if unreachable
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

from arcade import _native

PathLike = Union[str, "os.PathLike[str]"]


def _f64(a: ArrayLike, ndim: int) -> NDArray[np.float64]:
    arr = np.ascontiguousarray(a, dtype=np.float64)
    if arr.ndim != ndim:
        from arcade.errors import InputError

        raise InputError(f"expected a {ndim}-D array, got shape {arr.shape}")
    return arr


class Group:
    """A planning group: the chain from a base link to a tip link, with its joints as variables."""

    def __init__(self, native: _native.Group) -> None:
        self._g = native

    @property
    def name(self) -> str:
        """Group name."""
        return self._g.name

    @property
    def dof(self) -> int:
        """Number of joint variables."""
        return self._g.dof

    @property
    def joint_names(self) -> list[str]:
        """Variable names, in order."""
        return self._g.joint_names

    @property
    def base_link(self) -> str:
        """The frame poses are expressed in."""
        return self._g.base_link

    @property
    def tip_link(self) -> str:
        """The end-effector link."""
        return self._g.tip_link

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower position limits (-inf for continuous joints)."""
        return self._g.lower

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper position limits (+inf for continuous joints)."""
        return self._g.upper

    @property
    def velocity_limits(self) -> NDArray[np.float64]:
        """Velocity limits (rad/s or m/s)."""
        return self._g.velocity_limits

    def fk(self, q: ArrayLike) -> NDArray[np.float64]:
        """Tip pose (4x4) for configuration ``q`` (``dof`` values)."""
        return self._g.fk(_f64(q, 1))

    def fk_batch(self, qs: ArrayLike) -> NDArray[np.float64]:
        """Tip poses ``(n, 4, 4)`` for configurations ``(n, dof)``."""
        return self._g.fk_batch(_f64(qs, 2))

    def jacobian(self, q: ArrayLike) -> NDArray[np.float64]:
        """Geometric Jacobian ``(6, dof)``: rows vx, vy, vz, wx, wy, wz, base frame."""
        return self._g.jacobian(_f64(q, 1))

    def link_poses(self, q: ArrayLike) -> NDArray[np.float64]:
        """Poses ``(n_links, 4, 4)`` of every link, in ``Robot.link_names`` order."""
        return self._g.link_poses(_f64(q, 1))

    def ik(
        self,
        target: ArrayLike,
        seed: ArrayLike | None = None,
        position_tolerance_m: float = 1e-3,
        rotation_tolerance_rad: float = 1e-2,
        max_attempts: int = 40,
        rng_seed: int = 0,
    ) -> tuple[NDArray[np.float64], float, float]:
        """Inverse kinematics for a 4x4 pose or a 3-vector position target.

        Starts from ``seed`` (solutions near it are preferred), then random
        restarts drawn from ``rng_seed``. Returns ``(q, position_error_m,
        rotation_error_rad)``; raises :class:`arcade.IkError` with the best
        residual when no attempt reaches the tolerance.
        """
        t = np.ascontiguousarray(target, dtype=np.float64)
        s = None if seed is None else _f64(seed, 1)
        return self._g.ik(
            t, s, position_tolerance_m, rotation_tolerance_rad, max_attempts, rng_seed
        )

    def __repr__(self) -> str:
        return repr(self._g)


class Robot:
    """A robot model read from a URDF (or the embedded Fetch)."""

    def __init__(self, native: _native.Robot) -> None:
        self._r = native

    @classmethod
    def fetch(cls) -> Robot:
        """The embedded Fetch description."""
        return cls(_native.Robot.fetch())

    @classmethod
    def from_urdf(cls, path: PathLike, package_dirs: Sequence[PathLike] | None = None) -> Robot:
        """Loads a URDF file; ``package_dirs`` are searched for ``package://`` meshes."""
        dirs = None if package_dirs is None else [os.fspath(p) for p in package_dirs]
        return cls(_native.Robot.from_urdf(os.fspath(path), dirs))

    @classmethod
    def from_urdf_string(cls, text: str) -> Robot:
        """Parses URDF text."""
        return cls(_native.Robot.from_urdf_string(text))

    @property
    def name(self) -> str:
        """Robot name."""
        return self._r.name

    @property
    def link_names(self) -> list[str]:
        """Link names, in topological order."""
        return self._r.link_names

    @property
    def joint_names(self) -> list[str]:
        """Joint names, in topological order."""
        return self._r.joint_names

    @property
    def urdf(self) -> str:
        """The URDF text."""
        return self._r.urdf

    def joints(self) -> list[dict]:
        """Joint descriptions: name, type, parent, child, axis, limits."""
        return self._r.joints()

    def group_names(self) -> list[str]:
        """The planning groups (``arm``, ``arm_with_torso`` for Fetch)."""
        return self._r.group_names()

    def group(
        self, name: str, tip: str | None = None, held: Mapping[str, float] | None = None
    ) -> Group:
        """Planning group ``name``, optionally with another tip link; joints outside
        the group are held at ``held[joint]`` (default 0)."""
        return Group(self._r.group(name, tip, None if held is None else dict(held)))

    def __repr__(self) -> str:
        return repr(self._r)
