"""Dataset bindings: values against the official MCAP reader, round trips, subsets, bad input."""

import json

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

import arcade
from arcade import _native

ARM = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "upperarm_roll_joint",
    "elbow_flex_joint",
    "forearm_roll_joint",
    "wrist_flex_joint",
    "wrist_roll_joint",
]


def official(path):
    """Per-topic message lists and stamps (ns) from mcap_ros2."""
    out = {}
    for m in read_ros2_messages(str(path)):
        out.setdefault(m.channel.topic, []).append(m)
    return out


def stamp_ns(msg):
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def quat_to_matrix(x, y, z, w):
    n = np.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_load_matches_the_official_reader(demo_file):
    ds = arcade.load_dataset(demo_file)
    msgs = official(demo_file)
    (episode_msg,) = msgs["/arcade/episode"]
    info = json.loads(episode_msg.ros_msg.data)
    n = info["length"]
    assert ds.num_episodes == 1 and ds.num_steps == n and ds.num_samples == n - 1
    assert ds.joint_names == ARM == info["joint_names"]
    assert ds.meta["robot"] == "fetch" and ds.meta["task"] == "pick_and_place"
    assert ds.urdf == msgs["/robot_description"][0].ros_msg.data

    joints = np.array([m.ros_msg.position[:7] for m in msgs["/joint_states"]])
    assert list(msgs["/joint_states"][0].ros_msg.name[:7]) == ARM
    np.testing.assert_array_equal(ds.joints, joints)
    stamps = np.array([stamp_ns(m.ros_msg) for m in msgs["/joint_states"]])
    np.testing.assert_allclose(ds.times_s, (stamps - info["start_time_ns"]) / 1e9, atol=1e-9)
    gripper = np.array([m.ros_msg.data for m in msgs["/arcade/gripper_closed"]])
    np.testing.assert_array_equal(ds.gripper_closed, gripper)
    pos = np.array(
        [
            [p.pose.position.x, p.pose.position.y, p.pose.position.z]
            for p in (m.ros_msg for m in msgs["/arcade/ee_pose"])
        ]
    )
    np.testing.assert_array_equal(ds.ee_poses[:, :3, 3], pos)
    o = msgs["/arcade/ee_pose"][10].ros_msg.pose.orientation
    np.testing.assert_allclose(
        ds.ee_poses[10, :3, :3], quat_to_matrix(o.x, o.y, o.z, o.w), atol=1e-12
    )
    np.testing.assert_array_equal(ds.ee_poses[:, 3], np.tile([0, 0, 0, 1.0], (n, 1)))

    # The learning view, recomputed from the official reader's values.
    state = np.hstack([joints, gripper[:, None].astype(float)])
    np.testing.assert_array_equal(ds.states, state[:-1])
    np.testing.assert_array_equal(ds.actions, state[1:] - state[:-1])
    np.testing.assert_array_equal(ds.sample_episode, np.zeros(n - 1))
    np.testing.assert_array_equal(ds.sample_step, np.arange(n - 1))
    np.testing.assert_array_equal(ds.sample_times_s, ds.times_s[:-1])
    assert ds.state_names == [*ARM, "gripper_closed"]

    meta = ds.episode_meta[0]
    for key in ("id", "source", "role", "seed", "task", "robot", "group", "key_pose_indices"):
        assert meta[key] == info[key], key
    assert meta["length"] == n and meta["has_finger_opening"] == info["has_finger_opening"]
    assert ds.episodes[0].finger_opening_m is None


def test_native_reader_and_read_dataset_agree_with_load(demo_file):
    ds = arcade.load_dataset(demo_file)
    reader = arcade.DatasetReader(demo_file)
    assert reader.episode_count == len(reader) == 1 and reader.meta == ds.meta
    (demo,) = list(reader)
    np.testing.assert_array_equal(demo.joints, ds.joints)
    states, actions = demo.state_action()
    np.testing.assert_array_equal(states, ds.states)
    np.testing.assert_array_equal(actions, ds.actions)
    whole = _native.read_dataset(demo_file)
    assert whole["meta"] == ds.meta and len(whole["episodes"]) == 1
    np.testing.assert_array_equal(whole["episodes"][0].ee_poses, ds.ee_poses)


def test_key_poses_match_the_cli_and_waypoints_keep_them(demo_file):
    ds = arcade.load_dataset(demo_file)
    keys = arcade.detect_key_poses(ds.episodes[0])
    # The file stores each key-pose step once (a step can be a grasp and a corner).
    assert sorted({k["index"] for k in keys}) == ds.episode_meta[0]["key_pose_indices"]
    assert {k["reason"] for k in keys} >= {"grasp", "release"}
    corner = [k for k in keys if k["reason"] == "corner"]
    assert all(k["angle_rad"] > 0 and k["density_m"] >= 0 for k in corner)
    idx = [k["index"] for k in keys]
    w = arcade.sample_waypoints(ds.num_steps, idx, 5, 15, seed=7)
    assert w[0] == 0 and w[-1] == ds.num_steps - 1 and set(idx) <= set(w.tolist())
    assert np.all(np.diff(w) > 0)
    np.testing.assert_array_equal(w, arcade.sample_waypoints(ds.num_steps, idx, 5, 15, seed=7))


