"""``arcade-export``: ARCADE datasets as robomimic HDF5 or LeRobot v3.0 datasets.

::

    arcade-export scale.mcap --format robomimic -o out.hdf5
    arcade-export scale.mcap --format lerobot -o out_dir/

Both carry the learning view of each episode (``Dataset.states`` / ``Dataset.actions``): an
episode of ``n`` steps gives ``n - 1`` samples, state = joints then the gripper state (0 open,
1 closed), action = next state - state. Layouts (FORMATS.md section 3):

**robomimic** (``h5py``; ``pip install 'arcade[export]'``): group ``data`` with attributes
``total`` (number of samples) and ``env_args`` (JSON: ``type`` 2 (gym-style, an environment
robomimic does not create itself), ``env_name`` ``arcade/<task>``, ``env_kwargs`` with the robot,
group, joint names, state names and rate); ``data/demo_<i>`` (i from 0, in file order) with
attribute ``num_samples`` and ``arcade_episode`` (the episode's JSON metadata), datasets
``actions`` (N, A), ``rewards`` (N,) and ``dones`` (N,) (1 at the last sample: every episode is
a validated demonstration), ``states`` (N, D), ``obs/<key>`` and ``next_obs/<key>`` for
``joint_pos`` (N, dof), ``gripper_closed`` (N, 1), ``eef_pos`` (N, 3) and ``eef_quat`` (N, 4,
x y z w); ``mask/train`` and ``mask/valid`` (split by episode, seeded) and ``mask/<role>`` for
each role present, as arrays of demo names (dtype S).

**LeRobot v3.0**: through the official ``lerobot`` package where it is installed, else written
directly with ``pyarrow``: ``meta/info.json`` (``codebase_version`` ``v3.0``, ``fps``,
``features``, totals, ``chunks_size``, ``data_path``, ``robot_type``, ``splits``),
``meta/tasks.parquet`` (index: the task string, column ``task_index``),
``meta/episodes/chunk-000/file-000.parquet`` (one row per episode: ``episode_index``,
``tasks``, ``length``, ``data/chunk_index``, ``data/file_index``, ``dataset_from_index``,
``dataset_to_index``, ``meta/episodes/*`` and per-episode ``stats/*``), ``meta/stats.json``,
and ``data/chunk-000/file-000.parquet`` with one row per frame: ``observation.state``,
``action`` (float32), ``timestamp`` (float32, s from the episode start), ``frame_index``,
``episode_index``, ``index``, ``task_index`` (int64).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from arcade import __version__
from arcade.dataset import ROLES, Dataset, load_dataset, split_episodes
from arcade.errors import ArcadeError, FileError, InputError

FORMATS = ("robomimic", "lerobot")
LEROBOT_CODEBASE_VERSION = "v3.0"
LEROBOT_CHUNKS_SIZE = 1000
LEROBOT_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
LEROBOT_EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
LEROBOT_VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
#: robomimic's EnvType for an environment it does not construct itself (gym-style).
ROBOMIMIC_ENV_TYPE = 2


def _require(module: str, extra: str = "export") -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this exporter needs {module}: pip install 'arcade[{extra}]'") from e


def rotation_to_quat_xyzw(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) with w >= 0 of rotation matrices (..., 3, 3)."""
    r = np.asarray(rot, dtype=np.float64)
    m00, m11, m22 = r[..., 0, 0], r[..., 1, 1], r[..., 2, 2]
    q = np.empty(r.shape[:-2] + (4,))
    # Shepperd's method, branch-free by picking the largest of the four candidates.
    cand = np.stack(
        [1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1
    )
    k = cand.argmax(-1)
    s = np.sqrt(np.maximum(cand.max(-1), 1e-300)) * 2  # 4 * |component|
    w = np.where(
        k == 0,
        s / 4,
        np.where(
            k == 1,
            (r[..., 2, 1] - r[..., 1, 2]) / s,
            np.where(k == 2, (r[..., 0, 2] - r[..., 2, 0]) / s, (r[..., 1, 0] - r[..., 0, 1]) / s),
        ),
    )
    x = np.where(
        k == 0,
        (r[..., 2, 1] - r[..., 1, 2]) / s,
        np.where(
            k == 1,
            s / 4,
            np.where(k == 2, (r[..., 0, 1] + r[..., 1, 0]) / s, (r[..., 0, 2] + r[..., 2, 0]) / s),
        ),
    )
    y = np.where(
        k == 0,
        (r[..., 0, 2] - r[..., 2, 0]) / s,
        np.where(
            k == 1,
            (r[..., 0, 1] + r[..., 1, 0]) / s,
            np.where(k == 2, s / 4, (r[..., 1, 2] + r[..., 2, 1]) / s),
        ),
    )
    z = np.where(
        k == 0,
        (r[..., 1, 0] - r[..., 0, 1]) / s,
        np.where(
            k == 1,
            (r[..., 0, 2] + r[..., 2, 0]) / s,
            np.where(k == 2, (r[..., 1, 2] + r[..., 2, 1]) / s, s / 4),
        ),
    )
    q[..., 0], q[..., 1], q[..., 2], q[..., 3] = x, y, z, w
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:4] < 0, -q, q)


