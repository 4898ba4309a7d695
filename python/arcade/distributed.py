"""`scale` on a Ray cluster: the candidate budget split into shards, each shard a Ray task that runs
the native scale loop on its index range (GIL released, all its CPUs), progress streamed back to
the driver, failed shards retried, and the shards merged into exactly the file that
:func:`arcade.scale` (or ``arcade-cli scale``) writes on one machine with the same arguments.

Needs the ``distributed`` extra (``pip install 'arcade[distributed]'``). Command line:
``arcade-scale-ray`` (``--help``). Multi-node setup and storage: ``docs/distributed.md``.

How the work is cut: the budget ``max_candidates`` is split into ``shards`` contiguous index
ranges (shard ``K`` of ``N``, as ``arcade-cli scale --shard K/N``). Shards are submitted in index
order, at most as many at a time as the cluster has CPUs for them; each stops at its own end or
at ``target`` kept candidates. As soon as the completed shards hold ``target`` kept candidates
below some index, no shard past it is started (running ones are cancelled), because the merge
takes kept candidates in index order and stops at the ``target``-th: the result is the same as
running every shard. Small shards waste less work past the cut; large ones cost less
per-shard setup (loading the robot, forming the accepted set).

Where the shard files go: by default each task writes its shard to a temporary file on its own
node and returns the bytes through Ray's object store to the driver, which writes them to a
temporary directory next to ``output`` and merges (no shared disk needed; the whole dataset
passes through the driver's memory one shard at a time). With ``shard_dir``, a path every node
can write (NFS, a mounted bucket), the tasks write their shard files there and only the path
comes back; the shard files are kept (``arcade-cli merge`` can merge them again).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from os import PathLike
from pathlib import Path
from typing import Any

PathArg = str | PathLike[str]

_POLL_S = 0.25


def _require_ray():
    try:
        import ray
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("arcade.distributed needs Ray: pip install 'arcade[distributed]'") from e
    return ray


def _shard_task(
    k: int,
    n: int,
    params: dict[str, Any],
    threads: int,
    reporter: Any,
    shard_dir: str | None,
) -> dict[str, Any]:
    """One shard, in a Ray worker: the native scale on shard ``k`` of ``n``."""
    # The native thread pool is made on first use in this process: size it to the task's CPUs.
    os.environ["RAYON_NUM_THREADS"] = str(max(1, threads))
    from arcade import generation

    reporter.started.remote(k, os.getpid())

    def progress(p: dict[str, Any]) -> None:
        reporter.report.remote(k, p)

    name = f"shard-{k:05d}-of-{n:05d}.mcap"
    if shard_dir is not None:
        Path(shard_dir).mkdir(parents=True, exist_ok=True)
        path = Path(shard_dir) / name
        summary = generation.scale(path, shard=(k, n), progress=progress, **params)
        return {"shard": k, "path": str(path), "summary": summary}
    with tempfile.TemporaryDirectory(prefix="arcade-shard-") as tmp:
        path = Path(tmp) / name
        summary = generation.scale(path, shard=(k, n), progress=progress, **params)
        return {"shard": k, "bytes": path.read_bytes(), "summary": summary}


class _Reporter:
    """Ray actor collecting the shards' progress (one per run)."""

    def __init__(self) -> None:
        self.progress: dict[int, dict[str, Any]] = {}
        self.attempts: dict[int, int] = {}
        self.pids: dict[int, int] = {}

    def started(self, k: int, pid: int) -> None:
        self.attempts[k] = self.attempts.get(k, 0) + 1
        self.pids[k] = pid
        self.progress.pop(k, None)

    def report(self, k: int, p: dict[str, Any]) -> None:
        self.progress[k] = p

    def snapshot(self) -> dict[str, Any]:
        return {
            "progress": dict(self.progress),
            "attempts": dict(self.attempts),
            "pids": dict(self.pids),
        }


def _cluster_cpus(ray: Any) -> int:
    return max(1, int(ray.cluster_resources().get("CPU", 1)))


