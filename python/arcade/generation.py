"""Candidate generation and `scale` from Python: the same jobs as `arcade-cli generate` and
`arcade-cli scale`, run natively (all cores, GIL released, safe in forked workers)."""

from __future__ import annotations

import json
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
) -> dict[str, Any]:
    """Generates and validates candidates (Algorithm 2 with ``beta``) until ``target`` are kept or
    ``max_candidates`` were tried, and writes the original demo, the accepted set and the scaled
    set to ``output``.

    Without ``demo``, the built-in demo of ``task`` (recorded as ``source``) is used; without
    ``accepted``, candidates ``0..review_count`` judged by the rule-based reviewer form the
    accepted set. Returns the summary (``report`` with counts and the stop reason,
    ``accepted_desc``, ``phases``, ...).
    """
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
    )
    return json.loads(text)