def synthetic(n_episodes=4, steps=30, seed=0):
    """Episodes with Fetch FK poses, made through the binding."""
    rng = np.random.default_rng(seed)
    arm = arcade.Robot.fetch().group("arm")
    eps = []
    for e in range(n_episodes):
        q0 = rng.uniform(-0.5, 0.5, 7)
        q = q0 + np.cumsum(rng.normal(0, 0.01, (steps + e, 7)), axis=0)
        g = np.arange(steps + e) >= (steps + e) // 2
        role = arcade.ROLES[e % 4]
        eps.append(
            arcade.make_episode(
                q,
                g,
                joint_names=arm.joint_names,
                group=arm,
                meta={"id": f"ep{e}", "role": role, "seed": e, "task": "push"},
                finger_opening_m=np.where(g, 0.0, 0.1) if e % 2 else None,
            )
        )
    return eps


def test_round_trip_write_read(tmp_path):
    eps = synthetic()
    path = tmp_path / "syn.mcap"
    arcade.write_dataset(path, eps, meta={"task": "push", "beta": 0.95, "extra": {"n": 4}})
    ds = arcade.load_dataset(path)
    assert ds.num_episodes == 4 and ds.meta["beta"] == 0.95 and ds.meta["extra"] == {"n": 4}
    assert ds.roles.tolist() == list(arcade.ROLES)
    for ep, native in zip(ds, eps):
        np.testing.assert_array_equal(ep.joints, native.joints)
        np.testing.assert_allclose(ep.times_s, native.times_s, atol=1e-9)
        np.testing.assert_allclose(ep.ee_poses, native.ee_poses, atol=1e-12)
        np.testing.assert_array_equal(ep.gripper_closed, native.gripper_closed)
        if native.finger_opening_m is None:
            assert ep.finger_opening_m is None
        else:
            np.testing.assert_allclose(ep.finger_opening_m, native.finger_opening_m, atol=1e-15)
        assert ep.meta["id"] == native.meta["id"] and ep.role == native.meta["role"]
    # Dataset -> file -> Dataset keeps everything.
    again = tmp_path / "again.mcap"
    arcade.write_dataset(again, ds)
    ds2 = arcade.load_dataset(again)
    assert ds2.meta == ds.meta and ds2.episode_meta == ds.episode_meta and ds2.urdf == ds.urdf
    for name in ("joints", "states", "actions", "gripper_closed", "step_offsets", "sample_offsets"):
        np.testing.assert_array_equal(getattr(ds2, name), getattr(ds, name))
    # The streaming writer writes the same episodes.
    streamed = tmp_path / "streamed.mcap"
    w = arcade.DatasetWriter(streamed, ds.meta)
    for e in eps:
        w.write_episode(e)
    assert w.episode_count == 4 and w.base_frame == "base_link"
    w.finish()
    np.testing.assert_array_equal(arcade.load_dataset(streamed).states, ds.states)
    with pytest.raises(arcade.DatasetError, match="already finished"):
        w.finish()


def test_select_roles_and_split_by_episode(tmp_path):
    ds = arcade.Dataset.from_episodes(synthetic(n_episodes=8))
    scaled = ds.select(roles=["scaled", "accepted"])
    assert set(scaled.roles.tolist()) == {"scaled", "accepted"} and scaled.num_episodes == 4
    for k, e in enumerate(ds.episode_indices(["scaled", "accepted"])):
        np.testing.assert_array_equal(scaled[k].states, ds[int(e)].states)
    assert scaled.sample_episode.max() == 3 and scaled.sample_offsets[-1] == scaled.num_samples
    train, val = ds.split(val_fraction=0.25, seed=1)
    assert train.num_episodes == 6 and val.num_episodes == 2
    ids = {m["id"] for m in train.episode_meta} | {m["id"] for m in val.episode_meta}
    assert len(ids) == 8
    assert train.num_samples + val.num_samples == ds.num_samples
    _, v2 = ds.split(val_fraction=0.25, seed=1)
    assert [m["id"] for m in v2.episode_meta] == [m["id"] for m in val.episode_meta]
    with pytest.raises(arcade.InputError, match="unknown episode role"):
        ds.select(roles=["bogus"])


