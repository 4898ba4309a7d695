"""arcade.distributed on a real local Ray cluster (`ray start --head` on 127.0.0.1 in a temporary
directory, on free ports, stopped afterwards): shards run in at least two worker processes, the
merged file equals the single-process `arcade.scale` file byte for byte, a worker killed mid-run
is retried, and `arcade-scale-ray` writes the same file."""

from __future__ import annotations

import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

import arcade
from arcade import distributed

BIN = Path(sys.executable).parent
# A small job of the reach task (a few hundred candidates, about a second per shard on one core).
JOB = {"task": "reach", "beta": 1.1, "review_count": 8, "seed": 3}


def free_ports(n: int) -> list[int]:
    """`n` distinct free ports: every socket stays bound until all are chosen (one at a time,
    the system may hand out a port it has just freed again, and Ray refuses a port given to
    two of its components)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            socks.append(s)
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def session_pids(sid: int) -> list[int]:
    """Processes of the session `ray start` was started in (the head's and its workers)."""
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if os.getsid(int(d.name)) == sid:
                    out.append(int(d.name))
            except OSError:
                pass
    return out


@pytest.fixture(scope="module")
def cluster():
    tmp = tempfile.mkdtemp(prefix="arcade-ray-")  # short: Ray's socket paths must fit
    env = dict(os.environ, RAY_AUTH_TOKEN=secrets.token_hex(32))
    saved = os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = env["RAY_AUTH_TOKEN"]
    names = [
        "--node-manager-port",
        "--object-manager-port",
        "--dashboard-port",
        "--dashboard-agent-listen-port",
        "--dashboard-agent-grpc-port",
        "--metrics-export-port",
        "--runtime-env-agent-port",
    ]
    port, *rest = free_ports(len(names) + 1)
    ports = dict(zip(names, rest, strict=True))
    log = open(Path(tmp) / "head.log", "w")  # noqa: SIM115 (closed in the finally below)
    head = subprocess.Popen(
        [
            str(BIN / "ray"),
            "start",
            "--head",
            "--block",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            "--num-cpus=2",
            f"--temp-dir={tmp}",
            "--include-dashboard=false",
            "--disable-usage-stats",
            *(f"{k}={v}" for k, v in ports.items()),
        ],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    try:
        # `ray start --block` says so once the head is up.
        deadline = time.monotonic() + 90
        text = ""
        while "block forever" not in text:
            text = (Path(tmp) / "head.log").read_text()
            if head.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("ray start failed:\n" + text[-3000:])
            time.sleep(0.25)
        ray.init(address=address, log_to_driver=False)
        yield address
    finally:
        if ray.is_initialized():
            ray.shutdown()
        os.killpg(head.pid, signal.SIGTERM)
        try:
            head.wait(5)
        except subprocess.TimeoutExpired:
            pass
        for pid in session_pids(head.pid):
            try:
                os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        try:
            head.wait(10)
        except subprocess.TimeoutExpired:
            pass
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)
        if saved is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = saved


def test_ray_shards_give_the_single_process_file(cluster, tmp_path):
    # A target reached in a middle shard: later shards are cancelled or never started.
    single = tmp_path / "single.mcap"
    s = arcade.scale(single, target=25, max_candidates=240, **JOB)
    assert s["report"]["stop"] == "target"
    events = []
    out = tmp_path / "ray.mcap"
    r = distributed.scale(
        out, target=25, max_candidates=240, shards=6, batch_size=8, progress=events.append, **JOB
    )
    assert out.read_bytes() == single.read_bytes()
    assert r["stop"] == "target" and r["progress"]["kept"] == 25
    assert r["progress"]["tried"] == s["report"]["progress"]["tried"]
    assert r["used"][0] == 1 and r["used"] == list(range(1, len(r["used"]) + 1))
    assert len(r["used"]) < 6, "the target falls before the last shard"
    assert events and events[-1]["shards"] == 6
    pids = {pid for e in events for pid in e["pids"].values()}
    assert len(pids) >= 2, f"shards ran in {len(pids)} worker process(es)"
    # No shard file is left next to the output.
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ray.mcap", "single.mcap"]


def test_ray_shards_in_a_shared_directory(cluster, tmp_path):
    single = tmp_path / "single.mcap"
    s = arcade.scale(single, target=10_000, max_candidates=120, **JOB)
    assert s["report"]["stop"] == "budget"
    shard_dir = tmp_path / "shards"
    out = tmp_path / "ray.mcap"
    r = distributed.scale(
        out, target=10_000, max_candidates=120, shards=3, shard_dir=shard_dir, **JOB
    )
    assert out.read_bytes() == single.read_bytes()
    assert r["stop"] == "budget" and r["used"] == [1, 2, 3]
    files = sorted(shard_dir.iterdir())
    assert [f.name for f in files] == [f"shard-0000{k}-of-00003.mcap" for k in (1, 2, 3)]
    # The kept shard files merge again into the same file.
    again = tmp_path / "again.mcap"
    arcade.generation.merge(files, again)
    assert again.read_bytes() == single.read_bytes()


def test_a_killed_worker_is_retried(cluster, tmp_path):
    single = tmp_path / "single.mcap"
    arcade.scale(single, target=10_000, max_candidates=600, **JOB)
    killed: dict[int, int] = {}

    def kill_one(p):
        # Kill the worker of the first running shard that has reported a batch, once.
        if killed:
            return
        for k in p["running"]:
            if p["attempts"].get(k) == 1 and k in p["pids"] and p["tried"] > 0:
                os.kill(p["pids"][k], signal.SIGKILL)
                killed[k] = p["pids"][k]
                return

    out = tmp_path / "ray.mcap"
    r = distributed.scale(
        out, target=10_000, max_candidates=600, shards=2, batch_size=8, progress=kill_one, **JOB
    )
    assert killed, "no shard was running long enough to be killed"
    (k,) = killed
    assert r["attempts"][k] >= 2, r["attempts"]
    assert out.read_bytes() == single.read_bytes()


def test_the_console_script_writes_the_same_file(cluster, tmp_path):
    single = tmp_path / "single.mcap"
    arcade.scale(single, target=15, max_candidates=200, **JOB)
    out = tmp_path / "cli.mcap"
    args = ["--task", "reach", "--beta", "1.1", "--review-count", "8", "--seed", "3"]
    r = subprocess.run(
        [
            str(BIN / "arcade-scale-ray"),
            "--address",
            cluster,
            *args,
            "--target",
            "15",
            "--max-candidates",
            "200",
            "--shards",
            "4",
            "-o",
            str(out),
        ],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "15 scaled demonstrations" in r.stdout
    assert out.read_bytes() == single.read_bytes()
    # Bad input: one line, exit 2, nothing written.
    bad = tmp_path / "bad.mcap"
    r = subprocess.run(
        [str(BIN / "arcade-scale-ray"), "--address", cluster, "--task", "juggle", "-o", str(bad)],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "juggle" in r.stderr, r.stderr
    assert not bad.exists()
