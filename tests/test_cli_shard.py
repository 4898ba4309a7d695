"""End to end: `arcade-cli scale --shard K/N` and `arcade-cli merge` give the unsharded run's file
byte for byte (with a target and without), the Python binding writes the same file as the CLI,
and bad shard sets are refused with one-line errors and exit code 2."""

import json
import subprocess

import pytest
from mcap_ros2.reader import read_ros2_messages

import arcade

BASE = ["--task", "reach", "--beta", "1.1", "--review-count", "8", "--batch", "6"]
JOB = [*BASE, "--seed", "5"]


def run(cli, *args):
    return subprocess.run([cli, *map(str, args)], check=False, capture_output=True, text=True)


def scale(cli, out, *extra):
    r = run(cli, "scale", *JOB, *extra, "-o", out)
    assert r.returncode == 0, r.stderr
    return r


@pytest.fixture(scope="module")
def runs(cli, tmp_path_factory):
    """A budget-bound run of 60 candidates: unsharded, and as 3 shards."""
    d = tmp_path_factory.mktemp("shards")
    single = d / "single.mcap"
    scale(cli, single, "--target", "1000", "--max-candidates", "60")
    shards = []
    for k in (1, 2, 3):
        p = d / f"shard-{k}.mcap"
        r = scale(cli, p, "--target", "1000", "--max-candidates", "60", "--shard", f"{k}/3")
        assert f"shard {k}/3: candidates" in r.stdout
        shards.append(p)
    return d, single, shards


def test_merged_shards_equal_the_unsharded_file(cli, runs):
    d, single, shards = runs
    out = d / "merged.mcap"
    r = run(cli, "merge", shards[1], shards[2], shards[0], "-o", out)
    assert r.returncode == 0, r.stderr
    assert "3 shards merged" in r.stdout
    assert out.read_bytes() == single.read_bytes()
    # The official ROS 2 reader sees the same episodes, scaled ones in index order.
    eps = [json.loads(m.ros_msg.data) for m in read_ros2_messages(str(out), ["/arcade/episode"])]
    scaled = [e["candidate_index"] for e in eps if e["role"] == "scaled"]
    assert scaled and scaled == sorted(scaled)
    info = json.loads(run(cli, "inspect", out, "--json").stdout)
    rec = info["meta"]["extra"]["scale"]
    assert rec["shard"] == {"index": 1, "count": 1, "first_index": 8, "end_index": 68}
    assert rec["kept_indices"] == scaled


def test_a_target_across_shards_and_the_python_binding(cli, tmp_path):
    single = tmp_path / "single.mcap"
    scale(cli, single, "--target", "7", "--max-candidates", "60")
    shards = []
    for k in (1, 2, 3):
        p = tmp_path / f"s{k}.mcap"
        scale(cli, p, "--target", "7", "--max-candidates", "60", "--shard", f"{k}/3")
        shards.append(p)
    out = tmp_path / "merged.mcap"
    r = run(cli, "merge", *shards, "-o", out)
    assert r.returncode == 0, r.stderr
    assert out.read_bytes() == single.read_bytes()
    # The same run from Python (the release extension) and through its merge: the same bytes.
    py = tmp_path / "py.mcap"
    kw = {
        "task": "reach",
        "beta": 1.1,
        "review_count": 8,
        "seed": 5,
        "target": 7,
        "max_candidates": 60,
    }
    arcade.scale(py, **kw)
    assert py.read_bytes() == single.read_bytes()
    parts = [tmp_path / f"p{k}.mcap" for k in (1, 2, 3)]
    for k, p in enumerate(parts, 1):
        arcade.scale(p, shard=(k, 3), **kw)
    merged = tmp_path / "pymerged.mcap"
    report = arcade.generation.merge(parts, merged)
    assert report["progress"]["kept"] == 7 and report["stop"] == "target"
    assert merged.read_bytes() == single.read_bytes()


def test_bad_shard_sets_are_refused(cli, runs, tmp_path):
    _d, single, shards = runs
    out = tmp_path / "out.mcap"

    def refused(*args):
        r = run(cli, "merge", *args, "-o", out)
        assert r.returncode == 2, (r.stdout, r.stderr)
        assert "panicked" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not out.exists()
        return r.stderr

    e = refused(shards[0], shards[1])
    assert "missing shard(s) 3/3 (candidates 48..68)" in e
    e = refused(shards[0], shards[0], shards[1], shards[2])
    assert "shard 1/3 is given twice" in e
    other = tmp_path / "seed.mcap"
    r = run(
        cli,
        "scale",
        *BASE,
        "--seed",
        "6",
        "--target",
        "1000",
        "--max-candidates",
        "60",
        "--shard",
        "2/3",
        "-o",
        other,
    )
    assert r.returncode == 0, r.stderr
    e = refused(shards[0], other, shards[2])
    assert "another run" in e and "seed 6 vs 5" in e and str(other) in e
    e = refused(single, shards[0])
    assert "shard count" in e
    demo = tmp_path / "demo.mcap"
    assert run(cli, "demo", "--task", "reach", "-o", demo).returncode == 0
    e = refused(demo)
    assert "not a scale run" in e and str(demo) in e
    r = run(cli, "scale", *JOB, "--shard", "4/3", "-o", tmp_path / "x.mcap")
    assert r.returncode == 2 and "--shard 4/3" in r.stderr
