"""Exporters: robomimic HDF5 and LeRobot v3.0, loaded back and checked against the dataset."""

import json

import numpy as np
import pytest

import arcade
from arcade.export import export, main, rotation_to_quat_xyzw

h5py = pytest.importorskip("h5py")
pa = pytest.importorskip("pyarrow")
pq = pytest.importorskip("pyarrow.parquet")


@pytest.fixture(scope="module")
def small(bc_dataset, tmp_path_factory):
    """Five episodes of the BC dataset, in a file of their own."""
    ds = arcade.load_dataset(bc_dataset).select(episodes=range(5))
    path = tmp_path_factory.mktemp("export") / "small.mcap"
    arcade.write_dataset(path, ds)
    return path


def test_robomimic_layout(small, tmp_path):
    ds = arcade.load_dataset(small)
    out = tmp_path / "out.hdf5"
    assert main([str(small), "--format", "robomimic", "-o", str(out)]) == 0
    with h5py.File(out, "r") as f:
        data = f["data"]
        keys = sorted(data.keys(), key=lambda k: int(k[5:]))  # robomimic's own ordering
        assert keys == [f"demo_{i}" for i in range(5)]
        assert data.attrs["total"] == ds.num_samples
        env = json.loads(data.attrs["env_args"])
        assert set(env) == {"type", "env_name", "env_kwargs"} and isinstance(env["type"], int)
        assert env["env_name"] == "arcade/pick_and_place"
        assert env["env_kwargs"]["joint_names"] == ds.joint_names
        for i, k in enumerate(keys):
            g, ep = data[k], ds[i]
            n = len(ep.states)
            assert g.attrs["num_samples"] == n
            np.testing.assert_array_equal(g["states"][()], ep.states)
            np.testing.assert_array_equal(g["actions"][()], ep.actions)
            assert g["rewards"].shape == (n,) and g["dones"].shape == (n,)
            assert g["dones"][-1] == 1 and g["dones"][()].sum() == 1
            np.testing.assert_array_equal(g["obs/joint_pos"][()], ep.joints[:-1])
            np.testing.assert_array_equal(g["next_obs/joint_pos"][()], ep.joints[1:])
            np.testing.assert_array_equal(g["obs/eef_pos"][()], ep.ee_poses[:-1, :3, 3])
            assert g["obs/eef_quat"].shape == (n, 4) and g["obs/gripper_closed"].shape == (n, 1)
            assert json.loads(g.attrs["arcade_episode"])["id"] == ep.id
        train = [x.decode() for x in f["mask/train"][()]]
        valid = [x.decode() for x in f["mask/valid"][()]]
        assert sorted(train + valid, key=lambda k: int(k[5:])) == keys and valid
        assert f["mask/original"][()].tolist() == [b"demo_0"]
        assert f["mask/scaled"].dtype.kind == "S"


def test_quaternions_round_trip():
    rng = np.random.default_rng(0)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[q[:, 3] < 0] *= -1
    x, y, z, w = q.T
    R = np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )
    np.testing.assert_allclose(rotation_to_quat_xyzw(R), q, atol=1e-12)


def check_lerobot_layout(root, ds):
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0"
    assert info["total_episodes"] == ds.num_episodes and info["total_frames"] == ds.num_samples
    assert info["fps"] == 30 and info["total_tasks"] == 1 and info["chunks_size"] == 1000
    assert info["robot_type"] == "fetch" and info["splits"] == {"train": f"0:{ds.num_episodes}"}
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    feats = info["features"]
    assert feats["observation.state"]["shape"] == [8] and feats["action"]["shape"] == [8]
    assert feats["observation.state"]["names"] == ds.state_names
    frames = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet")
    cols = set(frames.column_names)
    assert {
        "observation.state",
        "action",
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    } <= cols
    state = np.array(frames.column("observation.state").to_pylist())
    np.testing.assert_allclose(state, ds.states, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.array(frames.column("action").to_pylist()), ds.actions, atol=1e-6)
    np.testing.assert_array_equal(frames.column("episode_index").to_numpy(), ds.sample_episode)
    np.testing.assert_array_equal(frames.column("frame_index").to_numpy(), ds.sample_step)
    np.testing.assert_array_equal(frames.column("index").to_numpy(), np.arange(ds.num_samples))
    np.testing.assert_allclose(frames.column("timestamp").to_numpy(), ds.sample_times_s, atol=1e-5)
    tasks = pq.read_table(root / "meta" / "tasks.parquet")
    assert "task_index" in tasks.column_names
    episodes = pq.read_table(root / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert episodes.column("length").to_pylist() == np.diff(ds.sample_offsets).tolist()
    assert episodes.column("dataset_to_index").to_pylist()[-1] == ds.num_samples
    stats = json.loads((root / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["action"]["mean"], ds.actions.mean(0), atol=1e-6)
    assert {"min", "max", "mean", "std", "count"} <= set(stats["observation.state"])


def test_lerobot_layout_written_with_pyarrow(small, tmp_path):
    ds = arcade.load_dataset(small)
    out = tmp_path / "lerobot"
    assert main([str(small), "--format", "lerobot", "-o", str(out), "--no-official"]) == 0
    check_lerobot_layout(out, ds)
    pd = pytest.importorskip("pandas")
    tasks = pd.read_parquet(out / "meta" / "tasks.parquet")
    assert tasks.index.tolist() == ["pick_and_place"] and tasks["task_index"].tolist() == [0]
    # A second export into a non-empty directory needs --overwrite.
    assert main([str(small), "--format", "lerobot", "-o", str(out), "--no-official"]) == 2
    assert (
        main([str(small), "--format", "lerobot", "-o", str(out), "--no-official", "--overwrite"])
        == 0
    )


def test_lerobot_official_reader_loads_the_export(small, tmp_path):
    pytest.importorskip("lerobot")
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = arcade.load_dataset(small)
    for official in (False, True):
        out = tmp_path / f"lerobot-{official}"
        export(ds, out, "lerobot", use_official=official)
        loaded = LeRobotDataset("arcade/pick_and_place", root=out)
        assert loaded.num_episodes == ds.num_episodes and loaded.num_frames == ds.num_samples
        item = loaded[7]
        np.testing.assert_allclose(item["observation.state"].numpy(), ds.states[7], atol=1e-6)
        np.testing.assert_allclose(item["action"].numpy(), ds.actions[7], atol=1e-6)
        assert item["task"] == "pick_and_place"


def test_export_bad_inputs(small, tmp_path, capsys):
    assert (
        main(
            [str(tmp_path / "missing.mcap"), "--format", "robomimic", "-o", str(tmp_path / "x.h5")]
        )
        == 2
    )
    assert "missing.mcap" in capsys.readouterr().err
    with pytest.raises(arcade.InputError, match="unknown export format"):
        export(small, tmp_path / "x", "rlds")
    assert (
        main([str(small), "--format", "robomimic", "-o", str(tmp_path / "r.h5"), "--roles", "nope"])
        == 2
    )
    assert not (tmp_path / "r.h5").exists()
