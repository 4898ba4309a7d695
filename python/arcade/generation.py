"""Candidate generation and `scale` from Python: the same jobs as `arcade-cli generate` and
`arcade-cli scale`, run natively (all cores, GIL released, safe in forked workers)."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from os import PathLike
from typing import Any

from . import _native

PathArg = str | PathLike[str]


def generate(
    demo: PathArg,
    output: PathArg,
    count: int = 15,
    *,
    seed: int = 0,
    first_index: int = 0,
    scene: str | None = None,
    min_gap: int = 10,
    max_gap: int = 30,
) -> dict[str, Any]:
    """Generates candidates ``first_index .. first_index + count`` of the run seeded ``seed`` from
    episode 0 of ``demo`` and writes them to ``output`` (MCAP, atomically).

    ``scene`` is a scene file or an embedded scene name (default: the demo's task scene).
    Returns the report: ``tried``, ``planned``, ``failed`` (by reason), ``examples``,
    ``seconds``, ``phases``. Raises :class:`arcade.PlanningError` or :class:`arcade.InputError`
    (e.g. no candidate could be planned, a demo in collision), :class:`arcade.FileError`.
    """
    text = _native.generate_json(demo, output, count, seed, first_index, scene, min_gap, max_gap)
    return json.loads(text)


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
    resume: bool = False,
    shard: tuple[int, int] | None = None,
    batch_size: int | None = None,
    progress: Callable[[dict[str, Any]], object] | None = None,
) -> dict[str, Any]:
    """Generates and validates candidates (Algorithm 2 with ``beta``) until ``target`` are kept or
    ``max_candidates`` were tried, and writes the original demo, the accepted set and the scaled
    set to ``output``.

    Without ``demo``, the built-in demo of ``task`` (recorded as ``source``) is used; without
    ``accepted``, candidates ``0..review_count`` judged by the rule-based reviewer form the
    accepted set. Returns the summary (``report`` with counts and the stop reason,
    ``accepted_desc``, ``phases``, ...).

    ``shard=(K, N)`` tries only shard K of N (1-based, contiguous index ranges) of the candidate
    budget and writes a shard file; :func:`merge` combines the N shard files into exactly the file
    of the unsharded run (see ``docs/distributed.md``; :mod:`arcade.distributed` runs the shards on
    a Ray cluster). ``batch_size`` is the number of candidates per parallel batch (default 64 per
    thread; it changes no result). ``progress`` is called after each batch with the counts so far
    (``tried``, ``generated``, ``kept``, ``rejected``, ``failed``, ``next_index``, ``elapsed_s``);
    an exception it raises stops the run after that batch (the file is still written, and the
    exception propagates). Ctrl-C does the same.
    """
    callback = None
    if progress is not None:

        def callback(text: str) -> None:
            progress(json.loads(text))

    text = _native.scale_json(
        output,
        beta,
        demo,
        accepted,
        target,
        max_candidates,
        seed,
        task,
        source,
        review_count,
        scene,
        resume,
        None if shard is None else (int(shard[0]), int(shard[1])),
        batch_size,
        callback,
    )
    return json.loads(text)


def merge(
    shards: Sequence[PathArg], output: PathArg, *, require_all: bool = True
) -> dict[str, Any]:
    """Merges the shard files of one scale run (written with ``scale(..., shard=(K, N))`` or
    ``arcade-cli scale --shard K/N``) into ``output``: the file the unsharded run with the same
    seed and candidate budget writes, byte for byte.

    Kept candidates are taken in index order up to ``target``. Shards of another run (seed, beta,
    demo, accepted set, robot, scene, budget, target), a shard given twice, a missing shard, or an
    unfinished one raise :class:`arcade.InputError` / :class:`arcade.DatasetError` naming the file
    and what differs. With ``require_all=False``, shards after the cut (the ``target``-th kept
    candidate) may be absent. Returns the report (``used``, ``unneeded``, ``progress``, ``stop``,
    ``cut_index``).
    """
    text = _native.merge_json([str(p) for p in shards], output, require_all)
    return json.loads(text)