def test_transition_dataset_serves_float32_pairs(tmp_path):
    torch = pytest.importorskip("torch")
    from arcade.dataset import TransitionDataset

    ds = arcade.Dataset.from_episodes(synthetic())
    td = TransitionDataset(ds, roles=["scaled", "original"])
    sel = ds.select(roles=["scaled", "original"])
    assert len(td) == sel.num_samples
    s, a = td[3]
    assert s.dtype == torch.float32 and s.shape == (8,)
    np.testing.assert_allclose(a.numpy(), sel.actions[3], rtol=1e-6)
    batch = next(iter(torch.utils.data.DataLoader(td, batch_size=5)))
    assert batch[0].shape == (5, 8)


# -- bad input ---------------------------------------------------------------------------------


def test_missing_and_malformed_files(tmp_path, demo_file):
    with pytest.raises(arcade.FileError, match="nope.mcap"):
        arcade.load_dataset(tmp_path / "nope.mcap")
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all" * 10)
    with pytest.raises(arcade.DatasetError):
        arcade.load_dataset(junk)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(demo_file.read_bytes()[:5000])
    with pytest.raises(arcade.DatasetError):
        arcade.load_dataset(cut)
    with pytest.raises(arcade.DatasetError):
        list(arcade.DatasetReader(cut))


def meta(**kw):
    return {"id": "x", "source": "generated", "robot": "fetch", "group": "arm", **kw}


def test_bad_demonstrations_raise_input_errors():
    n = 5
    t, q, g = np.arange(n) / 30.0, np.zeros((n, 2)), np.zeros(n, bool)
    T = np.tile(np.eye(4), (n, 1, 1))
    Demo = arcade.Demonstration
    Demo(meta(), ["a", "b"], t, q, T, g)  # fine
    with pytest.raises(arcade.InputError, match="joints must have shape"):
        Demo(meta(), ["a", "b", "c"], t, q, T, g)
    with pytest.raises(arcade.InputError, match="ee_poses"):
        Demo(meta(), ["a", "b"], t, q, T[:3], g)
    bad_q = q.copy()
    bad_q[2, 1] = np.nan
    with pytest.raises(arcade.InputError, match="not finite"):
        Demo(meta(), ["a", "b"], t, bad_q, T, g)
    with pytest.raises(arcade.InputError, match="not increasing"):
        Demo(meta(), ["a", "b"], t[::-1].copy(), q, T, g)
    bad_T = T.copy()
    bad_T[1, 0, 0] = 3.0
    with pytest.raises(arcade.InputError, match="orthonormal"):
        Demo(meta(), ["a", "b"], t, q, bad_T, g)
    with pytest.raises(arcade.InputError, match="episode metadata"):
        Demo({"id": "x"}, ["a", "b"], t, q, T, g)
    with pytest.raises(arcade.InputError, match="episode metadata"):
        Demo(meta(source="martian"), ["a", "b"], t, q, T, g)
    with pytest.raises(arcade.InputError, match="shape"):
        arcade.make_episode(np.zeros(5), g, joint_names=["a"], meta={"id": "y"})
    with pytest.raises(arcade.InputError, match="shape"):
        _native.detect_key_poses(np.zeros((n, 2)), g)
    with pytest.raises(arcade.InputError, match="non-finite"):
        _native.detect_key_poses(np.full((n, 3), np.nan), g)


def test_episodes_with_other_joints_and_bad_writes(tmp_path):
    n = 4
    t, g, T = np.arange(n) / 30.0, np.zeros(n, bool), np.tile(np.eye(4), (n, 1, 1))
    a = arcade.Demonstration(meta(id="a"), ["j1"], t, np.zeros((n, 1)), T, g)
    b = arcade.Demonstration(meta(id="b"), ["j2"], t, np.zeros((n, 1)), T, g)
    with pytest.raises(arcade.InputError, match="differ"):
        arcade.Dataset.from_episodes([a, b])
    path = tmp_path / "mixed.mcap"
    with pytest.raises(arcade.ArcadeError):
        arcade.write_dataset(path, [a, b], meta={"joint_names": ["j1"]})
    assert not path.exists(), "a failed write leaves nothing behind"
    with pytest.raises(arcade.InputError, match="dataset metadata"):
        arcade.DatasetWriter(tmp_path / "m.mcap", {"robot": "fetch"})
    with pytest.raises(arcade.InputError, match="dataset metadata"):
        arcade.write_dataset(path, [a], meta={"beta": float("nan")})
    with pytest.raises(arcade.FileError):
        arcade.write_dataset(tmp_path / "no" / "such" / "dir" / "x.mcap", [a])
    with pytest.raises(arcade.InputError):
        arcade.sample_waypoints(10, [3], 0, 2)
    with pytest.raises(arcade.InputError):
        arcade.sample_waypoints(10, [30], 1, 2)
