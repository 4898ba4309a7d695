#!/usr/bin/env python3
"""Planning side by side: ARCADE's RRT-Connect vs OMPL's RRTConnect on the same problems.

The BENCHMARKS.md section 2 workload (issue 4): MotionBenchMaker Fetch problems (group
``arm_with_torso``, 8 DOF) and table-top problems (the gripper over the table of each embedded task
scene, both ends by IK, seeded), with collision checks per second for context.

1. Runs ``cargo run --release -p arcade-plan --example mbm_bench`` (ours: plans every problem with
   ``Planner::plan_lazy``, the trees' motions checked every 0.1 rad and the path's edges at 0.01 rad,
   times the plan, shortcuts, re-validates every returned path with the exact checker at ``--resolution``
   rad, default 0.01, the resolution our planning validator checks motions at), which
   also writes every problem (start, goal, held joints, scene) as JSON.
2. Builds the Python extension (``cargo build --release -p arcade-py``, into ``CARGO_TARGET_DIR``;
   the installed ``arcade`` package is not touched) and plans the same problems with OMPL's
   RRTConnect (``pip install ompl``): default range, MoveIt-like per-state motion checking
   (``setStateValidityCheckingResolution(0.005)``, MoveIt's default longest_valid_segment_fraction),
   and OUR exact collision checker (``arcade._native.CollisionChecker``, parry3d) as its state
   validity checker, called from Python. OMPL's returned paths are re-validated by the same exact
   check at the same ``--resolution``. OMPL's time is the wall-clock time of ``SimpleSetup.solve`` (setup excluded), like ours.
3. Prints one table: per set, ours vs OMPL (solved, median, p95) and the ratio of medians, with
   VAMP's and OMPL's published numbers (BENCHMARKS.md) as fixed reference lines.

Steps 1 and 2 take turns set by set (ours on a set, then OMPL on it, then the next set; the
table-top problems last), so that a machine whose speed drifts during the run (a shared or virtual
one) slows both planners alike; ``--no-interleave`` runs ours on everything first, then OMPL. Each
turn of ours starts ``mbm_bench`` again (about 40 s of setup with the official meshes' sphere
covers, not in any plan time); the collision rates come from the first turn.

Usage::

    python scripts/bench_planning.py --mbm-dir DIR [--limit N] [--sets a,b] [--tabletop 100]
        [--time-limit 1.0] [--ompl-time-limit 1.0] [--resolution 0.01] [--no-ompl] [--no-interleave]
        [--urdf FILE --srdf FILE]
        [--package-dir DIR] [--out results.json]

``DIR`` holds MotionBenchMaker sets (``<set>/sceneNNNN.yaml`` + ``requestNNNN.yaml``). Planning is
one thread for both. On a shared machine, compare the ratios measured in the same run.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import json
import math
import os
import pathlib
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
DEFAULT_URDF = ROOT / "crates/arcade-core/assets/fetch.urdf"

# Published numbers (BENCHMARKS.md section 2, measured by others, not in this run).
PUBLISHED = [
    ("VAMP (published, 679 MBM problems, 1e5 samples)", "635/679", "0.97 ms", "13.8 ms"),
    ("VAMP (published, 679 MBM problems, 1e6 samples)", "668/679", "0.96 ms", "-"),
    ("OMPL RRTConnect + per-state check (published, MoveIt's way)", "651/679", "32.2 ms", "1.23 s"),
    ("VAMP (published, table-top)", "100%", "49-74 us", "190-258 us"),
    ("OMPL RRTConnect + per-state check (published, table-top)", "-", "310-425 us", "1.2-1.9 ms"),
]


def target_dir() -> pathlib.Path:
    return pathlib.Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


def run_ours(
    args: argparse.Namespace,
    json_path: pathlib.Path,
    sets: str | None = None,
    tabletop: int | None = None,
    rates: bool | None = None,
) -> dict:
    """``mbm_bench`` on ``sets`` (default ``--sets``; "" for none) and ``tabletop`` problems."""
    sets = args.sets if sets is None else sets
    tabletop = args.tabletop if tabletop is None else tabletop
    rates = not args.no_rates if rates is None else rates
    cmd = ["cargo", "run", "--release", "-q", "-p", "arcade-plan", "--example", "mbm_bench", "--"]
    if args.mbm_dir:
        cmd += ["--mbm-dir", str(args.mbm_dir)]
    if sets:
        cmd += ["--sets", sets]
    limit = 0 if sets == "" else args.limit
    if limit or sets == "":
        cmd += ["--limit", str(limit)]
    if args.urdf:
        cmd += ["--urdf", str(args.urdf)]
    for d in args.package_dir or []:
        cmd += ["--package-dir", str(d)]
    if args.srdf:
        cmd += ["--srdf", str(args.srdf)]
    cmd += ["--time-limit-ms", str(args.time_limit * 1e3), "--tabletop", str(tabletop)]
    cmd += ["--seed", str(args.seed), "--json", str(json_path)]
    cmd += ["--resolution", str(args.resolution)]
    if not rates:
        cmd += ["--no-rates"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    return json.loads(json_path.read_text())


def mbm_sets(args: argparse.Namespace) -> list[str]:
    """The MotionBenchMaker sets ``mbm_bench`` plans, in its order (sorted folder names)."""
    if args.mbm_dir is None:
        return []
    if not args.mbm_dir.is_dir():
        sys.exit(f"bench_planning: {args.mbm_dir}: not a folder of MotionBenchMaker sets")
    only = set(args.sets.split(",")) if args.sets else None
    missing = sorted((only or set()) - {d.name for d in args.mbm_dir.iterdir() if d.is_dir()})
    if missing:
        sys.exit(f"bench_planning: {args.mbm_dir}: no set named {', '.join(missing)}")
    return sorted(
        d.name
        for d in args.mbm_dir.iterdir()
        if d.is_dir()
        and (only is None or d.name in only)
        and any(f.name.startswith("request") and f.suffix == ".yaml" for f in d.iterdir())
    )


def merge(reports: list[dict]) -> dict:
    """One report from the turns' reports: their problems in turn order, the first's config and
    collision rates."""
    out = dict(reports[0])
    for key in ("mbm", "tabletop"):
        out[key] = [p for r in reports for p in r.get(key, [])]
    for r in reports:
        if "rates" in r:
            out["rates"] = r["rates"]
            break
    return out


def load_native():
    """The native module built from this checkout (not the installed one)."""
    if os.environ.get("ARCADE_BENCH_INSTALLED"):
        from arcade import _native

        return _native
    cmd = ["cargo", "build", "--release", "-q", "-p", "arcade-py"]
    print("$", " ".join(cmd), flush=True)
    subprocess.run(cmd, cwd=ROOT, check=True)
    lib = target_dir() / "release" / "lib_native.so"
    if not lib.exists():
        sys.exit(f"bench_planning: {lib} was not built")
    loader = importlib.machinery.ExtensionFileLoader("_native", str(lib))
    spec = importlib.util.spec_from_file_location("_native", lib, loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module


def run_ompl(
    native, report: dict, args: argparse.Namespace, t_start: float | None = None
) -> dict[tuple[str, str], dict]:
    import numpy as np
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    # Invalid starts and goals are counted in the table; OMPL need not log each one.
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    cfg = report["config"]
    if cfg.get("urdf"):
        robot = native.Robot.from_urdf(cfg["urdf"], package_dirs=cfg.get("package_dirs") or None)
    else:
        robot = native.Robot.fetch()
    srdf = cfg.get("srdf")
    problems = report.get("mbm", []) + report.get("tabletop", [])
    results: dict[tuple[str, str], dict] = {}
    t_start = time.perf_counter() if t_start is None else t_start
    for n, p in enumerate(problems):
        group = robot.group(p["group"], tip=p["tip"], held=p["held"])
        scene = p["scene_file"] or p["embedded_scene"]
        checker = native.CollisionChecker(robot, group, scene, srdf)
        dof = group.dof
        lower = np.where(np.isfinite(group.lower), group.lower, -np.pi)
        upper = np.where(np.isfinite(group.upper), group.upper, np.pi)
        space = ob.RealVectorStateSpace(dof)
        bounds = ob.RealVectorBounds(dof)
        for i in range(dof):
            # The planner's tolerance: MotionBenchMaker values overshoot +-pi by 2.5e-6.
            bounds.setLow(i, float(lower[i]) - 1e-5)
            bounds.setHigh(i, float(upper[i]) + 1e-5)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        calls = [0]

        def valid(s, dof=dof, checker=checker, calls=calls):
            calls[0] += 1
            return checker.is_valid(np.array([s[i] for i in range(dof)]))

        ss.setStateValidityChecker(valid)
        si = ss.getSpaceInformation()
        si.setStateValidityCheckingResolution(0.005)
        start, goal = space.allocState(), space.allocState()
        for i in range(dof):
            start[i] = p["start"][i]
            goal[i] = p["goal"][i]
        ss.setStartAndGoalStates(start, goal)
        planner = og.RRTConnect(si)
        ss.setPlanner(planner)
        ss.setup()
        t0 = time.perf_counter()
        ss.solve(args.ompl_time_limit)
        elapsed = time.perf_counter() - t0
        solved = bool(ss.haveExactSolutionPath())
        valid_path = None
        if solved:
            path = ss.getSolutionPath()
            pts = np.array(
                [[path.getState(k)[i] for i in range(dof)] for k in range(path.getStateCount())]
            )
            valid_path = bool(checker.check_path(pts, args.resolution))
        results[(p["set"], p["id"])] = {
            "solved": solved,
            "plan_s": elapsed if solved else None,
            "valid": valid_path,
            "checks": calls[0],
        }
        if (n + 1) % 25 == 0:
            print(
                f"  OMPL: {n + 1}/{len(problems)} problems, "
                f"{time.perf_counter() - t_start:.0f} s since the start",
                flush=True,
            )
    return results


def fmt(s: float | None) -> str:
    if s is None or math.isnan(s):
        return "-"
    if s < 1e-3:
        return f"{s * 1e6:.0f} us"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


def pct(v: list[float], p: float) -> float | None:
    if not v:
        return None
    v = sorted(v)
    return v[min(len(v) - 1, round((len(v) - 1) * p))]


def table(report: dict, ompl: dict | None) -> str:
    rows = []
    problems = report.get("mbm", []) + report.get("tabletop", [])
    sets = list(dict.fromkeys(p["set"] for p in problems))
    mbm_sets = [s for s in sets if s != "table_top"]
    groups = [(s, [s]) for s in sets]
    if len(mbm_sets) > 1:
        groups.insert(len(mbm_sets), ("all MBM", mbm_sets))
    head = (
        "| set | problems | ours solved | ours median | ours p95 | ours paths exact-valid "
        "| OMPL solved | OMPL median | OMPL p95 | OMPL paths exact-valid "
        "| OMPL/ours median | OMPL/ours median, both solved |"
    )
    rows.append(head)
    rows.append("|" + "---|" * 12)
    for name, members in groups:
        ps = [p for p in problems if p["set"] in members]
        ours = [p["plan_s"] for p in ps if p["plan_s"] is not None]
        ours_valid = sum(1 for p in ps if p["valid"])
        cells = [name, str(len(ps)), str(len(ours)), fmt(pct(ours, 0.5)), fmt(pct(ours, 0.95))]
        cells.append(f"{ours_valid}/{len(ours)}")
        if ompl is not None:
            rs = [ompl[(p["set"], p["id"])] for p in ps]
            ot = [r["plan_s"] for r in rs if r["solved"]]
            ov = sum(1 for r in rs if r["valid"])
            both = [
                (ompl[(p["set"], p["id"])]["plan_s"], p["plan_s"])
                for p in ps
                if p["plan_s"] is not None and ompl[(p["set"], p["id"])]["solved"]
            ]
            ratio = (pct(ot, 0.5) / pct(ours, 0.5)) if ot and ours else None
            ratio_both = statistics.median(o / u for o, u in both) if both else None
            cells += [str(len(ot)), fmt(pct(ot, 0.5)), fmt(pct(ot, 0.95)), f"{ov}/{len(ot)}"]
            cells += [
                f"{ratio:.1f}x" if ratio else "-",
                f"{ratio_both:.1f}x" if ratio_both else "-",
            ]
        else:
            cells += ["(not run)"] * 4 + ["-", "-"]
        rows.append("| " + " | ".join(cells) + " |")
    for label, solved, med, p95 in PUBLISHED:
        rows.append(f"| {label} | - | {solved} | {med} | {p95} | - | - | - | - | - | - | - |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--mbm-dir", type=pathlib.Path, help="MotionBenchMaker problem sets")
    ap.add_argument("--sets", help="comma-separated set folder names (default: all)")
    ap.add_argument("--limit", type=int, default=0, help="problems per set (default: all)")
    ap.add_argument("--tabletop", type=int, default=100, help="table-top problems (0: none)")
    ap.add_argument(
        "--urdf",
        type=pathlib.Path,
        default=DEFAULT_URDF,
        help="robot description, read at run time by both planners (default: the embedded "
        "Fetch's file, so that both see the same geometry even when it changed after a build)",
    )
    ap.add_argument("--package-dir", type=pathlib.Path, action="append")
    ap.add_argument("--srdf", type=pathlib.Path)
    ap.add_argument("--time-limit", type=float, default=1.0, help="our per-plan limit (s)")
    ap.add_argument("--ompl-time-limit", type=float, default=1.0, help="OMPL's per-plan limit (s)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--resolution",
        type=float,
        default=0.01,
        help="joint step (rad) of the exact re-check of every returned path, ours and OMPL's",
    )
    ap.add_argument("--no-ompl", action="store_true", help="skip the OMPL column")
    ap.add_argument(
        "--no-interleave",
        action="store_true",
        help="ours on every problem first, then OMPL (default: the two take turns set by set)",
    )
    ap.add_argument("--no-rates", action="store_true", help="skip collision checks per second")
    ap.add_argument("--out", type=pathlib.Path, help="write all results as JSON")
    args = ap.parse_args()

    tmp = tempfile.TemporaryDirectory()
    if args.urdf == DEFAULT_URDF:
        # Both planners read one snapshot: the file may be edited while the benchmark runs.
        snapshot = pathlib.Path(tmp.name) / "fetch.urdf"
        shutil.copyfile(args.urdf, snapshot)
        args.urdf = snapshot
    native = None
    if not args.no_ompl:
        try:
            import ompl as _ompl  # noqa: F401
        except ImportError:
            print(
                "OMPL is not installed (pip install ompl): the OMPL column is skipped", flush=True
            )
        else:
            # Built before any plan, so that the build does not run beside either planner.
            native = load_native()

    def ompl_on(part: dict, t_start: float | None = None) -> dict:
        n = len(part.get("mbm", [])) + len(part.get("tabletop", []))
        print(
            f"\nOMPL RRTConnect on the same {n} problems (limit {args.ompl_time_limit} s each)",
            flush=True,
        )
        return run_ompl(native, part, args, t_start)

    ompl = None if native is None else {}
    sets = mbm_sets(args)
    if args.no_interleave or native is None:
        report = run_ours(args, pathlib.Path(tmp.name) / "ours.json")
        if native is not None:
            ompl = ompl_on(report)
    else:
        # Turns: ours on a set, OMPL on it; the table-top problems last.
        turns = [(s, 0) for s in sets] + ([("", args.tabletop)] if args.tabletop else [])
        if not turns:
            sys.exit("bench_planning: no problems (no MotionBenchMaker set and --tabletop 0)")
        parts, t_start = [], time.perf_counter()
        for k, (name, tabletop) in enumerate(turns):
            part = run_ours(
                args,
                pathlib.Path(tmp.name) / f"ours{k}.json",
                sets=name,
                tabletop=tabletop,
                rates=k == 0 and not args.no_rates,
            )
            parts.append(part)
            ompl.update(ompl_on(part, t_start))
        report = merge(parts)

    print("\n## Planning, side by side (one thread; times are wall-clock per plan)\n")
    print(table(report, ompl))
    if args.out:
        out = {
            "ours": report,
            "ompl": None
            if ompl is None
            else [{"set": k[0], "id": k[1], **v} for k, v in ompl.items()],
        }
        args.out.write_text(json.dumps(out))
        print(f"\nwrote {args.out}")
    tmp.cleanup()


if __name__ == "__main__":
    main()
    sys.stdout.flush()
    sys.stderr.flush()
    # OMPL's nanobind bindings print reference-leak reports at interpreter exit; skip them.
    os._exit(0)