def scale(
    output: PathArg,
    *,
    beta: float = 0.95,
    demo: PathArg | None = None,
    accepted: PathArg | None = None,
    target: int = 100,
    max_candidates: int = 20000,
    seed: int = 0,
    task: str = "pick_and_place",
    source: str = "ar",
    review_count: int = 12,
    scene: str | None = None,
    address: str | None = None,
    shards: int | None = None,
    cpus_per_shard: int = 1,
    shard_dir: PathArg | None = None,
    max_retries: int = 3,
    max_parallel: int | None = None,
    batch_size: int | None = None,
    progress: Callable[[dict[str, Any]], object] | None = None,
) -> dict[str, Any]:
    """Runs :func:`arcade.scale` with the same arguments as shards on a Ray cluster and writes the
    merged dataset to ``output``, byte for byte the file the single-machine run writes.

    ``address``: the cluster to join (``"auto"``, ``"ray://head:10001"``, ``"head:6379"``); with
    ``None``, an already initialised Ray is used, else ``ray.init()`` (``RAY_ADDRESS`` or a new
    local cluster). ``shards``: how many index ranges the budget is cut into (default: about 4 per
    CPU slot, each of 64 to 1000 candidates). ``cpus_per_shard``: CPUs (native threads) per task.
    ``shard_dir``: a directory every node can write, for the shard files (default: shards come
    back to the driver as bytes). ``max_retries``: times a shard whose worker or node died is
    run again. ``max_parallel``: most shards running at once (default: the cluster's CPUs over
    ``cpus_per_shard``). ``demo``, ``accepted`` and a scene file must be readable at the same path on every
    node. ``progress`` is called about 4 times a second with ``tried``, ``kept`` (summed over the
    shards so far, including candidates past the final cut), ``shards_done``, ``shards``,
    ``running``, ``attempts`` (per shard, 2 or more: retried) and ``pids``.

    Returns the merge report (``used``, ``unneeded``, ``progress``, ``stop``, ``cut_index``) with
    ``shards``, ``attempts``, ``seconds`` and the shard summaries (``shard_summaries``).
    """
    ray = _require_ray()
    if target < 1:
        raise ValueError("target must be at least 1")
    if max_candidates < 1:
        raise ValueError("max_candidates must be at least 1")
    if cpus_per_shard < 1:
        raise ValueError("cpus_per_shard must be at least 1")
    t0 = time.perf_counter()
    if not ray.is_initialized():
        ray.init(address=address, log_to_driver=False)
    slots = max(1, _cluster_cpus(ray) // cpus_per_shard)
    if max_parallel is not None:
        slots = max(1, min(slots, int(max_parallel)))
    if shards is None:
        size = min(1000, max(64, math.ceil(max_candidates / (4 * slots))))
        shards = math.ceil(max_candidates / size)
    shards = max(1, min(int(shards), max_candidates))
    params = {
        "beta": beta,
        "demo": None if demo is None else os.fspath(demo),
        "accepted": None if accepted is None else os.fspath(accepted),
        "target": target,
        "max_candidates": max_candidates,
        "seed": seed,
        "task": task,
        "source": source,
        "review_count": review_count,
        "scene": scene,
        "batch_size": batch_size,
    }
    remote = ray.remote(_shard_task).options(
        num_cpus=cpus_per_shard, max_retries=max_retries, retry_exceptions=False
    )
    reporter = ray.remote(_Reporter).options(num_cpus=0).remote()
    out = Path(output)
    sd = None if shard_dir is None else os.fspath(shard_dir)
    results: dict[int, dict[str, Any]] = {}
    kept: dict[int, int] = {}
    in_flight: dict[Any, int] = {}
    next_shard = 1
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.shards-", dir=out.parent or "."))
    try:
        while True:
            bound = _bound(kept, target)
            limit = shards if bound is None else bound
            # Cancel running shards past the cut: they cannot change the result.
            for ref, k in list(in_flight.items()):
                if k > limit:
                    ray.cancel(ref, force=True)
                    del in_flight[ref]
            while len(in_flight) < slots and next_shard <= limit:
                ref = remote.remote(next_shard, shards, params, cpus_per_shard, reporter, sd)
                in_flight[ref] = next_shard
                next_shard += 1
            if not in_flight:
                break
            ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=_POLL_S)
            for ref in ready:
                k = in_flight.pop(ref)
                try:
                    r = ray.get(ref)
                except ray.exceptions.RayTaskError as e:
                    # A shard that failed on its input: its own error (e.g. arcade.InputError).
                    cause = getattr(e, "cause", None)
                    raise (cause if isinstance(cause, Exception) else e) from None
                except ray.exceptions.RayError as e:
                    raise RuntimeError(
                        f"shard {k}/{shards} failed ({type(e).__name__}) after "
                        f"{max_retries} retries: {str(e).splitlines()[0] if str(e) else ''}"
                    ) from e
                if "bytes" in r:
                    path = stage / f"shard-{k:05d}-of-{shards:05d}.mcap"
                    path.write_bytes(r.pop("bytes"))
                    r["path"] = str(path)
                results[k] = r
                kept[k] = int(r["summary"]["report"]["progress"]["kept"])
            if progress is not None:
                snap = ray.get(reporter.snapshot.remote())
                live = snap["progress"]
                done = {k: results[k]["summary"]["report"]["progress"] for k in results}
                merged = {**live, **done}
                progress(
                    {
                        "tried": sum(int(p["tried"]) for p in merged.values()),
                        "kept": sum(int(p["kept"]) for p in merged.values()),
                        "shards_done": len(results),
                        "shards": shards,
                        "running": sorted(in_flight.values()),
                        "attempts": snap["attempts"],
                        "pids": snap["pids"],
                        "elapsed_s": time.perf_counter() - t0,
                    }
                )
        from arcade import generation

        paths = [results[k]["path"] for k in sorted(results)]
        report = generation.merge(paths, out, require_all=False)
        snap = ray.get(reporter.snapshot.remote())
        report["shards"] = shards
        report["attempts"] = snap["attempts"]
        report["shard_summaries"] = {k: results[k]["summary"] for k in sorted(results)}
        report["seconds"] = time.perf_counter() - t0
        return report
    finally:
        for ref in in_flight:
            ray.cancel(ref, force=True)
        ray.kill(reporter)
        for p in stage.glob("*"):
            p.unlink()
        stage.rmdir()


