"""``arcade-study`` / ``python -m arcade.study``: the paper's user study, reproduced in simulation
from nothing (``docs/study.md``).

For each of 3-Waypoints-Reach, Push and Pick-And-Place, four Behavioral Cloning policies:

========================  =====================================================================
ARCADE (tau_AR)           the task's one built-in AR demonstration
ARCADE (Xi_scale)         ``target`` (100) demonstrations generated from it with ``beta`` (0.95)
BL (tau_ki)               the task's one built-in kinesthetic demonstration
BL (Xi_scale_ki)          ``target`` generated from that one
========================  =====================================================================

Generation is ``arcade.scale`` (the rule-based reviewer accepts the first 12 candidates, Algorithm
2 validates the rest); training is the project's trainer (``arcade.train.train``) with the same
number of gradient steps for every policy; evaluation is ``rollouts`` (10) simulated rollouts per
policy (:mod:`arcade.sim`) with the same start-noise seeds for every policy, measuring Task
Completion Error. Statistics: a two-way ANOVA per task (collection method x set size, with
interaction) and Tukey's HSD over the four policies (statsmodels). Pouring-Water: the success
rate of the Xi_scale (AR) policy over ``rollouts`` trials.

Beyond the paper, two cheap checks of *why* the numbers come out as they do: every policy is
also rolled out at several start-noise levels (``noise_sweep``) and with actions sampled from
the Gaussian instead of its mean.

Outputs in ``--out`` (default ``study/``): ``results.json`` (every number, every seed, the
settings, timings and versions), ``results.md`` (the tables), ``study_tce.png`` (the bar chart),
the generated datasets (``data/``), the training runs (``runs/``) and the per-policy evaluations
(``evals/``). An interrupted run keeps every finished stage; running the same command again goes
on from there (``--overwrite`` starts over; other settings in the same directory are refused).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from arcade.errors import ArcadeError, InputError

#: The four policies of a task: (id suffix, label, source, set).
POLICIES = (
    ("ar_1", "ARCADE (tau_AR)", "ar", "one"),
    ("ar_scale", "ARCADE (Xi_scale)", "ar", "scale"),
    ("ki_1", "BL (tau_ki)", "kinesthetic", "one"),
    ("ki_scale", "BL (Xi_scale_ki)", "kinesthetic", "scale"),
)
TCE_TASKS = ("reach", "push", "pick_and_place")
TASK_LABELS = {
    "reach": "3-Waypoints-Reach",
    "push": "Push",
    "pick_and_place": "Pick-And-Place",
    "pouring": "Pouring-Water",
}


@dataclass
class StudyConfig:
    """Settings of a study run (all of them go into ``results.json``)."""

    out: str = "study"
    tasks: list[str] = field(default_factory=lambda: list(TCE_TASKS))
    pouring: bool = True
    #: Generation: Algorithm 2's beta, demonstrations to keep, candidates to try at most.
    beta: float = 0.95
    target: int = 100
    max_candidates: int = 80000
    #: Seed of generation, of the built-in demonstrations and of training.
    seed: int = 0
    #: Gradient steps per policy (the same for every set size), batch size.
    train_steps: int = 5000
    batch_size: int = 256
    #: Rollouts per policy; their seeds are ``rollout_seed0 + k``, the same for every policy.
    rollouts: int = 10
    rollout_seed0: int = 1000
    #: Start noise: Gaussian on every arm joint (rad) and the task object's x, y (m).
    joint_noise_rad: float = 0.01
    object_noise_m: float = 0.005
    #: Extra analysis: start-noise levels (rad, the object noise scaled alike) and sampled actions.
    noise_sweep: list[float] = field(default_factory=lambda: [0.0, 0.005, 0.01, 0.02])
    sampled_actions: bool = True
    quick: bool = False

    def validate(self) -> None:
        for t in self.tasks:
            if t not in TCE_TASKS:
                raise InputError(f"unknown study task {t!r} (expected some of {TCE_TASKS})")
        if not (math.isfinite(self.beta) and self.beta > 0):
            raise InputError(f"beta must be positive, got {self.beta}")
        for name in ("target", "max_candidates", "train_steps", "batch_size", "rollouts"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("joint_noise_rad", "object_noise_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a non-negative number, got {v}")


def quick_config(out: str) -> StudyConfig:
    """The settings of ``--quick``: the whole pipeline, small (about a minute or two)."""
    return StudyConfig(
        out=out,
        target=6,
        max_candidates=1500,
        train_steps=200,
        rollouts=3,
        noise_sweep=[0.0, 0.02],
        quick=True,
    )


# -- small helpers -------------------------------------------------------------------------------
class _Log:
    """One line per stage with its number, elapsed time and a summary."""

    def __init__(self, total: int, quiet: bool = False):
        self.total, self.done, self.t0, self.quiet = total, 0, time.monotonic(), quiet
        self.resumed = 0

    def stage(self, text: str) -> None:
        self.done += 1
        self.resumed += int("done before" in text)
        if not self.quiet:
            el = time.monotonic() - self.t0
            print(f"[{self.done:>2}/{self.total}] {el:7.1f}s  {text}", flush=True)

    def info(self, text: str) -> None:
        if not self.quiet:
            print(f"         {text}", flush=True)


def _write_json(path: Path, obj: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")
    os.replace(tmp, path)


def _write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON-serialisable: {type(o)}")


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


# -- stages ----------------------------------------------------------------------------------
def _scale(cfg: StudyConfig, task: str, source: str, path: Path, log: _Log) -> dict[str, Any]:
    """Generates Xi_scale for (task, source) into ``path`` (the file also holds the original
    demo, role ``original``, which is the one-demo training set)."""
    from arcade.generation import scale

    info_path = path.with_suffix(".json")
    done = _read_json(info_path)
    if done is not None and path.exists():
        if "data" not in done:
            done["data"] = data_diagnostics(path)
            _write_json(info_path, done)
        log.stage(f"generate {task}/{source}: done before ({done['kept']} kept)")
        return done
    path.parent.mkdir(parents=True, exist_ok=True)
    t = time.monotonic()
    summary = scale(
        path,
        beta=cfg.beta,
        task=task,
        source=source,
        target=cfg.target,
        max_candidates=cfg.max_candidates,
        seed=cfg.seed,
    )
    report = summary["report"]
    prog = report.get("progress", {})
    info = {
        "task": task,
        "source": source,
        "kept": int(prog.get("kept", 0)),
        "tried": int(prog.get("tried", 0)),
        "stop": report.get("stop"),
        "threshold": report.get("threshold"),
        "seconds": time.monotonic() - t,
        "seed": cfg.seed,
        "beta": cfg.beta,
        "data": data_diagnostics(path),
    }
    _write_json(info_path, info)
    log.stage(
        f"generate {task}/{source}: {info['kept']} kept of {info['tried']} tried "
        f"(beta {cfg.beta}, stop: {info['stop']}, {info['seconds']:.1f} s)"
    )
    if info["kept"] < cfg.target:
        log.info(
            f"note: only {info['kept']} of the {cfg.target} asked for were kept within "
            f"{cfg.max_candidates} candidates; the policy trains on those"
        )
    return info


def data_diagnostics(path: Path, window: int = 15) -> dict[str, Any]:
    """How the generated set differs from its one demonstration, in the policy's state space:
    whether all episodes start at the same configuration, how far the first ``window`` steps'
    joint displacement of each generated episode points from the original's (cosine), and how
    spread the generated episodes are midway (joint-space distance to the original's path)."""
    from arcade.dataset import load_dataset

    scaled = load_dataset(path, roles=["scaled"])
    original = load_dataset(path, roles=["original"])
    if scaled.num_episodes == 0 or original.num_episodes == 0:
        return {}
    o = original.episodes[0].joints
    w = min(window, len(o) - 1, *(len(e) - 1 for e in scaled.episodes))
    q0 = np.array([e.joints[0] for e in scaled.episodes])
    disp = np.array([e.joints[w] - e.joints[0] for e in scaled.episodes])
    od = o[w] - o[0]
    norms = np.linalg.norm(disp, axis=1) * max(np.linalg.norm(od), 1e-12)
    cos = disp @ od / np.maximum(norms, 1e-12)
    mid = [
        float(np.min(np.linalg.norm(o - e.joints[len(e) // 2], axis=1))) for e in scaled.episodes
    ]
    return {
        "episodes": int(scaled.num_episodes),
        "same_start_configuration": bool(np.abs(q0 - o[0]).max() < 1e-9),
        "start_direction_cosine_median": float(np.median(cos)),
        "start_direction_cosine_below_0_7": float(np.mean(cos < 0.7)),
        "midway_distance_to_original_rad_median": float(np.median(mid)),
        "lengths_steps": [len(e) for e in scaled.episodes],
        "original_length_steps": len(o),
        "window_steps": int(w),
    }


def _train(
    cfg: StudyConfig, data: Path, roles: list[str], run: Path, label: str, log: _Log
) -> dict[str, Any]:
    from arcade.dataset import load_dataset, split_episodes
    from arcade.train import TrainConfig, train

    done = _read_json(run / "done.json")
    if done is not None and (run / "best.pt").exists():
        log.stage(f"train {label}: done before")
        return done
    if run.exists():
        shutil.rmtree(run)  # a run cut short: start it again
    ds = load_dataset(data, roles=roles)
    val_fraction = 0.1
    train_idx, _ = split_episodes(ds.num_episodes, val_fraction, cfg.seed)
    n = int(sum(int(ds.episode_lengths[i]) - 1 for i in train_idx))
    batches = max(1, math.ceil(n / cfg.batch_size))
    epochs = max(1, math.ceil(cfg.train_steps / batches))
    tc = TrainConfig(
        data=os.fspath(data),
        out=os.fspath(run),
        roles=roles,
        val_fraction=val_fraction,
        seed=cfg.seed,
        epochs=epochs,
        batch_size=cfg.batch_size,
        checkpoint_every=epochs,
        keep_checkpoints=1,
        threads=1,
        progress=False,
        tensorboard=False,
    )
    t = time.monotonic()
    result = train(tc, dataset=ds)
    last = result.history[-1] if result.history else {}
    info = {
        "label": label,
        "roles": roles,
        "episodes": int(ds.num_episodes),
        "train_episodes": len(train_idx),
        "samples": int(ds.num_samples),
        "epochs": int(result.epochs_run),
        "gradient_steps": int(result.epochs_run * batches),
        "best_val_loss": _finite(result.best_val_loss),
        "final_train_loss": _finite(last.get("train_loss")),
        "seconds": time.monotonic() - t,
        "seed": cfg.seed,
    }
    _write_json(run / "done.json", info)
    log.stage(
        f"train {label}: {info['episodes']} demo(s), {info['samples']} samples, "
        f"{info['gradient_steps']} steps, loss {info['final_train_loss']:.3f} "
        f"({info['seconds']:.1f} s)"
    )
    return info


def _evaluate(
    cfg: StudyConfig, task: str, policy_path: Path, out: Path, label: str, log: _Log
) -> dict[str, Any]:
    import torch

    from arcade.policy import GaussianMLP
    from arcade.sim import StartNoise, TaskEnv, rollout

    done = _read_json(out)
    if done is not None:
        log.stage(f"evaluate {label}: done before")
        return done
    torch.set_num_threads(1)
    policy = GaussianMLP.load(policy_path)
    env = TaskEnv(task)
    seeds = [cfg.rollout_seed0 + k for k in range(cfg.rollouts)]
    t = time.monotonic()

    def run(noise: StartNoise, deterministic: bool) -> list[dict[str, Any]]:
        return [
            rollout(env, policy, seed=s, noise=noise, deterministic=deterministic).summary()
            for s in seeds
        ]

    base = StartNoise(cfg.joint_noise_rad, cfg.object_noise_m)
    main = run(base, True)
    ratio = cfg.object_noise_m / cfg.joint_noise_rad if cfg.joint_noise_rad > 0 else 0.5
    sweep = []
    for j in cfg.noise_sweep:
        noise = StartNoise(j, j * ratio)
        sweep.append(
            {"joint_noise_rad": j, "object_noise_m": j * ratio, "rollouts": run(noise, True)}
        )
    sampled = run(base, False) if cfg.sampled_actions else None
    info = {
        "task": task,
        "label": label,
        "seeds": seeds,
        "noise": dataclasses.asdict(base),
        "deterministic": True,
        "horizon_s": env.horizon_s,
        "rollouts": main,
        "noise_sweep": sweep,
        "sampled_actions": sampled,
        "seconds": time.monotonic() - t,
    }
    _write_json(out, info)
    log.stage(f"evaluate {label}: {_describe(main)} ({info['seconds']:.1f} s)")
    return info


def _describe(rollouts: list[dict[str, Any]]) -> str:
    tce = [r["tce_m"] for r in rollouts if r["tce_m"] is not None]
    if tce:
        return f"TCE {np.mean(tce) * 100:.2f} +- {np.std(tce, ddof=1 if len(tce) > 1 else 0) * 100:.2f} cm"
    succ = [bool(r["success"]) for r in rollouts]
    return f"success {sum(succ)}/{len(succ)}"


# -- statistics --------------------------------------------------------------------------------
def statistics(task_evals: dict[str, dict[str, Any]]) -> dict[str, Any]:
    """Two-way ANOVA (method x set size, with interaction; type II sums of squares) and Tukey's
    HSD over the four policies of one task, from the per-rollout TCEs."""
    import pandas as pd
    import statsmodels.api as sm
    from statsmodels.formula.api import ols
    from statsmodels.stats.multicomp import pairwise_tukeyhsd

    rows = []
    for pid, label, source, size in POLICIES:
        ev = task_evals[pid]
        for r in ev["rollouts"]:
            rows.append(
                {
                    "tce": float(r["tce_m"]),
                    "method": "AR" if source == "ar" else "kinesthetic",
                    "size": "one" if size == "one" else "scale",
                    "policy": label,
                }
            )
    df = pd.DataFrame(rows)
    out: dict[str, Any] = {"n": len(df)}
    if df["tce"].std() == 0 or len(df) < 5:
        out["anova"] = None
        out["tukey"] = None
        out["note"] = "all TCEs equal (or too few rollouts): no variance to analyse"
        return out
    model = ols("tce ~ C(method) * C(size)", data=df).fit()
    table = sm.stats.anova_lm(model, typ=2)
    names = {
        "C(method)": "method",
        "C(size)": "set size",
        "C(method):C(size)": "method x set size",
        "Residual": "residual",
    }
    out["anova"] = [
        {
            "effect": names.get(str(idx), str(idx)),
            "sum_sq": _finite(float(row["sum_sq"])),
            "df": _finite(float(row["df"])),
            "F": _finite(float(row["F"])) if "F" in row else None,
            "p": _finite(float(row["PR(>F)"])) if "PR(>F)" in row else None,
        }
        for idx, row in table.iterrows()
    ]
    tk = pairwise_tukeyhsd(df["tce"], df["policy"], alpha=0.05)
    res = tk.summary().data
    header = res[0]
    out["tukey"] = [dict(zip(header, [_json_value(v) for v in row])) for row in res[1:]]
    return out


def _json_value(v: Any) -> Any:
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, np.generic):
        return v.item()
    return v


# -- outputs -----------------------------------------------------------------------------------
def _mean_std(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if len(a) > 1 else 0.0


def plot(results: dict[str, Any], path: Path) -> None:
    """The paper's figure: mean TCE (cm) with standard deviation per task and policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = [t for t in results["tasks"] if t in results["tce"]]
    fig, ax = plt.subplots(figsize=(7.0, 3.6), dpi=110)
    width = 0.2
    colors = ("#1f77b4", "#aec7e8", "#d62728", "#ff9896")
    x = np.arange(len(tasks))
    for k, (pid, label, _, _) in enumerate(POLICIES):
        means = [results["tce"][t][pid]["mean_m"] * 100 for t in tasks]
        stds = [results["tce"][t][pid]["std_m"] * 100 for t in tasks]
        ax.bar(
            x + (k - 1.5) * width,
            means,
            width,
            yerr=stds,
            capsize=3,
            label=label,
            color=colors[k],
            edgecolor="black",
            linewidth=0.5,
        )
    for k, t in enumerate(tasks):
        ref = results.get("untouched_tce_m", {}).get(t)
        if ref is not None:
            ax.hlines(
                ref * 100,
                k - 2 * width,
                k + 2 * width,
                colors="gray",
                linestyles="dashed",
                linewidth=1,
                label="object not moved" if k == 1 else None,
            )
    ax.set_xticks(x, [TASK_LABELS[t] for t in tasks])
    ax.set_ylabel("Task Completion Error (cm)")
    n = results["config"]["rollouts"]
    ax.set_title(f"Simulated study: mean +- std over {n} rollouts per policy", fontsize=10)
    ax.legend(fontsize=8, frameon=False)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp-{os.getpid()}{path.suffix}")
    fig.savefig(tmp)
    plt.close(fig)
    os.replace(tmp, path)


def markdown(results: dict[str, Any]) -> str:
    """The results as Markdown tables."""
    cfg = results["config"]
    lines = [
        "# ARCADE study in simulation",
        "",
        (
            f"Settings: beta {cfg['beta']}, target {cfg['target']} generated demonstrations, "
            f"{cfg['train_steps']} gradient steps per policy (batch {cfg['batch_size']}), "
            f"{cfg['rollouts']} rollouts per policy (seeds {results['rollout_seeds'][0]}.."
            f"{results['rollout_seeds'][-1]}), start noise {cfg['joint_noise_rad']} rad per "
            f"joint and {cfg['object_noise_m'] * 1000:g} mm on the object, mean actions; seed "
            f"{cfg['seed']}{' (--quick)' if cfg['quick'] else ''}."
        ),
        "",
        "## Task Completion Error (cm)",
        "",
        "| task | policy | demos | mean | std | per rollout |",
        "|---|---|---|---|---|---|",
    ]
    for t in results["tce"]:
        for pid, label, _, _ in POLICIES:
            r = results["tce"][t][pid]
            per = ", ".join(f"{v * 100:.1f}" for v in r["values_m"])
            lines.append(
                f"| {TASK_LABELS[t]} | {label} | {r['demos']} | {r['mean_m'] * 100:.2f} | "
                f"{r['std_m'] * 100:.2f} | {per} |"
            )
    if results.get("pouring"):
        p = results["pouring"]
        lines += [
            "",
            "## Pouring-Water",
            "",
            f"ARCADE (Xi_scale) policy, {p['demos']} demos: success {p['successes']}/"
            f"{p['trials']} ({p['success_rate'] * 100:.0f} %); per trial "
            + ", ".join("yes" if s else "no" for s in p["per_trial"])
            + f" (tilt >= {p['criterion']['tilt_deg']:g} deg for >= "
            f"{p['criterion']['hold_s']:g} s over the cup while grasped).",
        ]
    lines += ["", "## Two-way ANOVA (method x set size) and Tukey HSD", ""]
    for t, st in results["statistics"].items():
        lines += [f"### {TASK_LABELS[t]}", ""]
        if not st.get("anova"):
            lines += [st.get("note", "no analysis"), ""]
            continue
        lines += ["| effect | sum sq | df | F | p |", "|---|---|---|---|---|"]
        for row in st["anova"]:
            f = "" if row["F"] is None else f"{row['F']:.3f}"
            p = "" if row["p"] is None else f"{row['p']:.4g}"
            lines.append(f"| {row['effect']} | {row['sum_sq']:.3g} | {row['df']:g} | {f} | {p} |")
        lines += [
            "",
            "| group 1 | group 2 | mean diff (m) | p adj | reject |",
            "|---|---|---|---|---|",
        ]
        for row in st["tukey"]:
            lines.append(
                f"| {row['group1']} | {row['group2']} | {row['meandiff']:.4f} | "
                f"{row['p-adj']:.4g} | {row['reject']} |"
            )
        lines.append("")
    lines += [
        "## The generated sets",
        "",
        (
            "Kept / tried at beta; whether every generated episode starts at the demo's first "
            "configuration; the cosine between each episode's first-0.5 s joint displacement and "
            "the demo's (median, and the share below 0.7); the median joint-space distance "
            "(rad) of each episode's midpoint from the demo's path."
        ),
        "",
        "| set | kept / tried | stop | same start | start cosine | below 0.7 | midway distance |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, g in results["generation"].items():
        d = g.get("data") or {}
        if not d:
            continue
        lines.append(
            f"| {key} | {g['kept']} / {g['tried']} | {g['stop']} | "
            f"{'yes' if d['same_start_configuration'] else 'no'} | "
            f"{d['start_direction_cosine_median']:.2f} | "
            f"{d['start_direction_cosine_below_0_7'] * 100:.0f} % | "
            f"{d['midway_distance_to_original_rad_median']:.3f} |"
        )
    lines += [
        "",
        "## Why: start noise and action noise",
        "",
        (
            "Mean TCE (cm) of each policy at other start-noise levels (joint std in rad; object "
            "noise scaled alike), and with actions sampled from the policy's Gaussian."
        ),
        "",
    ]
    levels = cfg["noise_sweep"]
    head = "| task | policy | " + " | ".join(f"{j:g} rad" for j in levels) + " | sampled |"
    lines += [head, "|---|---|" + "---|" * (len(levels) + 1)]
    for t in results["tce"]:
        for pid, label, _, _ in POLICIES:
            r = results["tce"][t][pid]
            cells = [f"{m * 100:.2f}" for m in r["noise_sweep_mean_m"]]
            s = r.get("sampled_mean_m")
            cells.append("" if s is None else f"{s * 100:.2f}")
            lines.append(f"| {TASK_LABELS[t]} | {label} | " + " | ".join(cells) + " |")
    lines += [
        "",
        (
            f"Wall time {results['timing']['total_s'] / 60:.1f} min"
            + (
                f" ({results['timing']['stages_done_before']} stages done before, by an "
                "earlier run)"
                if results["timing"]["stages_done_before"]
                else ""
            )
            + f" on "
            f"{results['machine']['cpus']} CPU(s), load average "
            f"{results['machine']['load_start']} at the start, "
            f"{results['machine']['load_end']} at the end."
        ),
        "",
    ]
    return "\n".join(lines)


# -- the study ---------------------------------------------------------------------------------
def run_study(cfg: StudyConfig, overwrite: bool = False, quiet: bool = False) -> dict[str, Any]:
    """Runs the study as configured; returns the results (also written to ``cfg.out``)."""
    cfg.validate()
    out = Path(cfg.out)
    settings = dataclasses.asdict(cfg)
    settings.pop("out")
    if overwrite and out.exists():
        shutil.rmtree(out)
    prev = _read_json(out / "settings.json")
    if prev is not None and prev != settings:
        raise InputError(
            f"{out} holds a study with other settings ({out / 'settings.json'}): "
            "pass --overwrite to start over, or another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    _write_json(out / "settings.json", settings)
    t0 = time.monotonic()
    load_start = _load()

    sources = ("ar", "kinesthetic")
    n_stages = len(cfg.tasks) * (len(sources) + 2 * len(POLICIES)) + (3 if cfg.pouring else 0)
    log = _Log(n_stages, quiet)
    generation: dict[str, Any] = {}
    training: dict[str, Any] = {}
    evals: dict[str, dict[str, Any]] = {}
    for task in cfg.tasks:
        evals[task] = {}
        for source in sources:
            generation[f"{task}/{source}"] = _scale(
                cfg, task, source, out / "data" / f"{task}_{source}.mcap", log
            )
        for pid, label, source, size in POLICIES:
            data = out / "data" / f"{task}_{source}.mcap"
            roles = ["original"] if size == "one" else ["scaled"]
            run = out / "runs" / f"{task}_{pid}"
            name = f"{TASK_LABELS[task]} {label}"
            training[f"{task}/{pid}"] = _train(cfg, data, roles, run, name, log)
            evals[task][pid] = _evaluate(
                cfg, task, run / "best.pt", out / "evals" / f"{task}_{pid}.json", name, log
            )
    pouring = None
    if cfg.pouring:
        data = out / "data" / "pouring_ar.mcap"
        generation["pouring/ar"] = _scale(cfg, "pouring", "ar", data, log)
        run = out / "runs" / "pouring_ar_scale"
        name = "Pouring-Water ARCADE (Xi_scale)"
        training["pouring/ar_scale"] = _train(cfg, data, ["scaled"], run, name, log)
        ev = _evaluate(
            cfg, "pouring", run / "best.pt", out / "evals" / "pouring_ar_scale.json", name, log
        )
        from arcade.sim import POUR_HOLD_S, POUR_OVER_CUP_M, POUR_TILT_DEG

        per = [bool(r["success"]) for r in ev["rollouts"]]
        pouring = {
            "policy": "ar_scale",
            "demos": training["pouring/ar_scale"]["episodes"],
            "trials": len(per),
            "successes": int(sum(per)),
            "success_rate": float(np.mean(per)) if per else float("nan"),
            "per_trial": per,
            "seeds": ev["seeds"],
            "criterion": {
                "tilt_deg": POUR_TILT_DEG,
                "hold_s": POUR_HOLD_S,
                "over_cup_m": POUR_OVER_CUP_M,
            },
            "noise_sweep": [
                {
                    "joint_noise_rad": s["joint_noise_rad"],
                    "success_rate": float(np.mean([bool(r["success"]) for r in s["rollouts"]])),
                }
                for s in ev["noise_sweep"]
            ],
            "sampled_success_rate": None
            if ev["sampled_actions"] is None
            else float(np.mean([bool(r["success"]) for r in ev["sampled_actions"]])),
            "details": [r for r in ev["rollouts"]],
        }

    tce: dict[str, Any] = {}
    stats: dict[str, Any] = {}
    for task in cfg.tasks:
        tce[task] = {}
        for pid, label, _, _ in POLICIES:
            ev = evals[task][pid]
            vals = [float(r["tce_m"]) for r in ev["rollouts"]]
            mean, std = _mean_std(vals)
            tce[task][pid] = {
                "label": label,
                "demos": training[f"{task}/{pid}"]["episodes"],
                "mean_m": mean,
                "std_m": std,
                "values_m": vals,
                "seeds": ev["seeds"],
                "details": ev["rollouts"],
                "noise_sweep_mean_m": [
                    float(np.mean([r["tce_m"] for r in s["rollouts"]])) for s in ev["noise_sweep"]
                ],
                "sampled_mean_m": None
                if ev["sampled_actions"] is None
                else float(np.mean([r["tce_m"] for r in ev["sampled_actions"]])),
            }
        stats[task] = statistics(evals[task])

    untouched = {}
    for task in cfg.tasks:
        if task in ("push", "pick_and_place"):
            from arcade.sim import task_info

            info = task_info(task)
            obj = np.asarray(info.task_objects[0]["position"], dtype=float)
            untouched[task] = float(np.linalg.norm(obj - info.goals[0]))
    results: dict[str, Any] = {
        "config": settings,
        "untouched_tce_m": untouched,
        "tasks": cfg.tasks,
        "rollout_seeds": [cfg.rollout_seed0 + k for k in range(cfg.rollouts)],
        "tce": tce,
        "statistics": stats,
        "pouring": pouring,
        "generation": generation,
        "training": training,
        "timing": {
            "total_s": time.monotonic() - t0,
            "stages_done_before": log.resumed,
            "generation_s": float(sum(g.get("seconds", 0.0) for g in generation.values())),
            "training_s": float(sum(t.get("seconds", 0.0) for t in training.values())),
        },
        "machine": {
            "cpus": os.cpu_count(),
            "load_start": load_start,
            "load_end": _load(),
            "platform": platform.platform(),
            "python": platform.python_version(),
        },
        "versions": _versions(),
    }
    _write_json(out / "results.json", results)
    _write_text(out / "results.md", markdown(results))
    if tce:
        plot(results, out / "study_tce.png")
    if not quiet:
        print(
            f"done in {results['timing']['total_s'] / 60:.1f} min: {out / 'results.md'}, "
            f"{out / 'results.json'}, {out / 'study_tce.png'}",
            flush=True,
        )
        for task in tce:
            cells = ", ".join(
                f"{tce[task][pid]['label']} {tce[task][pid]['mean_m'] * 100:.2f} cm"
                for pid, *_ in POLICIES
            )
            print(f"  {TASK_LABELS[task]}: {cells}")
        if pouring:
            print(f"  Pouring-Water ARCADE (Xi_scale): {pouring['successes']}/{pouring['trials']}")
    return results


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def _versions() -> dict[str, str]:
    import importlib.metadata as md

    v = {}
    for name in ("arcade", "mujoco", "torch", "numpy", "statsmodels", "matplotlib"):
        try:
            v[name] = md.version(name)
        except md.PackageNotFoundError:
            v[name] = "not installed"
    return v


def _parser() -> argparse.ArgumentParser:
    d = StudyConfig()
    p = argparse.ArgumentParser(
        prog="arcade-study",
        description="The paper's study in simulation: generation, training, rollouts, "
        "statistics and the plot, from nothing.",
    )
    p.add_argument("--out", default=d.out, help="output directory (default: %(default)s)")
    p.add_argument(
        "--quick",
        action="store_true",
        help="the whole pipeline, small (a minute or two; for tests)",
    )
    p.add_argument("--tasks", help="comma-separated subset of reach,push,pick_and_place")
    p.add_argument("--no-pouring", action="store_true", help="skip Pouring-Water")
    p.add_argument("--beta", type=float, help=f"Algorithm 2's beta (default {d.beta})")
    p.add_argument("--target", type=int, help=f"demonstrations to generate (default {d.target})")
    p.add_argument(
        "--max-candidates",
        type=int,
        help=f"candidates to try at most per set (default {d.max_candidates})",
    )
    p.add_argument("--seed", type=int, help=f"generation and training seed (default {d.seed})")
    p.add_argument(
        "--train-steps", type=int, help=f"gradient steps per policy (default {d.train_steps})"
    )
    p.add_argument("--rollouts", type=int, help=f"rollouts per policy (default {d.rollouts})")
    p.add_argument(
        "--joint-noise",
        type=float,
        help=f"start noise per arm joint, rad (default {d.joint_noise_rad})",
    )
    p.add_argument(
        "--object-noise",
        type=float,
        help=f"start noise of the object's x, y, m (default {d.object_noise_m})",
    )
    p.add_argument("--overwrite", action="store_true", help="delete --out and start over")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    cfg = quick_config(args.out) if args.quick else StudyConfig(out=args.out)
    overrides = {
        "beta": args.beta,
        "target": args.target,
        "max_candidates": args.max_candidates,
        "seed": args.seed,
        "train_steps": args.train_steps,
        "rollouts": args.rollouts,
        "joint_noise_rad": args.joint_noise,
        "object_noise_m": args.object_noise,
    }
    for k, v in overrides.items():
        if v is not None:
            setattr(cfg, k, v)
    if args.tasks:
        cfg.tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    if args.no_pouring:
        cfg.pouring = False
    try:
        run_study(cfg, overwrite=args.overwrite, quiet=args.quiet)
    except ArcadeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"interrupted: finished stages are kept in {cfg.out}; run the same command "
            "again to go on",
            file=sys.stderr,
        )
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
