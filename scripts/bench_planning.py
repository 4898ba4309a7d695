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
3. Where ``import vamp`` works (``pip install vamp-planner``: VAMP, Kingston, Thomason et al.), plans
   the same MBM problems with VAMP's RRT-Connect (``vamp.fetch.rrtc``) with the settings of VAMP's
   own MBM evaluation (range 1.0, up to 1e6 iterations, dynamic domains, the Halton sampler), its
   own Fetch sphere model and its scene shapes (cylinders as capsules, as cuboids in the ``box``
   set), each scene read from the same MoveIt YAML. VAMP's time is its own
   ``PlanningResult.nanoseconds`` (no Python in it); its paths are re-validated by our exact check
   like OMPL's. ``--no-vamp`` skips it.
4. Prints one table: per set, ours vs OMPL (solved, median, p95) and the ratio of medians, with
   VAMP's and OMPL's published numbers (BENCHMARKS.md) as fixed reference lines; and, where VAMP
   ran, a second one: ours vs VAMP on the MBM problems.

Steps 1-3 take turns set by set (ours on a set, then OMPL and VAMP on it, then the next set; the
table-top problems, which VAMP does not plan, last), so that a machine whose speed drifts during
the run (a shared or virtual one) slows all planners alike; ``--no-interleave`` runs ours on
everything first, then OMPL, then VAMP. Each
turn of ours starts ``mbm_bench`` again (about 40 s of setup with the official meshes' sphere
covers, not in any plan time); the collision rates come from the first turn.

Usage::

    python scripts/bench_planning.py --mbm-dir DIR [--limit N] [--sets a,b] [--tabletop 100]
        [--time-limit 1.0] [--ompl-time-limit 1.0] [--vamp-time-limit 1.0] [--resolution 0.01]
        [--no-ompl] [--no-vamp] [--no-interleave]
        [--urdf FILE --srdf FILE]
        [--package-dir DIR] [--out results.json]

``DIR`` holds MotionBenchMaker sets (``<set>/sceneNNNN.yaml`` + ``requestNNNN.yaml``). Planning is
one thread for both. On a shared machine, compare the ratios measured in the same run.
"""

from __future__ import annotations

import argparse
import importlib.machinery
import importlib.util
import itertools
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


def robot_of(native, cfg: dict):
    """The robot and SRDF that our planner's report names, for the other planners' re-checks."""
    if cfg.get("urdf"):
        robot = native.Robot.from_urdf(cfg["urdf"], package_dirs=cfg.get("package_dirs") or None)
    else:
        robot = native.Robot.fetch()
    return robot, cfg.get("srdf")


def progress(who: str, done: int, total: int, t_start: float) -> None:
    """A line every 25 problems."""
    if done % 25 == 0:
        print(
            f"  {who}: {done}/{total} problems, {time.perf_counter() - t_start:.0f} s since the start",
            flush=True,
        )


def run_ompl(
    native, report: dict, args: argparse.Namespace, t_start: float | None = None
) -> dict[tuple[str, str], dict]:
    import numpy as np
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    # Invalid starts and goals are counted in the table; OMPL need not log each one.
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    robot, srdf = robot_of(native, report["config"])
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
        progress("OMPL", n + 1, len(problems), t_start)
    return results


def _rotation_xyzw(q):
    """Rotation matrix of a unit quaternion given as (x, y, z, w), MoveIt's order."""
    import numpy as np

    x, y, z, w = (float(v) for v in q)
    n = math.sqrt(x * x + y * y + z * z + w * w)
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _pose(p: dict | None):
    """The 4x4 transform of a MoveIt pose (position, orientation x y z w); identity for None."""
    import numpy as np

    t = np.eye(4)
    if p:
        t[:3, :3] = _rotation_xyzw(p.get("orientation", [0, 0, 0, 1]))
        t[:3, 3] = p.get("position", [0, 0, 0])
    return t


