"""The user's review of candidates (the paper's step 3), from Python and as ``arcade review``.

- :func:`review`: serves the review page on this machine (127.0.0.1 unless told otherwise): each
  candidate replayed in 3D on the robot in its scene, beside the original demonstration's
  end-effector path, with Accept / Reject buttons and keys. Decisions are saved as they are made
  (``<output>.review.json``); Finish in the page writes ``output``: the original demonstration,
  then the accepted candidates in order, marked accepted. The page and its scripts are compiled
  into the native module, so this works from an installed package with no network.
- :func:`auto_review`: the rule-based reviewer instead of a person (unnatural motion,
  hazardous motion, departure from the demo; see ``docs/review.md``), with the reasons for each
  rejection.

``arcade review CANDIDATES -o OUTPUT [--demo DEMO] [--auto] ...`` is the same as
``arcade-cli review``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import webbrowser
from collections.abc import Callable, Sequence
from typing import Any

from arcade import _native
from arcade.errors import ArcadeError

PathLike = str | os.PathLike


def default_rules() -> dict[str, Any]:
    """The rule-based reviewer's default thresholds (see ``docs/review.md``)."""
    return json.loads(_native.review_rules_json())


def review(
    candidates: PathLike,
    output: PathLike,
    demo: PathLike | None = None,
    *,
    episode: int = 0,
    scene: str | None = None,
    urdf: PathLike | None = None,
    package_dirs: Sequence[PathLike] | None = None,
    host: str = "127.0.0.1",
    port: int = 0,
    allow_remote: bool = False,
    open_browser: bool = False,
    on_url: Callable[[str], object] | None = print,
) -> dict[str, Any]:
    """Serves the review page until the user finishes it; returns the finish report
    (``output``, ``reviewed``, ``accepted``).

    ``demo`` is the demonstration the candidates were generated from (default: the episode of
    role ``original`` in ``candidates``). ``package_dirs`` say where the robot's ``package://``
    meshes are: each a folder of packages (searched) or ``NAME=DIR`` (package ``NAME`` is
    ``DIR``), as ``arcade-cli review --package-dir``; ROS_PACKAGE_PATH is searched after them.
    ``on_url`` receives the page's URL once the server
    listens. Ctrl-C stops the server: with every candidate decided the output is written and
    returned; otherwise :class:`KeyboardInterrupt` propagates and the decisions stay saved, so
    calling again resumes.
    """
    session = _native.ReviewSession(
        candidates,
        output,
        demo=demo,
        episode=episode,
        scene=scene,
        urdf=urdf,
        host=host,
        port=port,
        allow_remote=allow_remote,
        package_dirs=_package_dirs(package_dirs),
    )
    if session.warning:
        print(session.warning, file=sys.stderr)
    for note in session.notes:
        print(f"note: {note}", file=sys.stderr)
    if on_url is not None:
        on_url(session.url)
    if open_browser:
        webbrowser.open(session.url)
    try:
        while True:
            report = session.serve(0.25)
            if report is not None:
                return json.loads(report)
    except KeyboardInterrupt:
        total, decided, _ = session.counts()
        if decided == total:
            return json.loads(session.finish())
        print(
            f"stopped with {total - decided} of {total} candidates undecided; the decisions are "
            f"saved in {session.decisions_file}: call again to resume",
            file=sys.stderr,
        )
        raise


def auto_review(
    candidates: PathLike,
    output: PathLike,
    demo: PathLike | None = None,
    *,
    episode: int = 0,
    scene: str | None = None,
    urdf: PathLike | None = None,
    package_dirs: Sequence[PathLike] | None = None,
    **rules: float,
) -> dict[str, Any]:
    """Reviews ``candidates`` by the rules and writes the accepted ones to ``output``.

    Keyword arguments override the thresholds of :func:`default_rules` (for example
    ``clearance_margin_m=0.03``; ``position_tolerance_m`` and ``rotation_tolerance_rad`` set the
    key-pose rule). Returns the report: ``accepted``, ``reviewed``, ``rules`` (in words) and one
    ``verdicts`` entry per candidate with ``accepted``, ``reasons`` and the measured ``metrics``.
    ``package_dirs`` as in :func:`review`.
    """
    merged = default_rules()
    key_poses = dict(merged["key_poses"])
    for name in ("position_tolerance_m", "rotation_tolerance_rad"):
        if name in rules:
            key_poses[name] = rules.pop(name)
    unknown = sorted(set(rules) - set(merged))
    if unknown:
        raise TypeError(f"auto_review() got unknown rule(s): {', '.join(unknown)}")
    merged.update(rules)
    merged["key_poses"] = key_poses
    text = _native.review_auto_json(
        candidates,
        output,
        demo=demo,
        episode=episode,
        scene=scene,
        urdf=urdf,
        rules_json=json.dumps(merged),
        package_dirs=_package_dirs(package_dirs),
    )
    return json.loads(text)