def estimate_fps(ds: Dataset) -> int:
    """The recording rate (Hz, rounded), from the median step interval."""
    if ds.num_steps < 2:
        return 30
    dt = np.diff(ds.times_s)
    same_episode = np.diff(np.repeat(np.arange(ds.num_episodes), ds.episode_lengths)) == 0
    dt = dt[same_episode]
    if len(dt) == 0 or not np.median(dt) > 0:
        return 30
    return max(1, round(1.0 / float(np.median(dt))))


def _sample_obs(ds: Dataset, e: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """``obs`` and ``next_obs`` of episode ``e``'s samples (steps 0..n-2 and 1..n-1)."""
    ep = ds.episode(e)
    quat = rotation_to_quat_xyzw(ep.ee_poses[:, :3, :3])
    full = {
        "joint_pos": ep.joints,
        "gripper_closed": ep.gripper_closed.astype(np.float64)[:, None],
        "eef_pos": ep.ee_poses[:, :3, 3],
        "eef_quat": quat,
    }
    return {k: v[:-1] for k, v in full.items()}, {k: v[1:] for k, v in full.items()}


def export_robomimic(
    ds: Dataset, out: str | os.PathLike[str], val_fraction: float = 0.1, seed: int = 0
) -> Path:
    """Writes ``ds`` as a robomimic HDF5 file (layout in the module docs), atomically."""
    h5py = _require("h5py")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    fps = estimate_fps(ds)
    env_args = {
        "type": ROBOMIMIC_ENV_TYPE,
        "env_name": f"arcade/{ds.meta.get('task') or 'task'}",
        "env_kwargs": {
            "robot": ds.meta.get("robot"),
            "group": ds.meta.get("group"),
            "joint_names": ds.joint_names,
            "state_names": ds.state_names,
            "action": "delta state (next state - state)",
            "control_freq": fps,
            "arcade_version": __version__,
        },
    }
    names = [f"demo_{e}" for e in range(ds.num_episodes)]
    try:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            total = 0
            for e in range(ds.num_episodes):
                ep = ds.episode(e)
                n = len(ep.states)
                g = data.create_group(names[e])
                g.attrs["num_samples"] = n
                g.attrs["arcade_episode"] = json.dumps(ep.meta)
                g.create_dataset("states", data=ep.states)
                g.create_dataset("actions", data=ep.actions)
                done = np.zeros(n, dtype=np.int64)
                if n:
                    done[-1] = 1
                g.create_dataset("rewards", data=done.astype(np.float64))
                g.create_dataset("dones", data=done)
                obs, next_obs = _sample_obs(ds, e)
                for key, value in obs.items():
                    g.create_dataset(f"obs/{key}", data=value)
                for key, value in next_obs.items():
                    g.create_dataset(f"next_obs/{key}", data=value)
                total += n
            data.attrs["total"] = total
            data.attrs["env_args"] = json.dumps(env_args)
            train, val = split_episodes(ds.num_episodes, val_fraction, seed)
            mask = f.create_group("mask")
            mask.create_dataset("train", data=np.array([names[i] for i in train], dtype="S"))
            mask.create_dataset("valid", data=np.array([names[i] for i in val], dtype="S"))
            for role in ROLES:
                members = [names[i] for i in ds.episode_indices([role])]
                if members:
                    mask.create_dataset(role, data=np.array(members, dtype="S"))
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


def _task_strings(ds: Dataset) -> tuple[list[str], np.ndarray]:
    """Task strings (in first-use order) and the task index of each episode."""
    per_episode = [e.get("task") or ds.meta.get("task") or "arcade" for e in ds.episode_meta]
    tasks: list[str] = []
    for t in per_episode:
        if t not in tasks:
            tasks.append(t)
    return tasks, np.array([tasks.index(t) for t in per_episode], dtype=np.int64)


def _stats(x: np.ndarray) -> dict[str, Any]:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if len(x) == 0:
        z = np.zeros(x.shape[1])
        return {"min": z, "max": z, "mean": z, "std": z, "count": np.array([0])}
    out = {
        "min": x.min(0),
        "max": x.max(0),
        "mean": x.mean(0),
        "std": x.std(0),
        "count": np.array([len(x)]),
    }
    for q in (1, 10, 50, 90, 99):
        out[f"q{q:02d}"] = np.quantile(x, q / 100, axis=0)
    return out


def _lerobot_features(ds: Dataset) -> dict[str, Any]:
    d = ds.state_dim
    return {
        "observation.state": {"dtype": "float32", "shape": [d], "names": ds.state_names},
        "action": {
            "dtype": "float32",
            "shape": [d],
            "names": [f"delta_{n}" for n in ds.state_names],
        },
        "timestamp": {"dtype": "float32", "shape": [1], "names": None},
        "frame_index": {"dtype": "int64", "shape": [1], "names": None},
        "episode_index": {"dtype": "int64", "shape": [1], "names": None},
        "index": {"dtype": "int64", "shape": [1], "names": None},
        "task_index": {"dtype": "int64", "shape": [1], "names": None},
    }


def _frames(ds: Dataset) -> dict[str, np.ndarray]:
    _, task_of_episode = _task_strings(ds)
    return {
        "observation.state": ds.states.astype(np.float32),
        "action": ds.actions.astype(np.float32),
        "timestamp": ds.sample_times_s.astype(np.float32),
        "frame_index": ds.sample_step.astype(np.int64),
        "episode_index": ds.sample_episode.astype(np.int64),
        "index": np.arange(ds.num_samples, dtype=np.int64),
        "task_index": task_of_episode[ds.sample_episode]
        if ds.num_samples
        else np.zeros(0, np.int64),
    }


def _json_ready(stats: dict[str, dict[str, np.ndarray]]) -> dict[str, Any]:
    return {k: {s: np.asarray(v).tolist() for s, v in st.items()} for k, st in stats.items()}


def export_lerobot(
    ds: Dataset,
    out: str | os.PathLike[str],
    repo_id: str | None = None,
    use_official: bool | None = None,
    overwrite: bool = False,
) -> Path:
    """Writes ``ds`` as a LeRobot v3.0 dataset in directory ``out`` (layout in the module docs).

    ``use_official``: True requires the ``lerobot`` package, False never uses it, None (default)
    uses it when it imports. ``overwrite`` replaces an existing ``out``.
    """
    out = Path(out)
    if out.exists():
        if not overwrite and any(out.iterdir()):
            raise FileError(f"output directory is not empty: {out} (pass --overwrite)")
        shutil.rmtree(out)
    repo_id = repo_id or f"arcade/{ds.meta.get('task') or 'dataset'}"
    if use_official is not False:
        try:
            from lerobot.datasets.lerobot_dataset import LeRobotDataset  # noqa: F401
        except ImportError:
            if use_official:
                raise ImportError("use_official=True needs the lerobot package") from None
        else:
            return _export_lerobot_official(ds, out, repo_id)
    return _export_lerobot_pyarrow(ds, out)


def _export_lerobot_official(ds: Dataset, out: Path, repo_id: str) -> Path:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {
        k: {**v, "shape": tuple(v["shape"])}
        for k, v in _lerobot_features(ds).items()
        if k in ("observation.state", "action")
    }
    dataset = LeRobotDataset.create(
        repo_id,
        fps=estimate_fps(ds),
        root=out,
        robot_type=ds.meta.get("robot") or None,
        features=features,
        use_videos=False,
    )
    tasks, task_of_episode = _task_strings(ds)
    for e in range(ds.num_episodes):
        ep = ds.episode(e)
        for i in range(len(ep.states)):
            dataset.add_frame(
                {
                    "observation.state": ep.states[i].astype(np.float32),
                    "action": ep.actions[i].astype(np.float32),
                    "task": tasks[task_of_episode[e]],
                }
            )
        if len(ep.states):
            dataset.save_episode()
    dataset.finalize()
    return out


def _pandas_metadata(index: str | None, columns: list[tuple[str, str, str]]) -> bytes:
    """The ``pandas`` schema metadata, so that pandas reads ``index`` back as the index."""
    return json.dumps(
        {
            "index_columns": [index] if index else [],
            "column_indexes": [],
            "columns": [
                {"name": n, "field_name": n, "pandas_type": pt, "numpy_type": nt, "metadata": None}
                for n, pt, nt in columns
            ],
            "creator": {"library": "arcade", "version": __version__},
            "pandas_version": "2.0.0",
        }
    ).encode()


def _export_lerobot_pyarrow(ds: Dataset, out: Path) -> Path:
    pa = _require("pyarrow")
    pq = _require("pyarrow.parquet")
    tmp = out.with_name(f".{out.name}.tmp-{os.getpid()}")
    if tmp.exists():
        shutil.rmtree(tmp)
    d = ds.state_dim
    frames = _frames(ds)
    tasks, task_of_episode = _task_strings(ds)
    features = _lerobot_features(ds)
    n_eps = ds.num_episodes
    try:
        (tmp / "data" / "chunk-000").mkdir(parents=True)
        (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        vec = pa.list_(pa.float32(), d)
        table = pa.table(
            {
                "observation.state": pa.FixedSizeListArray.from_arrays(
                    pa.array(frames["observation.state"].reshape(-1)), d
                ).cast(vec),
                "action": pa.FixedSizeListArray.from_arrays(
                    pa.array(frames["action"].reshape(-1)), d
                ).cast(vec),
                **{
                    k: pa.array(frames[k])
                    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index")
                },
            }
        )
        hf_features = {
            k: (
                {
                    "feature": {"dtype": v["dtype"], "_type": "Value"},
                    "length": d,
                    "_type": "Sequence",
                }
                if v["shape"] != [1]
                else {"dtype": v["dtype"], "_type": "Value"}
            )
            for k, v in features.items()
        }
        table = table.replace_schema_metadata(
            {"huggingface": json.dumps({"info": {"features": hf_features}})}
        )
        pq.write_table(table, tmp / LEROBOT_DATA_PATH.format(chunk_index=0, file_index=0))

        task_table = pa.table(
            {"task_index": pa.array(np.arange(len(tasks), dtype=np.int64)), "task": pa.array(tasks)}
        )
        task_table = task_table.replace_schema_metadata(
            {
                "pandas": _pandas_metadata(
                    "task", [("task_index", "int64", "int64"), ("task", "unicode", "object")]
                )
            }
        )
        pq.write_table(task_table, tmp / "meta" / "tasks.parquet")

        stats_all = {k: _stats(v) for k, v in frames.items()}
        episodes: dict[str, list[Any]] = {
            "episode_index": list(range(n_eps)),
            "tasks": [[tasks[task_of_episode[e]]] for e in range(n_eps)],
            "length": np.diff(ds.sample_offsets).tolist(),
            "data/chunk_index": [0] * n_eps,
            "data/file_index": [0] * n_eps,
            "dataset_from_index": ds.sample_offsets[:-1].tolist(),
            "dataset_to_index": ds.sample_offsets[1:].tolist(),
            "meta/episodes/chunk_index": [0] * n_eps,
            "meta/episodes/file_index": [0] * n_eps,
        }
        for key in frames:
            for e in range(n_eps):
                a, b = ds.sample_offsets[e], ds.sample_offsets[e + 1]
                for stat, value in _stats(frames[key][a:b]).items():
                    episodes.setdefault(f"stats/{key}/{stat}", []).append(
                        np.asarray(value).tolist()
                    )
        ep_table = pa.table(episodes)
        pq.write_table(ep_table, tmp / LEROBOT_EPISODES_PATH.format(chunk_index=0, file_index=0))

        info = {
            "codebase_version": LEROBOT_CODEBASE_VERSION,
            "robot_type": ds.meta.get("robot") or None,
            "total_episodes": n_eps,
            "total_frames": ds.num_samples,
            "total_tasks": len(tasks),
            "chunks_size": LEROBOT_CHUNKS_SIZE,
            "data_files_size_in_mb": 100,
            "video_files_size_in_mb": 500,
            "fps": estimate_fps(ds),
            "splits": {"train": f"0:{n_eps}"},
            "data_path": LEROBOT_DATA_PATH,
            "video_path": None,
            "features": features,
        }
        (tmp / "meta" / "info.json").write_text(json.dumps(info, indent=4) + "\n")
        (tmp / "meta" / "stats.json").write_text(
            json.dumps(_json_ready(stats_all), indent=4) + "\n"
        )
        tmp.rename(out)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp)
    return out


def export(
    data: str | os.PathLike[str] | Dataset,
    out: str | os.PathLike[str],
    format: str,
    roles: Sequence[str] | None = None,
    **kwargs: Any,
) -> Path:
    """Exports a dataset (path or :class:`Dataset`) in ``format`` (``robomimic`` / ``lerobot``)."""
    if format not in FORMATS:
        raise InputError(f"unknown export format {format!r}: expected one of {list(FORMATS)}")
    ds = data if isinstance(data, Dataset) else load_dataset(data)
    if roles:
        ds = ds.select(roles=roles)
    if format == "robomimic":
        return export_robomimic(ds, out, **kwargs)
    return export_lerobot(ds, out, **kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="arcade-export",
        description="Export an ARCADE dataset as robomimic HDF5 or a LeRobot v3.0 dataset.",
    )
    p.add_argument("data", help="dataset file (.mcap)")
    p.add_argument("--format", required=True, choices=FORMATS)
    p.add_argument(
        "-o", "--output", required=True, help="robomimic: .hdf5 file; lerobot: directory"
    )
    p.add_argument("--roles", help="comma-separated episode roles to export (default: all)")
    p.add_argument("--val-fraction", type=float, default=0.1, help="robomimic mask/valid share")
    p.add_argument("--seed", type=int, default=0, help="seed of the robomimic train/valid split")
    p.add_argument("--repo-id", help="lerobot: dataset repo id (default arcade/<task>)")
    p.add_argument(
        "--no-official",
        action="store_true",
        help="lerobot: write with pyarrow even if lerobot is installed",
    )
    p.add_argument(
        "--overwrite", action="store_true", help="lerobot: replace a non-empty output directory"
    )
    args = p.parse_args(argv)
    try:
        kwargs: dict[str, Any]
        if args.format == "robomimic":
            kwargs = {"val_fraction": args.val_fraction, "seed": args.seed}
        else:
            kwargs = {
                "repo_id": args.repo_id,
                "use_official": False if args.no_official else None,
                "overwrite": args.overwrite,
            }
        roles = args.roles.split(",") if args.roles else None
        ds = load_dataset(args.data, roles=roles)
        out = export(ds, args.output, args.format, **kwargs)
    except (ArcadeError, ImportError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(f"wrote {ds.num_episodes} episodes, {ds.num_samples} samples as {args.format} to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