# How far outside a joint limit (rad or m) a VAMP waypoint may lie and count as on it (f32 rounding).
F32_LIMIT_SLACK = 1e-6


def vamp_environment(vamp, scene_file: str, set_name: str):
    """A VAMP environment of a MoveIt PlanningScene YAML file, with the choices of VAMP's own MBM
    evaluation (its published numbers): boxes as cuboids, spheres as spheres, cylinders as capsules
    except in the ``box`` set, where they are cuboids (a top-down grasp of the can that a capsule's
    caps would block)."""
    import yaml
    from vamp.transformations import euler_from_matrix

    data = yaml.safe_load(pathlib.Path(scene_file).read_text())
    env = vamp.Environment()
    for obj in (data.get("world") or {}).get("collision_objects") or []:
        base = _pose(obj.get("pose"))
        for prim, prim_pose in zip(obj.get("primitives") or [], obj.get("primitive_poses") or []):
            t = base @ _pose(prim_pose)
            center = t[:3, 3].tolist()
            euler = [float(a) for a in euler_from_matrix(t)]
            dims = [float(d) for d in prim["dimensions"]]
            kind = prim["type"]
            if kind == "box":
                env.add_cuboid(vamp.Cuboid(center, euler, [d / 2 for d in dims]))
            elif kind == "sphere":
                env.add_sphere(vamp.Sphere(center, dims[0]))
            elif kind == "cylinder":
                length, radius = dims[0], dims[1]
                if set_name.startswith("box"):
                    env.add_cuboid(vamp.Cuboid(center, euler, [radius, radius, length / 2]))
                else:
                    env.add_capsule(vamp.Cylinder(center, euler, radius, length))
            else:
                raise ValueError(f"{scene_file}: primitive type {kind!r} has no VAMP shape")
    return env


def run_vamp(
    vamp, native, report: dict, args: argparse.Namespace, t_start: float | None = None
) -> dict[tuple[str, str], dict]:
    """VAMP's RRT-Connect (``vamp.fetch.rrtc``) on the report's MBM problems, with the settings of
    VAMP's own MBM evaluation (range 1.0 for the Fetch, up to 1e6 iterations and samples, dynamic
    domains, the Halton sampler reset before each problem), its own Fetch sphere model and
    motion resolution. The time is VAMP's own planning time (``PlanningResult.nanoseconds``, no
    Python in it); a plan over ``--vamp-time-limit`` counts as unsolved, as ours and OMPL's time
    out. Its paths are re-validated by our exact checker like OMPL's."""
    import numpy as np

    robot, srdf = robot_of(native, report["config"])
    names = list(vamp.fetch.joint_names())
    settings = vamp.RRTCSettings()
    settings.range = 1.0
    settings.max_iterations = 1_000_000
    settings.max_samples = 1_000_000
    sampler = vamp.fetch.halton()
    results: dict[tuple[str, str], dict] = {}
    t_start = time.perf_counter() if t_start is None else t_start
    problems = report.get("mbm", [])
    for n, p in enumerate(problems):
        order = p.get("joint_names") or names
        if p["group"] != "arm_with_torso" or sorted(order) != sorted(names):
            continue
        index = [order.index(j) for j in names]
        start = [float(p["start"][i]) for i in index]
        goal = [float(p["goal"][i]) for i in index]
        env = vamp_environment(vamp, p["scene_file"], p["set"])
        ends_valid = bool(vamp.fetch.validate(start, env) and vamp.fetch.validate(goal, env))
        solved, plan_s, valid_path, iterations, nodes = False, None, None, 0, None
        contact, valid_coarse, waypoints_valid = None, None, None
        if ends_valid:
            sampler.reset()
            r = vamp.fetch.rrtc(start, goal, env, settings, sampler)
            iterations = int(r.iterations)
            nodes = [int(k) for k in r.size]
            if r.solved and r.nanoseconds * 1e-9 <= args.vamp_time_limit:
                solved, plan_s = True, r.nanoseconds * 1e-9
                group = robot.group(p["group"], tip=p["tip"], held=p["held"])
                checker = native.CollisionChecker(robot, group, p["scene_file"], srdf)
                back = [names.index(j) for j in order]
                pts = np.asarray(r.path.numpy(), dtype=float)[:, back]
                # VAMP plans in f32: a waypoint on a joint limit can lie outside our (f64)
                # limit by rounding (up to 2.5e-9 rad seen); such waypoints are put back on it.
                lower, upper = np.asarray(group.lower), np.asarray(group.upper)
                if np.all(np.maximum(lower - pts, pts - upper) <= F32_LIMIT_SLACK):
                    pts = np.clip(pts, lower, upper)
                valid_path = bool(checker.check_path(pts, args.resolution))
                if not valid_path:
                    contact = first_contact_on_path(checker, pts, args.resolution)
                    # Why: at 1/32 rad as the largest joint step (no denser than VAMP's own
                    # check, whose points lie at most 1/32 apart in the Euclidean norm of
                    # the joint vector), or even at its waypoints?
                    valid_coarse = bool(checker.check_path(pts, 1.0 / vamp.fetch.resolution()))
                    waypoints_valid = all(bool(checker.is_valid(q)) for q in pts)
        results[(p["set"], p["id"])] = {
            "solved": solved,
            "plan_s": plan_s,
            "valid": valid_path,
            "ends_valid": ends_valid,
            "iterations": iterations,
            "tree_nodes": nodes,
            "first_contact": contact,
            # Only for paths that failed the re-check at --resolution:
            "valid_at_vamp_step": valid_coarse,
            "waypoints_valid": waypoints_valid,
        }
        progress("VAMP", n + 1, len(problems), t_start)
    return results


