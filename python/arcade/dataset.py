"""ARCADE datasets in Python: episodes as NumPy arrays, a torch ``Dataset`` on top.

A dataset file (MCAP, ``docs/mcap_layout.md``) is read by one native call into
flat arrays, with no Python loop per step::

    import arcade
    ds = arcade.load_dataset("scale.mcap")
    ds.states.shape, ds.actions.shape      # (N, dof + 1) each
    ds.sample_episode                      # (N,) episode of each row
    ds.episodes[0].meta["role"]            # "original" / "accepted" / "scaled" / "demo"
    train, val = ds.split(val_fraction=0.1, seed=0)   # by episode

The learning view (``arcade_core::demo::Demonstration::state_action``): state =
joints then the gripper state (0 open, 1 closed); action = next state - state;
an episode of ``n`` steps gives ``n - 1`` samples. ``TransitionDataset`` (needs
torch) serves ``(state, action)`` pairs as float32 tensors.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from arcade import _native
from arcade.errors import InputError

#: Episode roles inside a dataset (``EpisodeRole`` in arcade-core).
ROLES = ("demo", "original", "accepted", "scaled")
#: Episode sources (``DemoSource`` in arcade-core).
SOURCES = ("ar", "kinesthetic", "scripted", "generated")
#: Name of the gripper column of a state / action row.
GRIPPER_COLUMN = "gripper_closed"

_EPISODE_KEYS = (
    "id",
    "source",
    "role",
    "parent",
    "seed",
    "candidate_index",
    "task",
    "robot",
    "group",
    "accepted",
    "waypoint_indices",
    "key_pose_indices",
)


@dataclass(frozen=True)
class Episode:
    """One episode of a :class:`Dataset`: views into the dataset's arrays (no copies).

    ``times_s`` (n,), ``joints`` (n, dof), ``ee_poses`` (n, 4, 4) in the base frame,
    ``gripper_closed`` (n,) bool, ``finger_opening_m`` (n,) or None; ``states`` and
    ``actions`` (n - 1, dof + 1): the learning view.
    """

    index: int
    meta: dict[str, Any]
    joint_names: list[str]
    times_s: NDArray[np.float64]
    joints: NDArray[np.float64]
    ee_poses: NDArray[np.float64]
    gripper_closed: NDArray[np.bool_]
    finger_opening_m: NDArray[np.float64] | None
    states: NDArray[np.float64]
    actions: NDArray[np.float64]

    @property
    def id(self) -> str:
        return self.meta["id"]

    @property
    def role(self) -> str:
        return self.meta.get("role", "demo")

    @property
    def source(self) -> str:
        return self.meta["source"]

    def __len__(self) -> int:
        return len(self.times_s)

    def to_native(self) -> _native.Demonstration:
        """The episode as a native ``Demonstration`` (for writing)."""
        meta = {k: self.meta[k] for k in _EPISODE_KEYS if k in self.meta}
        return _native.Demonstration(
            meta,
            list(self.joint_names),
            np.ascontiguousarray(self.times_s, dtype=np.float64),
            np.ascontiguousarray(self.joints, dtype=np.float64),
            np.ascontiguousarray(self.ee_poses, dtype=np.float64),
            np.ascontiguousarray(self.gripper_closed, dtype=bool),
            None
            if self.finger_opening_m is None
            else np.ascontiguousarray(self.finger_opening_m, dtype=np.float64),
        )


class Dataset:
    """Episodes concatenated into flat NumPy arrays (see the module docs).

    Per step (``T`` rows): ``times_s``, ``joints``, ``ee_poses``, ``gripper_closed``,
    ``finger_opening_m`` (NaN where not recorded), ``step_offsets`` (E + 1,).
    Per sample (``N = T - E`` rows): ``states``, ``actions``, ``sample_episode``,
    ``sample_step``, ``sample_times_s``, ``sample_offsets`` (E + 1,).
    Per episode: ``episode_meta`` (list of dicts), ``roles`` (E,) str array,
    ``episode_lengths`` (E,).
    """

    def __init__(self, arrays: dict[str, Any], meta: dict[str, Any], urdf: str | None = None):
        self.meta: dict[str, Any] = dict(meta)
        self.urdf: str | None = urdf
        self.joint_names: list[str] = list(arrays["joint_names"])
        self.episode_meta: list[dict[str, Any]] = [dict(e) for e in arrays["episodes"]]
        self.step_offsets: NDArray[np.int64] = np.asarray(arrays["step_offsets"], dtype=np.int64)
        self.times_s: NDArray[np.float64] = arrays["times_s"]
        self.joints: NDArray[np.float64] = arrays["joints"]
        self.ee_poses: NDArray[np.float64] = arrays["ee_poses"]
        self.gripper_closed: NDArray[np.bool_] = arrays["gripper_closed"]
        self.finger_opening_m: NDArray[np.float64] = arrays["finger_opening_m"]
        self.sample_offsets: NDArray[np.int64] = np.asarray(
            arrays["sample_offsets"], dtype=np.int64
        )
        self.states: NDArray[np.float64] = arrays["states"]
        self.actions: NDArray[np.float64] = arrays["actions"]
        self.sample_episode: NDArray[np.int64] = arrays["sample_episode"]
        self.sample_step: NDArray[np.int64] = arrays["sample_step"]
        if len(self.sample_episode):
            rows = self.step_offsets[self.sample_episode] + self.sample_step
            self.sample_times_s: NDArray[np.float64] = self.times_s[rows]
        else:
            self.sample_times_s = np.zeros(0)
        self.roles: NDArray[np.str_] = np.array(
            [e.get("role", "demo") for e in self.episode_meta], dtype=str
        )
        self.episode_lengths: NDArray[np.int64] = np.diff(self.step_offsets)

    # -- shape facts -------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def state_dim(self) -> int:
        """Width of a state / action row (joints + gripper)."""
        return self.dof + 1

    @property
    def state_names(self) -> list[str]:
        """Column names of a state / action row."""
        return [*self.joint_names, GRIPPER_COLUMN]

    @property
    def num_episodes(self) -> int:
        return len(self.episode_meta)

    @property
    def num_samples(self) -> int:
        return len(self.states)

    @property
    def num_steps(self) -> int:
        return len(self.times_s)

    def __len__(self) -> int:
        return self.num_episodes

    def __repr__(self) -> str:
        counts = {r: int((self.roles == r).sum()) for r in ROLES if (self.roles == r).any()}
        return (
            f"Dataset(episodes={self.num_episodes}, samples={self.num_samples}, "
            f"joints={self.dof}, roles={counts}, task={self.meta.get('task')!r})"
        )

    # -- episodes ----------------------------------------------------------------------------
    def episode(self, index: int) -> Episode:
        """Episode ``index`` (negative counts from the end) as views into the arrays."""
        n = self.num_episodes
        if not -n <= index < n:
            raise IndexError(f"episode {index} out of range ({n} episodes)")
        index %= n
        a, b = int(self.step_offsets[index]), int(self.step_offsets[index + 1])
        sa, sb = int(self.sample_offsets[index]), int(self.sample_offsets[index + 1])
        meta = self.episode_meta[index]
        return Episode(
            index=index,
            meta=meta,
            joint_names=self.joint_names,
            times_s=self.times_s[a:b],
            joints=self.joints[a:b],
            ee_poses=self.ee_poses[a:b],
            gripper_closed=self.gripper_closed[a:b],
            finger_opening_m=self.finger_opening_m[a:b] if meta.get("has_finger_opening") else None,
            states=self.states[sa:sb],
            actions=self.actions[sa:sb],
        )

    @property
    def episodes(self) -> list[Episode]:
        """All episodes, in file order."""
        return [self.episode(i) for i in range(self.num_episodes)]

    def __iter__(self) -> Iterator[Episode]:
        return (self.episode(i) for i in range(self.num_episodes))

    def __getitem__(self, index: int) -> Episode:
        return self.episode(index)

    def episode_indices(self, roles: Iterable[str] | None = None) -> NDArray[np.int64]:
        """Indices of the episodes whose role is in ``roles`` (all when None)."""
        if roles is None:
            return np.arange(self.num_episodes)
        roles = _check_roles(roles)
        return np.flatnonzero(np.isin(self.roles, list(roles)))

    # -- subsets -----------------------------------------------------------------------------
    def select(
        self,
        episodes: Sequence[int] | None = None,
        roles: Iterable[str] | None = None,
    ) -> Dataset:
        """A new dataset of the given episodes (indices, in that order) and/or roles."""
        idx = self.episode_indices(roles)
        if episodes is not None:
            wanted = np.asarray(list(episodes), dtype=np.int64)
            if wanted.size and (wanted.min() < 0 or wanted.max() >= self.num_episodes):
                raise InputError(
                    f"episode indices must lie in [0, {self.num_episodes}), got {wanted.tolist()}"
                )
            idx = wanted[np.isin(wanted, idx)]
        return self._take(idx)

    def _take(self, idx: NDArray[np.int64]) -> Dataset:
        def rows(offsets: NDArray[np.int64]) -> NDArray[np.int64]:
            parts = [np.arange(offsets[i], offsets[i + 1]) for i in idx]
            return np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)

        steps, samples = rows(self.step_offsets), rows(self.sample_offsets)
        lengths = self.episode_lengths[idx]
        n_samples = np.diff(self.sample_offsets)[idx]
        new_sample_episode = np.repeat(np.arange(len(idx)), n_samples)
        arrays = {
            "joint_names": self.joint_names,
            "episodes": [self.episode_meta[i] for i in idx],
            "step_offsets": np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64),
            "times_s": self.times_s[steps],
            "joints": self.joints[steps],
            "ee_poses": self.ee_poses[steps],
            "gripper_closed": self.gripper_closed[steps],
            "finger_opening_m": self.finger_opening_m[steps],
            "sample_offsets": np.concatenate([[0], np.cumsum(n_samples)]).astype(np.int64),
            "states": self.states[samples],
            "actions": self.actions[samples],
            "sample_episode": new_sample_episode.astype(np.int64),
            "sample_step": self.sample_step[samples],
        }
        return Dataset(arrays, self.meta, self.urdf)

    def split(self, val_fraction: float = 0.1, seed: int = 0) -> tuple[Dataset, Dataset]:
        """Splits by episode: ``(train, validation)``; see :func:`split_episodes`."""
        train, val = split_episodes(self.num_episodes, val_fraction, seed)
        return self._take(train), self._take(val)

    # -- conversion --------------------------------------------------------------------------
    def to_native(self) -> list[_native.Demonstration]:
        """The episodes as native ``Demonstration`` objects."""
        return [e.to_native() for e in self]

    def to_torch(self, device: Any = None) -> Any:
        """A :class:`TransitionDataset` over this dataset's samples (needs torch)."""
        return _transition_dataset_class()(self, device=device)

    @classmethod
    def from_episodes(
        cls,
        episodes: Iterable[_native.Demonstration | Episode],
        meta: dict[str, Any] | None = None,
        urdf: str | None = None,
    ) -> Dataset:
        """A dataset from in-memory episodes (native or :class:`Episode`)."""
        natives = [e.to_native() if isinstance(e, Episode) else e for e in episodes]
        arrays = _native.episodes_to_arrays(natives)
        return cls(arrays, meta if meta is not None else _default_meta(arrays), urdf)


