#!/usr/bin/env python3
"""Forward kinematics side by side: ARCADE vs pinocchio, same URDF, same configurations.

    pip install . pin
    python scripts/bench_fk.py [--urdf PATH] [--n 20000]

Without --urdf the embedded Fetch is written to a temporary file and both
libraries load that file. Prints the largest disagreement (position, rotation)
and the time per FK of the tip frame (gripper_link) for arm_with_torso:
- per call from Python (one configuration per call: both pay the binding cost),
- batched (ARCADE's fk_batch: one call for all configurations; pinocchio has no
  batch FK in Python, so its row is the loop),
- the criterion figure of the Rust FK alone is in `cargo bench -p arcade-core`.
Timings are the best of 5 repetitions; the machine is noisy, compare ratios.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

import arcade


def best_of(fn, reps=5):
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--urdf", help="URDF file (default: the embedded Fetch)")
    ap.add_argument("--n", type=int, default=20000, help="random configurations")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    import pinocchio as pin

    if args.urdf:
        path = args.urdf
        robot = arcade.Robot.from_urdf(path)
    else:
        robot = arcade.Robot.fetch()
        fd, path = tempfile.mkstemp(suffix=".urdf")
        with os.fdopen(fd, "w") as f:
            f.write(robot.urdf)
    group = robot.group("arm_with_torso")
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    frame = model.getFrameId(group.tip_link)

    rng = np.random.default_rng(args.seed)
    lo = np.where(np.isfinite(group.lower), group.lower, -np.pi)
    hi = np.where(np.isfinite(group.upper), group.upper, np.pi)
    qs = rng.uniform(lo, hi, size=(args.n, group.dof))

    # Map group variables into pinocchio's configuration vector (continuous joints use cos/sin).
    idx = []
    for name in group.joint_names:
        jid = model.getJointId(name)
        idx.append((model.joints[jid].idx_q, model.joints[jid].nq))
    q_pin = np.zeros((args.n, model.nq))
    for k, (iq, nq) in enumerate(idx):
        if nq == 1:
            q_pin[:, iq] = qs[:, k]
        else:
            q_pin[:, iq] = np.cos(qs[:, k])
            q_pin[:, iq + 1] = np.sin(qs[:, k])
    neutral = pin.neutral(model)
    used = set()
    for iq, nq in idx:
        used.update(range(iq, iq + nq))
    for i in range(model.nq):
        if i not in used:
            q_pin[:, i] = neutral[i]

    def pin_loop():
        out = np.empty((args.n, 4, 4))
        for k in range(args.n):
            pin.framesForwardKinematics(model, data, q_pin[k])
            out[k] = data.oMf[frame].homogeneous
        return out

    def ours_loop():
        out = np.empty((args.n, 4, 4))
        fk = group.fk
        for k in range(args.n):
            out[k] = fk(qs[k])
        return out

    def ours_all_links_loop():
        lp = group.link_poses
        for k in range(args.n):
            lp(qs[k])

    ref = pin_loop()
    mine = group.fk_batch(qs)
    dp = np.abs(mine[:, :3, 3] - ref[:, :3, 3]).max()
    dr = np.abs(mine[:, :3, :3] - ref[:, :3, :3]).max()

    t_pin = best_of(pin_loop) / args.n
    t_ours_loop = best_of(ours_loop) / args.n
    t_ours_batch = best_of(lambda: group.fk_batch(qs)) / args.n
    t_ours_all = best_of(ours_all_links_loop) / args.n

    print(f"URDF: {args.urdf or 'embedded Fetch'}; group arm_with_torso, tip {group.tip_link}; "
          f"{args.n} random configurations; pinocchio {pin.__version__}")
    print(f"max |dp| = {dp:.2e} m, max |dR| = {dr:.2e}")
    print("| implementation | us per FK | ratio to pinocchio |")
    print("|---|---|---|")
    print(f"| pinocchio framesForwardKinematics, Python loop | {t_pin * 1e6:.3f} | 1.00 |")
    print(f"| ARCADE Group.fk, Python loop | {t_ours_loop * 1e6:.3f} | {t_pin / t_ours_loop:.2f}x faster |")
    print(f"| ARCADE Group.link_poses (all {len(robot.link_names)} links, like pinocchio), Python loop "
          f"| {t_ours_all * 1e6:.3f} | {t_pin / t_ours_all:.2f}x faster |")
    print(f"| ARCADE Group.fk_batch | {t_ours_batch * 1e6:.3f} | {t_pin / t_ours_batch:.2f}x faster |")


if __name__ == "__main__":
    main()