def first_contact_on_path(checker, pts, resolution: float) -> list[str] | None:
    """The first pair in contact along a path (each segment in equal joint steps of at most
    ``resolution``), to say why a path failed the exact re-check."""
    import numpy as np

    for a, b in itertools.pairwise(pts):
        steps = max(1, math.ceil(float(np.max(np.abs(b - a))) / resolution))
        for k in range(steps + 1):
            pair = checker.first_contact(a + (b - a) * (k / steps))
            if pair is not None:
                return list(pair)
    return None


def vamp_table(report: dict, vamp_results: dict) -> str:
    """Ours against VAMP on the MBM problems VAMP planned."""
    head = (
        "| set | problems | ours solved | ours median | ours p95 | VAMP ends valid | VAMP solved "
        "| VAMP median | VAMP p95 | VAMP paths exact-valid | ours/VAMP median "
        "| ours/VAMP median, both solved |"
    )
    rows = [head, "|" + "---|" * 12]
    problems = [p for p in report.get("mbm", []) if (p["set"], p["id"]) in vamp_results]
    sets = list(dict.fromkeys(p["set"] for p in problems))
    groups = [(s, [s]) for s in sets] + ([("all MBM", sets)] if len(sets) > 1 else [])
    for name, members in groups:
        ps = [p for p in problems if p["set"] in members]
        rs = [vamp_results[(p["set"], p["id"])] for p in ps]
        ours = [p["plan_s"] for p in ps if p["plan_s"] is not None]
        vt = [r["plan_s"] for r in rs if r["solved"]]
        both = [
            (p["plan_s"], r["plan_s"])
            for p, r in zip(ps, rs)
            if p["plan_s"] is not None and r["solved"]
        ]
        ratio = (pct(ours, 0.5) / pct(vt, 0.5)) if ours and vt else None
        ratio_both = statistics.median(u / v for u, v in both) if both else None
        cells = [name, str(len(ps)), str(len(ours)), fmt(pct(ours, 0.5)), fmt(pct(ours, 0.95))]
        cells += [str(sum(1 for r in rs if r["ends_valid"])), str(len(vt))]
        cells += [fmt(pct(vt, 0.5)), fmt(pct(vt, 0.95))]
        cells.append(f"{sum(1 for r in rs if r['valid'])}/{len(vt)}")
        cells += [
            f"{ratio:.2f}x" if ratio else "-",
            f"{ratio_both:.2f}x" if ratio_both else "-",
        ]
        rows.append("| " + " | ".join(cells) + " |")
    return "\n".join(rows)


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
        "--no-vamp",
        action="store_true",
        help="skip VAMP (run on the MBM problems when `import vamp` works: pip install vamp-planner)",
    )
    ap.add_argument(
        "--vamp-time-limit",
        type=float,
        default=1.0,
        help="VAMP plans longer than this (s) count as unsolved (VAMP itself stops at 1e6 iterations)",
    )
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
    native, have_ompl, vamp = None, False, None
    if not args.no_ompl:
        try:
            import ompl as _ompl  # noqa: F401
        except ImportError:
            print(
                "OMPL is not installed (pip install ompl): the OMPL column is skipped", flush=True
            )
        else:
            have_ompl = True
    if not args.no_vamp:
        try:
            import vamp as vamp_module
        except ImportError:
            print(
                "VAMP is not installed (pip install vamp-planner): the VAMP table is skipped",
                flush=True,
            )
        else:
            if "fetch" in getattr(vamp_module, "robots", []):
                vamp = vamp_module
            else:
                print("this VAMP build has no Fetch: the VAMP table is skipped", flush=True)
    if have_ompl or vamp is not None:
        # Built before any plan, so that the build does not run beside any planner.
        native = load_native()

    def ompl_on(part: dict, t_start: float | None = None) -> dict:
        n = len(part.get("mbm", [])) + len(part.get("tabletop", []))
        print(
            f"\nOMPL RRTConnect on the same {n} problems (limit {args.ompl_time_limit} s each)",
            flush=True,
        )
        return run_ompl(native, part, args, t_start)

    def vamp_on(part: dict, t_start: float | None = None) -> dict:
        n = len(part.get("mbm", []))
        if n:
            print(
                f"\nVAMP RRT-Connect on the same {n} MBM problems "
                f"(limit {args.vamp_time_limit} s each)",
                flush=True,
            )
        return run_vamp(vamp, native, part, args, t_start)

    ompl = {} if have_ompl else None
    vamp_results = {} if vamp is not None else None
    sets = mbm_sets(args)
    if args.no_interleave or native is None:
        report = run_ours(args, pathlib.Path(tmp.name) / "ours.json")
        if have_ompl:
            ompl = ompl_on(report)
        if vamp is not None:
            vamp_results = vamp_on(report)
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
            if have_ompl:
                ompl.update(ompl_on(part, t_start))
            if vamp is not None:
                vamp_results.update(vamp_on(part, t_start))
        report = merge(parts)

    print("\n## Planning, side by side (one thread; times are wall-clock per plan)\n")
    print(table(report, ompl))
    if vamp_results:
        print("\n## Ours against VAMP on the MBM problems (VAMP's own sphere model and settings)\n")
        print(vamp_table(report, vamp_results))
        failed = [r for r in vamp_results.values() if r["solved"] and not r["valid"]]
        if failed:
            coarse = sum(1 for r in failed if r["valid_at_vamp_step"])
            corners = sum(1 for r in failed if not r["waypoints_valid"])
            print(
                f"\nVAMP paths failing the exact re-check at {args.resolution} rad: {len(failed)}; "
                f"of them {coarse} pass it at 1/{vamp.fetch.resolution():g} rad as the largest joint "
                "step (no denser than VAMP's own check), "
                f"and {corners} have a waypoint in contact"
            )
    if args.out:
        out = {
            "ours": report,
            "ompl": None
            if ompl is None
            else [{"set": k[0], "id": k[1], **v} for k, v in ompl.items()],
            "vamp": None
            if vamp_results is None
            else [{"set": k[0], "id": k[1], **v} for k, v in vamp_results.items()],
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