def _check_roles(roles: Iterable[str]) -> list[str]:
    roles = [roles] if isinstance(roles, str) else list(roles)
    bad = [r for r in roles if r not in ROLES]
    if bad:
        raise InputError(f"unknown episode role(s) {bad}: expected some of {list(ROLES)}")
    return roles


def _default_meta(arrays: dict[str, Any]) -> dict[str, Any]:
    first = arrays["episodes"][0] if arrays["episodes"] else {}
    return {
        "robot": first.get("robot", ""),
        "group": first.get("group", ""),
        "joint_names": list(arrays["joint_names"]),
        "task": first.get("task"),
        "beta": None,
        "seed": None,
        "extra": {},
    }


def split_episodes(
    num_episodes: int, val_fraction: float = 0.1, seed: int = 0
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Episode indices ``(train, validation)``, sorted, from a seeded permutation.

    The validation set has ``round(val_fraction * num_episodes)`` episodes, at least one when
    ``val_fraction > 0`` and there are two or more episodes, and never all of them.
    """
    if not 0.0 <= val_fraction < 1.0 or not np.isfinite(val_fraction):
        raise InputError(f"val_fraction must lie in [0, 1), got {val_fraction}")
    n_val = round(val_fraction * num_episodes)
    if val_fraction > 0 and num_episodes >= 2:
        n_val = min(max(n_val, 1), num_episodes - 1)
    else:
        n_val = 0
    perm = np.random.default_rng(seed).permutation(num_episodes)
    return np.sort(perm[n_val:]).astype(np.int64), np.sort(perm[:n_val]).astype(np.int64)


def load_dataset(path: str | os.PathLike[str], roles: Iterable[str] | None = None) -> Dataset:
    """Reads a dataset file into a :class:`Dataset` (one native call, GIL released).

    ``roles`` keeps only the episodes with those roles (e.g. ``["accepted", "scaled"]``).
    Raises ``FileError`` (missing / unreadable), ``DatasetError`` (malformed file, episodes
    with different joints), ``InputError`` (unknown role).
    """
    if roles is not None:
        roles = _check_roles(roles)
    raw = _native.load_arrays(os.fspath(path))
    ds = Dataset(raw, raw["meta"], raw["urdf"])
    return ds if roles is None else ds.select(roles=roles)


def write_dataset(
    path: str | os.PathLike[str],
    episodes: Dataset | Iterable[_native.Demonstration | Episode],
    meta: dict[str, Any] | None = None,
    urdf: str | None = None,
) -> None:
    """Writes episodes to a dataset file, atomically (nothing at ``path`` until it succeeds).

    ``episodes`` is a :class:`Dataset` (its ``meta`` and ``urdf`` are the defaults) or a list of
    :class:`Episode` / native ``Demonstration``. ``meta`` takes the ``DatasetMeta`` keys
    (``robot``, ``group``, ``joint_names``, ``task``, ``beta``, ``seed``, ``extra``); missing keys
    come from the first episode. Raises ``InputError`` on invalid episodes or metadata.
    """
    if isinstance(episodes, Dataset):
        natives = episodes.to_native()
        base_meta = dict(episodes.meta)
        urdf = urdf if urdf is not None else episodes.urdf
    else:
        natives = [e.to_native() if isinstance(e, Episode) else e for e in episodes]
        base_meta = {}
    if not base_meta and natives:
        first = natives[0].meta
        base_meta = {
            "robot": first["robot"],
            "group": first["group"],
            "joint_names": natives[0].joint_names,
            "task": first.get("task"),
        }
    full = {"task": None, "beta": None, "seed": None, "extra": {}, **base_meta, **(meta or {})}
    # Every row of a dataset must mean the same joints (the reader enforces it too).
    for e in natives:
        if list(e.joint_names) != list(full.get("joint_names", e.joint_names)):
            raise InputError(
                f"episode '{e.meta['id']}' has joints {e.joint_names}, the dataset "
                f"{full['joint_names']}"
            )
    _native.write_dataset(os.fspath(path), full, natives, urdf)


def make_episode(
    joints: NDArray[np.float64],
    gripper_closed: NDArray[np.bool_],
    *,
    joint_names: Sequence[str],
    meta: dict[str, Any],
    times_s: NDArray[np.float64] | None = None,
    rate_hz: float = 30.0,
    ee_poses: NDArray[np.float64] | None = None,
    group: Any = None,
    finger_opening_m: NDArray[np.float64] | None = None,
) -> _native.Demonstration:
    """Builds a native ``Demonstration`` from arrays, filling what can be derived.

    ``times_s`` defaults to ``i / rate_hz``; ``ee_poses`` to the forward kinematics of
    ``group`` (an :class:`arcade.Group`), or identity matrices without one. ``meta`` needs
    ``id``; ``source`` defaults to ``generated``, ``robot`` / ``group`` to ``fetch`` / ``arm``.
    Raises ``InputError`` on wrong shapes and non-finite values.
    """
    joints = np.ascontiguousarray(joints, dtype=np.float64)
    if joints.ndim != 2:
        raise InputError(f"joints must have shape (n, dof), got {joints.shape}")
    n = len(joints)
    if times_s is None:
        times_s = np.arange(n, dtype=np.float64) / rate_hz
    if ee_poses is None:
        if group is not None:
            if not np.isfinite(joints).all():
                raise InputError("joints contain a non-finite value")
            ee_poses = group.fk_batch(joints)
        else:
            ee_poses = np.broadcast_to(np.eye(4), (n, 4, 4))
    full_meta = {"source": "generated", "robot": "fetch", "group": "arm", **meta}
    return _native.Demonstration(
        full_meta,
        list(joint_names),
        np.ascontiguousarray(times_s, dtype=np.float64),
        joints,
        np.ascontiguousarray(ee_poses, dtype=np.float64),
        np.ascontiguousarray(gripper_closed, dtype=bool),
        None if finger_opening_m is None else np.ascontiguousarray(finger_opening_m, np.float64),
    )


def detect_key_poses(
    episode: Episode | _native.Demonstration,
    half_window: int | None = None,
    sharp_turn_angle_rad: float | None = None,
    dense_region_m: float | None = None,
    min_arm_m: float | None = None,
) -> list[dict[str, Any]]:
    """The Key-Poses Detector (Algorithm 1) on an episode: grasp, release and corner steps.

    Parameters left as None take the library defaults. Returns dicts with ``index``,
    ``reason`` and, for corners, ``angle_rad`` and ``density_m``.
    """
    poses = np.asarray(episode.ee_poses)
    return _native.detect_key_poses(
        np.ascontiguousarray(poses[:, :3, 3]),
        np.ascontiguousarray(episode.gripper_closed, dtype=bool),
        half_window,
        sharp_turn_angle_rad,
        dense_region_m,
        min_arm_m,
    )


def sample_waypoints(
    length: int, key_poses: Sequence[int], min_gap: int, max_gap: int, seed: int = 0
) -> NDArray[np.int64]:
    """Waypoint indices: one every ``t`` steps, ``t ~ U[min_gap, max_gap]``, plus both ends
    and every key pose (sorted, unique)."""
    return _native.sample_waypoints(length, list(key_poses), min_gap, max_gap, seed)


# -- torch -------------------------------------------------------------------------------------
_TRANSITION_DATASET: Any = None


def _transition_dataset_class() -> Any:
    """Builds :class:`TransitionDataset` on first use, so that importing arcade needs no torch."""
    global _TRANSITION_DATASET
    if _TRANSITION_DATASET is not None:
        return _TRANSITION_DATASET
    try:
        import torch
        from torch.utils.data import Dataset as TorchDataset
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError("TransitionDataset needs torch: pip install 'arcade[train]'") from e

    class TransitionDataset(TorchDataset):
        """``(state, action)`` pairs of an ARCADE dataset as float32 tensors.

        Built from a :class:`Dataset` or a path; ``roles`` and ``episodes`` select episodes
        (see :meth:`Dataset.select`). Item ``i`` is ``(states[i], actions[i])``; the
        tensors live on ``device`` (CPU by default), built once, so a DataLoader's workers
        only index them.
        """

        def __init__(
            self,
            data: Dataset | str | os.PathLike[str],
            roles: Iterable[str] | None = None,
            episodes: Sequence[int] | None = None,
            device: Any = None,
        ):
            ds = data if isinstance(data, Dataset) else load_dataset(data)
            if roles is not None or episodes is not None:
                ds = ds.select(episodes=episodes, roles=roles)
            self.dataset = ds
            self.states = torch.as_tensor(ds.states, dtype=torch.float32, device=device)
            self.actions = torch.as_tensor(ds.actions, dtype=torch.float32, device=device)
            self.episode_index = torch.as_tensor(ds.sample_episode, device=device)

        def __len__(self) -> int:
            return len(self.states)

        def __getitem__(self, i: int) -> tuple[Any, Any]:
            return self.states[i], self.actions[i]

    TransitionDataset.__module__ = __name__
    TransitionDataset.__qualname__ = "TransitionDataset"
    _TRANSITION_DATASET = TransitionDataset
    return TransitionDataset


def __getattr__(name: str) -> Any:
    if name == "TransitionDataset":
        return _transition_dataset_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