def _bound(kept: dict[int, int], target: int) -> int | None:
    """The smallest shard k such that the completed shards up to k keep ``target``: no shard past
    it can change the merge (shards before it may still be running)."""
    total = 0
    for k in sorted(kept):
        total += kept[k]
        if total >= target:
            return k
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """``arcade-scale-ray``: ``arcade-cli scale`` on a Ray cluster."""
    ap = argparse.ArgumentParser(
        prog="arcade-scale-ray",
        description="Generate and validate candidates (Algorithm 2) as shards on a Ray cluster and "
        "merge them: the same file as `arcade-cli scale` with the same arguments.",
    )
    ap.add_argument(
        "--address",
        help="Ray cluster (auto, head:6379, ray://head:10001); "
        "default: RAY_ADDRESS or a new local cluster",
    )
    ap.add_argument("--beta", type=float, default=0.95)
    ap.add_argument("--demo", help="demonstration file (default: the built-in demo of --task)")
    ap.add_argument("--accepted", help="accepted set file (default: the rule-based reviewer)")
    ap.add_argument("--target", type=int, default=100)
    ap.add_argument("--max-candidates", type=int, default=20000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--task", default="pick_and_place")
    ap.add_argument("--source", default="ar")
    ap.add_argument("--review-count", type=int, default=12)
    ap.add_argument("--scene")
    ap.add_argument("--shards", type=int, help="index ranges the budget is cut into")
    ap.add_argument("--cpus-per-shard", type=int, default=1)
    ap.add_argument(
        "--shard-dir",
        help="directory every node can write, for the shard files "
        "(default: shards come back to the driver as bytes)",
    )
    ap.add_argument("--max-retries", type=int, default=3)
    ap.add_argument("--max-parallel", type=int, help="most shards running at once")
    ap.add_argument("--batch", type=int, help="candidates per parallel batch in a shard")
    ap.add_argument("-o", "--output", default="scale.mcap")
    args = ap.parse_args(argv)

    def show(p: dict[str, Any]) -> None:
        retried = sorted(k for k, a in p["attempts"].items() if a > 1)
        note = f", retried shard(s) {retried}" if retried else ""
        print(
            f"\rshards {p['shards_done']}/{p['shards']} done, running {p['running']}, "
            f"tried {p['tried']}, kept {p['kept']} ({p['elapsed_s']:.0f} s){note}   ",
            end="",
            file=sys.stderr,
            flush=True,
        )

    from arcade.errors import ArcadeError

    try:
        report = scale(
            args.output,
            beta=args.beta,
            demo=args.demo,
            accepted=args.accepted,
            target=args.target,
            max_candidates=args.max_candidates,
            seed=args.seed,
            task=args.task,
            source=args.source,
            review_count=args.review_count,
            scene=args.scene,
            address=args.address,
            shards=args.shards,
            cpus_per_shard=args.cpus_per_shard,
            shard_dir=args.shard_dir,
            max_retries=args.max_retries,
            max_parallel=args.max_parallel,
            batch_size=args.batch,
            progress=show,
        )
    except (ArcadeError, ValueError, OSError, RuntimeError) as e:
        print(f"\nerror: {e}", file=sys.stderr)
        return 2
    print(file=sys.stderr)
    p = report["progress"]
    print(
        f"wrote {args.output}: {p['kept']} scaled demonstrations from {len(report['used'])} of "
        f"{report['shards']} shards ({p['tried']} candidates tried, {p['generated']} planned, "
        f"{p['rejected']} rejected by DTW) in {report['seconds']:.1f} s"
    )
    retried = {k: a for k, a in report["attempts"].items() if a > 1}
    if retried:
        print(f"  retried shards (attempts): {json.dumps(retried)}")
    if report["stop"] == "budget":
        print(
            f"  note: the candidate budget ran out before the target ({p['kept']} of "
            f"{report['target']} kept)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