def _package_dirs(dirs: Sequence[PathLike] | None) -> list[str] | None:
    if dirs is None:
        return None
    if isinstance(dirs, (str, bytes, os.PathLike)):
        raise TypeError("package_dirs must be a list of folders, not one path")
    return [os.fspath(d) for d in dirs]


def _parser() -> argparse.ArgumentParser:
    d = default_rules()
    p = argparse.ArgumentParser(
        prog="arcade review",
        description="Review candidates in the browser (3D replay, accept / reject), "
        "or by rules with --auto.",
    )
    p.add_argument("candidates", help="the candidates (.mcap, from `arcade-cli generate`)")
    p.add_argument("-o", "--output", required=True, help="output: demo + accepted (.mcap)")
    p.add_argument("--demo", help="the demonstration they were generated from")
    p.add_argument("--episode", type=int, default=0, help="episode of --demo")
    p.add_argument("--scene", help="scene file or embedded task scene name")
    p.add_argument("--urdf", help="URDF instead of the one in the candidates file")
    p.add_argument(
        "--package-dir",
        action="append",
        default=[],
        metavar="DIR|NAME=DIR",
        help="where package:// meshes are: a folder of packages, or one package (repeatable; "
        "ROS_PACKAGE_PATH is searched after them)",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (loopback)")
    p.add_argument("--port", type=int, default=0, help="port (0: any free port)")
    p.add_argument(
        "--allow-remote", action="store_true", help="allow a non-loopback --host (no auth)"
    )
    p.add_argument("--open", action="store_true", help="open the page in the default browser")
    p.add_argument("--auto", action="store_true", help="apply the rule-based reviewer instead")
    kp = d["key_poses"]
    p.add_argument("--key-pose-tolerance-m", type=float, default=kp["position_tolerance_m"])
    p.add_argument("--key-pose-tolerance-rad", type=float, default=kp["rotation_tolerance_rad"])
    p.add_argument("--joint-step-ratio", type=float, default=d["joint_step_ratio"])
    p.add_argument("--jerk-ratio", type=float, default=d["jerk_ratio"])
    p.add_argument("--path-ratio", type=float, default=d["path_ratio"])
    p.add_argument("--clearance-m", type=float, default=d["clearance_margin_m"])
    p.add_argument("--contact-window-s", type=float, default=d["contact_window_s"])
    p.add_argument("--contact-radius-m", type=float, default=d["contact_radius_m"])
    p.add_argument("--intent-m", type=float, default=d["intent_distance_m"])
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """``arcade review ...``: the same options as ``arcade-cli review``."""
    a = _parser().parse_args(argv)
    try:
        if a.auto:
            report = auto_review(
                a.candidates,
                a.output,
                a.demo,
                episode=a.episode,
                scene=a.scene,
                urdf=a.urdf,
                package_dirs=a.package_dir,
                position_tolerance_m=a.key_pose_tolerance_m,
                rotation_tolerance_rad=a.key_pose_tolerance_rad,
                joint_step_ratio=a.joint_step_ratio,
                jerk_ratio=a.jerk_ratio,
                path_ratio=a.path_ratio,
                clearance_margin_m=a.clearance_m,
                contact_window_s=a.contact_window_s,
                contact_radius_m=a.contact_radius_m,
                intent_distance_m=a.intent_m,
            )
            print(report["rules"], file=sys.stderr)
            for v in report["verdicts"]:
                verdict = v["verdict"]
                if verdict["accepted"]:
                    print(f"candidate {v['index']} ({v['id']}): accepted")
                else:
                    why = "; ".join(verdict["reasons"])
                    print(f"candidate {v['index']} ({v['id']}): rejected: {why}")
        else:
            report = review(
                a.candidates,
                a.output,
                a.demo,
                episode=a.episode,
                scene=a.scene,
                urdf=a.urdf,
                package_dirs=a.package_dir,
                host=a.host,
                port=a.port,
                allow_remote=a.allow_remote,
                open_browser=a.open,
                on_url=lambda url: print(url, flush=True),
            )
    except ArcadeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    print(
        f"wrote {report['output']}: the demonstration and {report['accepted']} of "
        f"{report['reviewed']} candidates accepted"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
