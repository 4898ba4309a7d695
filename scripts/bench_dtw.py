#!/usr/bin/env python3
"""Automatic validation speed: ARCADE's native Algorithm 2 against dtaidistance.

The BENCHMARKS.md section 1 workload: N candidates x H accepted random walks (uniform steps in
[-1, 1), NumPy generator with a fixed seed) of one length and D dimensions. Prints one table row
per (length, implementation, threads):

- ``arcade validate``: ``arcade._native.dtw_validate`` without early abandoning (N x (H - 1)
  DTWs, the work of Algorithm 2),
- ``arcade validate+abandon``: the same with early abandoning; cells/s there counts the cells of
  the full computation (the effective rate), with beta chosen so that about a quarter of the
  candidates is accepted,
- ``dtaidistance``: ``dtw_ndim.distance_matrix_fast`` on the N x H block (C, OpenMP).

Each measurement runs in a fresh subprocess so that the thread count is fixed from the start:
``RAYON_NUM_THREADS`` for ours, ``OMP_NUM_THREADS`` (and ``parallel=threads > 1``) for
dtaidistance.

Columns: cells/s, seconds (best of ``--reps``), the ratio to dtaidistance at the same thread
count, and for our rows the fraction of the per-thread arithmetic ceiling (``--ceiling`` cells/s
per thread, default BENCHMARKS.md's 2.75e9 for f64 AVX-512 at D = 8; the Rust example
``examples/dtw_throughput.rs`` of arcade-dtw measures it on the machine at hand). After the table,
the 2-thread / 1-thread speed-up of each implementation.

``cells/CPU-s`` divides by the process's CPU time instead (all its threads): on a machine that
other work keeps busy it estimates the rate per core that a quiet machine would give (at one
thread; with more threads it also counts time spent waiting for work). The wall-clock columns
are the ones to quote for a quiet machine; say which one a figure is.

Usage: ``python scripts/bench_dtw.py [--lengths 100,200,400] [--candidates 2000] [--accepted 12]
[--dims 8] [--threads 1,2] [--reps 2] [--ceiling 2.75e9]``. Needs the built ``arcade`` package and dtaidistance
(``pip install dtaidistance``).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

IMPLEMENTATIONS = ("arcade validate", "arcade validate+abandon", "dtaidistance")


def workload(
    length: int, candidates: int, accepted: int, dims: int, seed: int
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """(accepted, candidates): random walks, C-contiguous float64 arrays of shape (length, dims)."""
    rng = np.random.default_rng(seed)

    def walk() -> np.ndarray:
        steps = rng.uniform(-1.0, 1.0, size=(length, dims))
        return np.ascontiguousarray(np.cumsum(steps, axis=0))

    acc = [walk() for _ in range(accepted)]
    cands = [walk() for _ in range(candidates)]
    return acc, cands


def best_time(reps: int, fn) -> tuple[float, float]:
    """(best wall-clock seconds, best CPU seconds of the whole process) over ``reps`` runs."""
    best, best_cpu = float("inf"), float("inf")
    for _ in range(reps):
        t, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, time.perf_counter() - t)
        best_cpu = min(best_cpu, time.process_time() - c)
    return best, best_cpu


def worker(args: argparse.Namespace) -> None:
    """Runs one measurement and prints one JSON line."""
    acc, cands = workload(args.length, args.candidates, args.accepted, args.dims, args.seed)
    n, h, cells_per_dtw = len(cands), len(acc), args.length * args.length
    result: dict[str, float | str] = {}
    if args.worker.startswith("arcade"):
        from arcade import _native

        abandon = args.worker.endswith("abandon")
        # Untimed calibration: beta such that about a quarter is accepted.
        out = _native.dtw_validate(acc, cands, 1.0, 7, early_abandon=False)
        beta = float(np.quantile(out["delta"], 0.25) / out["min_s"])
        holder = {}

        def run() -> None:
            holder["out"] = _native.dtw_validate(acc, cands, beta, 7, early_abandon=abandon)

        secs, cpu = best_time(args.reps, run)
        out = holder["out"]
        cells = n * (h - 1) * cells_per_dtw
        note = f"{100 * out['accepted'].mean():.0f}% accepted"
        if abandon:
            note += f", {100 * out['abandoned'].mean():.0f}% abandoned"
        result["note"] = note
    else:
        from dtaidistance import dtw_ndim

        series = cands + acc
        block = ((0, n), (n, n + h))
        holder = {}

        def run() -> None:
            holder["d"] = dtw_ndim.distance_matrix_fast(
                series, ndim=args.dims, block=block, compact=True, parallel=args.threads > 1
            )

        secs, cpu = best_time(args.reps, run)
        cells = n * h * cells_per_dtw
        result["note"] = f"{len(holder['d'])} distances"
    result.update(seconds=secs, cpu_seconds=cpu, cells=float(cells))
    print(json.dumps(result))


def measure(args: argparse.Namespace, impl: str, threads: int, length: int) -> dict:
    env = dict(os.environ)
    env["RAYON_NUM_THREADS"] = str(threads)
    env["OMP_NUM_THREADS"] = str(threads)
    cmd = [
        sys.executable,
        os.path.abspath(__file__),
        "--worker",
        impl,
        "--length",
        str(length),
        "--threads",
        str(threads),
        "--candidates",
        str(args.candidates),
        "--accepted",
        str(args.accepted),
        "--dims",
        str(args.dims),
        "--reps",
        str(args.reps),
        "--seed",
        str(args.seed),
    ]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        last = proc.stderr.strip().splitlines()[-1:] or ["(no output)"]
        return {"error": last[0]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--lengths", default="100,200,400")
    p.add_argument("--candidates", type=int, default=2000)
    p.add_argument("--accepted", type=int, default=12)
    p.add_argument("--dims", type=int, default=8)
    p.add_argument("--threads", default="1,2")
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--seed", type=int, default=2024)
    p.add_argument("--ceiling", type=float, default=2.75e9)
    p.add_argument("--worker", choices=IMPLEMENTATIONS, help=argparse.SUPPRESS)
    p.add_argument("--length", type=int, help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        args.threads = int(args.threads)
        worker(args)
        return

    lengths = [int(x) for x in args.lengths.split(",")]
    thread_counts = [int(x) for x in args.threads.split(",")]
    print(
        f"workload: N = {args.candidates} candidates x H = {args.accepted} accepted, "
        f"D = {args.dims}, random walks (seed {args.seed}); best of {args.reps}; "
        f"load average at the start: {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    header = (
        f"{'length':>6}  {'implementation':<24} {'threads':>7} {'cells/s':>10} "
        f"{'seconds':>8} {'vs dtai':>8} {'ceiling':>8} {'cells/CPU-s':>11} {'vs dtai':>8}  notes"
    )
    print(header)
    print("-" * len(header))
    rates: dict[tuple[int, str, int], float] = {}
    for length in lengths:
        for threads in thread_counts:
            rows = {impl: measure(args, impl, threads, length) for impl in IMPLEMENTATIONS}
            dtai = rows["dtaidistance"]
            dtai_rate = dtai["cells"] / dtai["seconds"] if "error" not in dtai else None
            dtai_cpu = dtai["cells"] / dtai["cpu_seconds"] if "error" not in dtai else None
            for impl, r in rows.items():
                if "error" in r:
                    print(f"{length:>6}  {impl:<24} {threads:>7}  failed: {r['error']}")
                    continue
                rate = r["cells"] / r["seconds"]
                rates[(length, impl, threads)] = rate
                ratio = f"{rate / dtai_rate:.1f}x" if dtai_rate else "-"
                ceil = (
                    f"{100 * rate / (args.ceiling * threads):.0f}%"
                    if impl.startswith("arcade")
                    else "-"
                )
                cpu_rate = r["cells"] / r["cpu_seconds"]
                cpu_ratio = f"{cpu_rate / dtai_cpu:.1f}x" if dtai_cpu else "-"
                print(
                    f"{length:>6}  {impl:<24} {threads:>7} {rate:>10.3e} "
                    f"{r['seconds']:>8.3f} {ratio:>8} {ceil:>8} {cpu_rate:>11.3e} "
                    f"{cpu_ratio:>8}  {r['note']}"
                )
    print(
        "cells: n*m per DTW; N*(H-1) DTWs for Algorithm 2 (full work also when abandoning), "
        "N*H for the dtaidistance block; ceiling: fraction of threads x --ceiling "
        f"({args.ceiling:.3g} cells/s per thread)."
    )
    if len(thread_counts) > 1:
        lo, hi = min(thread_counts), max(thread_counts)
        parts = []
        for length in lengths:
            for impl in IMPLEMENTATIONS:
                a, b = rates.get((length, impl, lo)), rates.get((length, impl, hi))
                if a and b:
                    parts.append(f"{length} {impl}: {b / a:.2f}x")
        print(f"speed-up {hi} vs {lo} threads: " + "; ".join(parts))
    print(f"load average at the end: {', '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
