"""The official MCAP readers open ARCADE's files unchanged.

The Rust example ``write_sample_dataset`` writes a 3-episode dataset (and, with
``--bag``, a rosbag2-style ``/joint_states`` recording) plus a JSON sidecar
with every value written. These tests read the files with the Python ``mcap``
package and ``mcap-ros2-support`` and compare every value with the sidecar.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

mcap_reader = pytest.importorskip("mcap.reader")
mcap_stream_reader = pytest.importorskip("mcap.stream_reader")
mcap_records = pytest.importorskip("mcap.records")
mcap_ros2_reader = pytest.importorskip("mcap_ros2.reader")

REPO_ROOT = Path(__file__).resolve().parents[2]
SEPARATOR = "=" * 80


def _writer() -> list[str]:
    """The command that runs the example: $ARCADE_WRITE_SAMPLE_DATASET (a built example, as
    scripts/test.sh passes the one its `cargo test` built), else `cargo run` on this checkout."""
    exe = os.environ.get("ARCADE_WRITE_SAMPLE_DATASET")
    if exe:
        return [exe]
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.skip("cargo is needed to build the example that writes the files")
    return [cargo, "run", "-q", "-p", "arcade-core", "--example", "write_sample_dataset", "--"]


def _generate(directory: Path, *flags: str) -> tuple[Path, dict]:
    out = directory / ("bag.mcap" if flags else "dataset.mcap")
    subprocess.run(
        [*_writer(), str(out), *flags],
        cwd=REPO_ROOT,
        check=True,
        timeout=1800,
    )
    expected = json.loads(Path(f"{out}.expected.json").read_text())
    return out, expected


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    return _generate(tmp_path_factory.mktemp("dataset"))


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    return _generate(tmp_path_factory.mktemp("bag"), "--bag")


def _records(path: Path) -> list:
    with open(path, "rb") as f:
        return list(mcap_stream_reader.StreamReader(f).records)


def _check_summary_section(path: Path) -> None:
    records = _records(path)
    kinds = {type(r).__name__ for r in records}
    for kind in ("Header", "Statistics", "ChunkIndex", "SummaryOffset", "DataEnd", "Footer"):
        assert kind in kinds, f"no {kind} record"
    footer = records[-1]
    assert isinstance(footer, mcap_records.Footer)
    assert footer.summary_start > 0
    assert footer.summary_offset_start > footer.summary_start
    grouped = {r.group_opcode for r in records if isinstance(r, mcap_records.SummaryOffset)}
    assert mcap_records.Opcode.STATISTICS in grouped
    assert mcap_records.Opcode.CHANNEL in grouped


def test_dataset_header_summary_and_metadata(dataset: tuple[Path, dict]) -> None:
    path, expected = dataset
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        assert reader.get_header().profile == expected["profile"]
        summary = reader.get_summary()
        assert summary is not None
        stats = summary.statistics
        assert stats is not None
        assert stats.message_count == expected["message_count"]
        assert stats.channel_count == len(expected["channel_message_counts"])
        assert stats.chunk_count == len(summary.chunk_indexes) > 0
        counts = {summary.channels[cid].topic: n for cid, n in stats.channel_message_counts.items()}
        assert counts == expected["channel_message_counts"]
        topics = {}
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg"
            topics[channel.topic] = schema.name
        assert topics == expected["schemas"]
        joint_schema = next(
            s for s in summary.schemas.values() if s.name == "sensor_msgs/msg/JointState"
        )
        text = joint_schema.data.decode()
        assert f"\n{SEPARATOR}\nMSG: std_msgs/msg/Header\n" in text
        assert f"\n{SEPARATOR}\nMSG: builtin_interfaces/msg/Time\n" in text
        metadata = list(reader.iter_metadata())
        assert [m.name for m in metadata] == ["arcade"]
        assert metadata[0].metadata == expected["metadata"]
        assert stats.message_start_time == expected["urdf_log_time_ns"]
        last = expected["episodes"][-1]["stamps_ns"][-1]
        assert stats.message_end_time == last
    _check_summary_section(path)


def test_dataset_messages_decode_with_mcap_ros2(dataset: tuple[Path, dict]) -> None:
    path, expected = dataset
    by_topic: dict[str, list] = defaultdict(list)
    for m in mcap_ros2_reader.read_ros2_messages(str(path), log_time_order=False):
        by_topic[m.channel.topic].append(m)

    (urdf,) = by_topic["/robot_description"]
    assert urdf.ros_msg.data == expected["urdf"]
    assert urdf.log_time_ns == expected["urdf_log_time_ns"]

    episodes = expected["episodes"]
    infos = by_topic["/arcade/episode"]
    assert [json.loads(m.ros_msg.data) for m in infos] == [e["info"] for e in episodes]
    assert [m.log_time_ns for m in infos] == [e["start_ns"] for e in episodes]

    stamps = [s for e in episodes for s in e["stamps_ns"]]
    names = [e["names"] for e in episodes for _ in e["stamps_ns"]]
    positions = [row for e in episodes for row in e["positions"]]
    poses = [p for e in episodes for p in e["poses"]]
    gripper = [g for e in episodes for g in e["gripper_closed"]]

    joint_states = by_topic["/joint_states"]
    assert len(joint_states) == len(stamps)
    for m, stamp, name, position in zip(joint_states, stamps, names, positions):
        msg = m.ros_msg
        assert m.log_time_ns == m.publish_time_ns == stamp
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == stamp
        assert msg.header.frame_id == ""
        assert list(msg.name) == name
        assert list(msg.position) == position
        assert list(msg.velocity) == [] and list(msg.effort) == []

    ee = by_topic["/arcade/ee_pose"]
    assert len(ee) == len(stamps)
    for m, stamp, pose in zip(ee, stamps, poses):
        msg = m.ros_msg
        assert m.log_time_ns == stamp
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == stamp
        assert msg.header.frame_id == expected["base_frame"]
        p, q = msg.pose.position, msg.pose.orientation
        assert [p.x, p.y, p.z] == pose["position"]
        assert [q.x, q.y, q.z, q.w] == pose["orientation"]
        assert abs(q.x**2 + q.y**2 + q.z**2 + q.w**2 - 1.0) < 1e-12

    closed = by_topic["/arcade/gripper_closed"]
    assert [m.ros_msg.data for m in closed] == gripper
    assert [m.log_time_ns for m in closed] == stamps

    # Step times come back to within 1 ns from the stamps.
    for e in episodes:
        for stamp, t in zip(e["stamps_ns"], e["times_s"]):
            assert abs((stamp - e["start_ns"]) / 1e9 - t) <= 1e-9


def test_dataset_in_log_time_order(dataset: tuple[Path, dict]) -> None:
    path, expected = dataset
    times = [m.log_time_ns for m in mcap_ros2_reader.read_ros2_messages(str(path))]
    assert times == sorted(times)
    assert len(times) == expected["message_count"]


def test_bag_reads_like_a_rosbag2_recording(bag: tuple[Path, dict]) -> None:
    path, expected = bag
    samples = expected["samples"]
    with open(path, "rb") as f:
        reader = mcap_reader.make_reader(f)
        assert reader.get_header().profile == expected["profile"]
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(samples)
        assert [c.topic for c in summary.channels.values()] == ["/joint_states"]
        (schema,) = summary.schemas.values()
        assert (schema.name, schema.encoding) == ("sensor_msgs/msg/JointState", "ros2msg")
    _check_summary_section(path)

    messages = list(mcap_ros2_reader.read_ros2_messages(str(path)))
    assert len(messages) == len(samples)
    for m, s in zip(messages, samples):
        msg = m.ros_msg
        assert m.channel.message_encoding == "cdr"
        assert m.log_time_ns == s["time_ns"]
        assert msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec == s["time_ns"]
        assert list(msg.name) == s["names"]
        assert list(msg.position) == s["position"]
        assert list(msg.velocity) == [] and list(msg.effort) == []
    orders = {tuple(s["names"]) for s in samples}
    assert len(orders) > 1, "the joint order should vary between messages"
