#!/usr/bin/env python3
"""Scaling of `scale` on Ray against the plain CLI, side by side in one run (docs/distributed.md).

One job (default: the built-in pick_and_place demo, a budget of 6000 candidates and no reachable
target, so every run tries exactly the same candidates) run as:

1. `arcade-cli scale --threads 1` and `--threads 2` (the plain CLI, release build);
2. `arcade.distributed.scale` on a local Ray cluster (`ray start --head` on 127.0.0.1, started
   and stopped here) with 1 and 2 shards running at once, one native thread each;

interleaved (CLI 1, Ray 1, CLI 2, Ray 2, repeated), keeping each configuration's fastest run.

Prints a table: wall seconds, candidates per second, and each Ray run against the CLI run that
uses as many cores. Every output is checked to be byte-identical to the CLI's. The cluster's
start-up (seconds, printed separately) is not part of any run's time: a user starts a cluster
once for many jobs. Prints the load average before and after: on a shared machine, say so.

Usage: scripts/bench_distributed.py [--cli target/release/arcade-cli] [--task pick_and_place]
       [--budget 9000] [--shards 12] [--repeat 2]
"""

from __future__ import annotations

import argparse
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


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_cluster(tmp: Path, cpus: int) -> tuple[subprocess.Popen, str, float]:
    t0 = time.perf_counter()
    port = free_port()
    os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
    log = tmp / "head.log"
    ports = [
        f"--node-manager-port={free_port()}",
        f"--object-manager-port={free_port()}",
        f"--dashboard-port={free_port()}",
        f"--dashboard-agent-listen-port={free_port()}",
        f"--dashboard-agent-grpc-port={free_port()}",
        f"--metrics-export-port={free_port()}",
        f"--runtime-env-agent-port={free_port()}",
    ]
    with open(log, "w") as f:
        head = subprocess.Popen(
            [
                str(Path(sys.executable).parent / "ray"),
                "start",
                "--head",
                "--block",
                "--node-ip-address=127.0.0.1",
                f"--port={port}",
                f"--num-cpus={cpus}",
                f"--temp-dir={tmp}",
                "--include-dashboard=false",
                "--disable-usage-stats",
                *ports,
            ],
            stdout=f,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    while "block forever" not in log.read_text():
        if head.poll() is not None:
            raise SystemExit("ray start failed:\n" + log.read_text()[-3000:])
        time.sleep(0.25)
    import ray

    ray.init(address=f"127.0.0.1:{port}", log_to_driver=False)
    return head, f"127.0.0.1:{port}", time.perf_counter() - t0


def stop_cluster(head: subprocess.Popen) -> None:
    import ray

    ray.shutdown()
    os.killpg(head.pid, signal.SIGTERM)
    try:
        head.wait(5)
    except subprocess.TimeoutExpired:
        pass
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if os.getsid(int(d.name)) == head.pid:
                    os.kill(int(d.name), signal.SIGKILL)
            except OSError:
                pass
    try:
        head.wait(10)
    except subprocess.TimeoutExpired:
        pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cli", default="target/release/arcade-cli")
    ap.add_argument("--task", default="pick_and_place")
    ap.add_argument("--budget", type=int, default=9000)
    ap.add_argument("--shards", type=int, default=12)
    ap.add_argument("--beta", type=float, default=1.05)
    ap.add_argument("--repeat", type=int, default=2, help="runs of each (the fastest is kept)")
    args = ap.parse_args()

    from arcade import distributed

    tmp = Path(tempfile.mkdtemp(prefix="arcade-bench-"))
    job = ["--task", args.task, "--beta", str(args.beta), "--target", "1000000000"]
    job += ["--max-candidates", str(args.budget)]
    print(f"load average before: {os.getloadavg()}, {os.cpu_count()} cores")
    best: dict[str, float] = {}
    reference = None
    head, _address, startup = start_cluster(tmp, 2)
    try:

        def check(out: Path) -> None:
            nonlocal reference
            data = out.read_bytes()
            if reference is None:
                reference = data
            assert data == reference, f"{out.name} differs from the first output"

        # Interleaved, so that a change of the machine's load hits every configuration alike.
        for i in range(args.repeat):
            for cores in (1, 2):
                out = tmp / f"cli{cores}-{i}.mcap"
                t0 = time.perf_counter()
                subprocess.run(
                    [args.cli, "scale", *job, "--threads", str(cores), "-o", str(out)],
                    check=True,
                    capture_output=True,
                    # Its own session, like the Ray cluster's (with the kernel's autogroup
                    # scheduling, CPU time is shared out per session on a busy machine).
                    start_new_session=True,
                )
                key = f"cli{cores}"
                best[key] = min(best.get(key, float("inf")), time.perf_counter() - t0)
                check(out)
                out.unlink()
                out = tmp / f"ray{cores}-{i}.mcap"
                t0 = time.perf_counter()
                distributed.scale(
                    out,
                    task=args.task,
                    beta=args.beta,
                    target=1_000_000_000,
                    max_candidates=args.budget,
                    shards=args.shards,
                    max_parallel=cores,
                )
                key = f"ray{cores}"
                best[key] = min(best.get(key, float("inf")), time.perf_counter() - t0)
                check(out)
                out.unlink()
    finally:
        stop_cluster(head)
        shutil.rmtree(tmp, ignore_errors=True)
    rows = [
        ("arcade-cli scale --threads 1", 1, best["cli1"]),
        ("arcade-cli scale --threads 2", 2, best["cli2"]),
        (f"Ray, 1 worker x 1 thread, {args.shards} shards", 1, best["ray1"]),
        (f"Ray, 2 workers x 1 thread, {args.shards} shards", 2, best["ray2"]),
    ]
    print(f"load average after: {os.getloadavg()}")
    print(
        f"\njob: {args.task}, {args.budget} candidates, beta {args.beta}, best of {args.repeat}; "
        "outputs byte-identical"
    )
    print(f"Ray cluster start-up (not counted below): {startup:.1f} s\n")
    cli_s = {cores: s for name, cores, s in rows if name.startswith("arcade-cli")}
    print("| run | cores | wall s | candidates/s | vs CLI on as many cores |")
    print("|---|---|---|---|---|")
    for name, cores, s in rows:
        ratio = "" if name.startswith("arcade-cli") else f"{s / cli_s[cores]:.3f}x time"
        print(f"| {name} | {cores} | {s:.1f} | {args.budget / s:.1f} | {ratio} |")
    one = next(s for n, c, s in rows if n.startswith("Ray") and c == 1)
    two = next(s for n, c, s in rows if n.startswith("Ray") and c == 2)
    print(f"\nRay throughput, 2 workers over 1: {one / two:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
