"""``arcade-train``: Behavioral Cloning of a :class:`~arcade.policy.GaussianMLP` on an ARCADE dataset.

::

    arcade-train --data scale.mcap --out runs/push
    arcade-train --data scale.mcap --out runs/push --config train.toml --epochs 50 --lr 3e-4
    arcade-train --data scale.mcap --out runs/push --resume          # continue runs/push/last.pt
    python -m arcade.train --help

Settings come from :class:`TrainConfig`'s defaults, then the config file (TOML or JSON, keys as
in :class:`TrainConfig`), then the command line. The seed covers torch, NumPy and the
train/validation split, which is by episode. The run directory gets:

- ``config.json``: the resolved settings;
- ``last.pt``: written every ``checkpoint_every`` epochs and at the end (policy, optimizer,
  scheduler, RNG states: what ``--resume`` needs), and a copy in ``checkpoints/epoch_NNNN.pt``
  (the newest ``keep_checkpoints`` are kept); any of them resumes;
- ``best.pt``: the policy with the lowest validation loss so far (the training loss without a
  validation set);
- ``metrics.jsonl``: one JSON line per epoch: ``train_loss`` and ``val_loss`` (Gaussian NLL per
  action dimension, normalised units), ``val_mse`` (squared error of the mean action, raw units)
  and ``val_nmse`` (the same in normalised units, every dimension weighted alike), ``lr``,
  ``seconds``;
- ``tb/``: TensorBoard events, when ``tensorboard`` is installed.

Every checkpoint loads with ``GaussianMLP.load(path)`` alone. Training runs on CUDA when it is
available (``device = "auto"``), else on the CPU. The defaults train on ~100 demonstrations of
~250 steps in about a minute on 2 CPU cores.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from arcade.dataset import Dataset, load_dataset, split_episodes
from arcade.errors import ArcadeError, InputError
from arcade.policy import GaussianMLP, _atomic_save, load_checkpoint


@dataclass
class TrainConfig:
    """Settings of a training run (the keys of a config file)."""

    #: Dataset file (.mcap).
    data: str = ""
    #: Run directory.
    out: str = ""
    #: Episode roles to train on (None: all).
    roles: list[str] | None = None
    #: Fraction of episodes held out for validation.
    val_fraction: float = 0.1
    #: Seed of torch, NumPy and the split.
    seed: int = 0
    epochs: int = 150
    batch_size: int = 256
    lr: float = 1e-3
    #: Final learning rate of the cosine schedule, as a fraction of ``lr``.
    lr_final_fraction: float = 0.05
    weight_decay: float = 0.0
    grad_clip: float = 10.0
    #: Hidden layer widths of each of the two MLPs.
    hidden: list[int] = field(default_factory=lambda: [256, 256])
    activation: str = "relu"
    log_std_min: float = -5.0
    log_std_max: float = 2.0
    #: Write ``last.pt`` and ``checkpoints/epoch_NNNN.pt`` every this many epochs.
    checkpoint_every: int = 10
    #: How many periodic ``checkpoints/epoch_NNNN.pt`` files to keep (the newest; 0: all).
    keep_checkpoints: int = 3
    #: Stop after this many epochs without a better validation loss (0: never).
    patience: int = 0
    #: ``auto`` (CUDA if available), ``cpu``, ``cuda``, ``cuda:1``, ...
    device: str = "auto"
    #: CPU threads for torch (``torch.set_num_threads``, process-wide; 0: leave torch's default).
    #: Networks this small train fastest on one thread, and on a busy machine more threads are
    #: much slower.
    threads: int = 1
    #: Show a progress bar (tqdm when installed, else a line every few epochs).
    progress: bool = True
    #: Log to TensorBoard when it is installed.
    tensorboard: bool = True

    def validate(self) -> None:
        if not self.data:
            raise InputError("no dataset: pass --data FILE (or `data` in the config file)")
        if not self.out:
            raise InputError("no run directory: pass --out DIR (or `out` in the config file)")
        for name in ("epochs", "batch_size", "checkpoint_every"):
            if int(getattr(self, name)) < 1:
                raise InputError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise InputError(f"lr must be a positive number, got {self.lr}")
        if not self.hidden or any(int(h) < 1 for h in self.hidden):
            raise InputError(f"hidden must list positive layer widths, got {self.hidden}")


@dataclass
class TrainResult:
    """What :func:`train` returns."""

    policy: GaussianMLP
    out: Path
    epochs_run: int
    best_val_loss: float
    history: list[dict[str, float]]
    seconds: float


def load_config_file(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Reads a TOML (``.toml``) or JSON config file into a dict."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as e:
        raise InputError(f"cannot read config file {p}: {e.strerror}") from e
    if p.suffix.lower() == ".toml":
        try:
            import tomllib
        except ImportError:  # Python 3.10
            try:
                import tomli as tomllib  # type: ignore[no-redef]
            except ImportError as e:
                raise InputError(
                    "TOML config files need Python >= 3.11 or `pip install tomli`"
                ) from e
        try:
            cfg = tomllib.loads(text.decode())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
            raise InputError(f"malformed TOML ({e}) in {p}") from e
    else:
        try:
            cfg = json.loads(text)
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            raise InputError(f"malformed JSON ({e}) in {p}") from e
    if not isinstance(cfg, dict):
        raise InputError(f"config file {p} must hold a table / object of settings")
    cfg = cfg.get("train", cfg)  # a [train] table, or the settings at the top level
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(cfg) - known)
    if unknown:
        raise InputError(f"unknown setting(s) {unknown} in {p} (known: {sorted(known)})")
    return cfg


def make_config(overrides: dict[str, Any], config_file: str | None = None) -> TrainConfig:
    """Defaults, then ``config_file``, then ``overrides`` (None values are ignored)."""
    values: dict[str, Any] = {}
    if config_file:
        values.update(load_config_file(config_file))
    values.update({k: v for k, v in overrides.items() if v is not None})
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InputError(f"unknown setting(s) {unknown}")
    try:
        cfg = TrainConfig(**values)
    except TypeError as e:
        raise InputError(str(e)) from e
    return cfg


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(name)
    except RuntimeError as e:
        raise InputError(f"unknown device {name!r}") from e
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise InputError(f"device {name!r} asked for, but CUDA is not available")
    return dev


class _Progress:
    """tqdm when installed, else a plain line every few epochs."""

    def __init__(self, total: int, initial: int, enabled: bool):
        self.total, self.enabled, self.bar = total, enabled, None
        self.last_print = 0.0
        if enabled:
            try:
                from tqdm.auto import tqdm

                self.bar = tqdm(total=total, initial=initial, unit="epoch", dynamic_ncols=True)
            except ImportError:
                pass

    def update(self, epoch: int, metrics: dict[str, float]) -> None:
        if not self.enabled:
            return
        text = {
            k: f"{v:.4g}" for k, v in metrics.items() if k in ("train_loss", "val_loss", "val_nmse")
        }
        if self.bar is not None:
            self.bar.set_postfix(text, refresh=False)
            self.bar.update(1)
        elif time.monotonic() - self.last_print > 2.0 or epoch == self.total:
            self.last_print = time.monotonic()
            print(
                f"epoch {epoch}/{self.total} " + " ".join(f"{k}={v}" for k, v in text.items()),
                flush=True,
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _tensorboard(out: Path, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard not installed
        return None
    return SummaryWriter(log_dir=str(out / "tb"))


@torch.no_grad()
def _evaluate(
    policy: GaussianMLP, states: torch.Tensor, actions: torch.Tensor, batch: int
) -> tuple[float, float, float]:
    """Mean NLL, and mean squared error of the mean action in raw and in normalised units
    (every action dimension weighted alike), over a set."""
    if len(states) == 0:
        return float("nan"), float("nan"), float("nan")
    policy.eval()
    nll, se, nse = 0.0, 0.0, 0.0
    for i in range(0, len(states), batch * 8):
        s, a = states[i : i + batch * 8], actions[i : i + batch * 8]
        nll += float(policy.nll(s, a)) * len(s)
        mean, _ = policy(s)
        se += float((policy.unnormalize_action(mean) - a).pow(2).mean()) * len(s)
        nse += float((mean - policy.normalize_action(a)).pow(2).mean()) * len(s)
    return nll / len(states), se / len(states), nse / len(states)


def _rng_state(gen: torch.Generator) -> dict[str, Any]:
    return {"torch": torch.get_rng_state(), "batches": gen.get_state()}


def train(
    config: TrainConfig,
    resume: str | os.PathLike[str] | None = None,
    dataset: Dataset | None = None,
) -> TrainResult:
    """Trains a policy as configured; see the module docs for what the run directory gets.

    ``resume``: a checkpoint (``last.pt``) to continue from. ``dataset``: an already loaded
    dataset instead of ``config.data``.
    """
    config.validate()
    t0 = time.monotonic()
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    device = pick_device(config.device)
    if config.threads > 0:
        torch.set_num_threads(config.threads)

    torch.manual_seed(config.seed)
    np.random.seed(config.seed % 2**32)
    ds = dataset if dataset is not None else load_dataset(config.data)
    if config.roles:
        ds = ds.select(roles=config.roles)
    if ds.num_samples == 0:
        raise InputError(f"no training samples in {config.data} (roles {config.roles})")
    train_idx, val_idx = split_episodes(ds.num_episodes, config.val_fraction, config.seed)
    train_ds, val_ds = ds.select(episodes=train_idx), ds.select(episodes=val_idx)
    to_t = lambda x: torch.as_tensor(x, dtype=torch.float32, device=device)
    s_train, a_train = to_t(train_ds.states), to_t(train_ds.actions)
    s_val, a_val = to_t(val_ds.states), to_t(val_ds.actions)

    policy = GaussianMLP(
        ds.state_dim,
        ds.state_dim,
        hidden=config.hidden,
        activation=config.activation,
        log_std_min=config.log_std_min,
        log_std_max=config.log_std_max,
        state_names=ds.state_names,
        action_names=[f"delta_{n}" for n in ds.state_names],
    )
    policy.set_normalization(train_ds.states, train_ds.actions)
    policy.to(device)
    optimizer = torch.optim.AdamW(
        policy.parameters(), lr=config.lr, weight_decay=config.weight_decay
    )
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(
        optimizer, T_max=config.epochs, eta_min=config.lr * config.lr_final_fraction
    )
    batches = torch.Generator(device="cpu")
    batches.manual_seed(config.seed)

    start_epoch, best_val, history, since_best = 0, float("inf"), [], 0
    if resume is not None:
        # On the CPU: the RNG states must stay CPU tensors; the optimizer moves its own state.
        ckpt = load_checkpoint(resume, map_location="cpu")
        if "optimizer" not in ckpt:
            raise InputError(
                f"{os.fspath(resume)} holds a policy only: resume needs a trainer's last.pt"
            )
        try:
            policy.load_state_dict(GaussianMLP.from_checkpoint(ckpt["policy"]).state_dict())
            policy.to(device)
            optimizer.load_state_dict(ckpt["optimizer"])
            scheduler.load_state_dict(ckpt["scheduler"])
        except (RuntimeError, ValueError, KeyError) as e:
            raise InputError(
                f"checkpoint {os.fspath(resume)} does not match this configuration ({e})"
            ) from e
        torch.set_rng_state(ckpt["rng"]["torch"])
        batches.set_state(ckpt["rng"]["batches"])
        start_epoch, best_val = int(ckpt["epoch"]), float(ckpt["best_val_loss"])
        history = list(ckpt.get("history", []))
        since_best = int(ckpt.get("since_best", 0))

    (out / "config.json").write_text(json.dumps(dataclasses.asdict(config), indent=2) + "\n")
    meta_info = {
        "dataset": os.fspath(config.data),
        "train_episodes": train_idx.tolist(),
        "val_episodes": val_idx.tolist(),
        "task": ds.meta.get("task"),
        "robot": ds.meta.get("robot"),
        "group": ds.meta.get("group"),
    }

    def save(path: Path, epoch: int, with_trainer: bool) -> None:
        obj: dict[str, Any] = {
            "policy": policy.checkpoint(),
            "epoch": epoch,
            "best_val_loss": best_val,
            "config": dataclasses.asdict(config),
            "data": meta_info,
        }
        if with_trainer:
            obj.update(
                optimizer=optimizer.state_dict(),
                scheduler=scheduler.state_dict(),
                rng=_rng_state(batches),
                history=history,
                since_best=since_best,
            )
        _atomic_save(obj, path)

    tb = _tensorboard(out, config.tensorboard)
    progress = _Progress(config.epochs, start_epoch, config.progress)
    # Closed in the `finally` below, with the progress bar and TensorBoard.
    metrics_file = open(out / "metrics.jsonl", "a" if resume is not None else "w")  # noqa: SIM115
    n, bs = len(s_train), config.batch_size
    epoch = start_epoch
    try:
        for epoch in range(start_epoch + 1, config.epochs + 1):
            policy.train()
            perm = torch.randperm(n, generator=batches).to(device)
            total, count = 0.0, 0
            for i in range(0, n, bs):
                idx = perm[i : i + bs]
                loss = policy.nll(s_train[idx], a_train[idx])
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                if config.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(policy.parameters(), config.grad_clip)
                optimizer.step()
                total += float(loss.detach()) * len(idx)
                count += len(idx)
            scheduler.step()
            train_loss = total / max(count, 1)
            val_loss, val_mse, val_nmse = _evaluate(policy, s_val, a_val, bs)
            score = val_loss if math.isfinite(val_loss) else train_loss
            row = {
                "epoch": epoch,
                "train_loss": train_loss,
                "val_loss": val_loss,
                "val_mse": val_mse,
                "val_nmse": val_nmse,
                "lr": optimizer.param_groups[0]["lr"],
                "seconds": time.monotonic() - t0,
            }
            history.append(row)
            metrics_file.write(json.dumps(row) + "\n")
            metrics_file.flush()
            if tb is not None:
                for k in ("train_loss", "val_loss", "val_mse", "val_nmse", "lr"):
                    if math.isfinite(row[k]):
                        tb.add_scalar(k, row[k], epoch)
            if score < best_val:
                best_val, since_best = score, 0
                save(out / "best.pt", epoch, with_trainer=False)
            else:
                since_best += 1
            if epoch % config.checkpoint_every == 0 or epoch == config.epochs:
                save(out / "last.pt", epoch, with_trainer=True)
                periodic = out / "checkpoints"
                periodic.mkdir(exist_ok=True)
                shutil.copyfile(out / "last.pt", periodic / f"epoch_{epoch:04d}.pt")
                if config.keep_checkpoints > 0:
                    for old in sorted(periodic.glob("epoch_*.pt"))[: -config.keep_checkpoints]:
                        old.unlink()
            progress.update(epoch, row)
            if config.patience and since_best >= config.patience:
                save(out / "last.pt", epoch, with_trainer=True)
                break
    finally:
        progress.close()
        metrics_file.close()
        if tb is not None:
            tb.close()
    if not (out / "best.pt").exists():  # resumed a finished run
        save(out / "best.pt", epoch, with_trainer=False)
    best = GaussianMLP.load(out / "best.pt")
    return TrainResult(best, out, epoch, best_val, history, time.monotonic() - t0)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="arcade-train",
        description="Train a GaussianMLP Behavioral Cloning policy on an ARCADE dataset.",
    )
    p.add_argument("--data", help="dataset file (.mcap)")
    p.add_argument("--out", help="run directory (checkpoints, metrics, config)")
    p.add_argument("--config", help="config file (.toml or .json) with TrainConfig keys")
    p.add_argument(
        "--resume",
        nargs="?",
        const="auto",
        help="continue from a checkpoint (default: OUT/last.pt)",
    )
    p.add_argument(
        "--roles", help="comma-separated episode roles to train on (e.g. accepted,scaled)"
    )
    p.add_argument("--val-fraction", type=float)
    p.add_argument("--seed", type=int)
    p.add_argument("--epochs", type=int)
    p.add_argument("--batch-size", type=int)
    p.add_argument("--lr", type=float)
    p.add_argument("--weight-decay", type=float)
    p.add_argument("--hidden", help="hidden layer widths, comma-separated (e.g. 256,256)")
    p.add_argument("--checkpoint-every", type=int)
    p.add_argument("--patience", type=int)
    p.add_argument("--device", help="auto, cpu, cuda, cuda:N")
    p.add_argument("--threads", type=int, help="torch CPU threads (0: torch's default)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-tensorboard", action="store_true", help="no TensorBoard logs")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        overrides: dict[str, Any] = {
            "data": args.data,
            "out": args.out,
            "val_fraction": args.val_fraction,
            "seed": args.seed,
            "epochs": args.epochs,
            "batch_size": args.batch_size,
            "lr": args.lr,
            "weight_decay": args.weight_decay,
            "checkpoint_every": args.checkpoint_every,
            "patience": args.patience,
            "device": args.device,
            "threads": args.threads,
            "roles": args.roles.split(",") if args.roles else None,
            "hidden": [int(h) for h in args.hidden.split(",")] if args.hidden else None,
            "progress": False if args.no_progress else None,
            "tensorboard": False if args.no_tensorboard else None,
        }
        config = make_config(overrides, args.config)
        resume = args.resume
        if resume == "auto":
            resume = str(Path(config.out) / "last.pt")
        result = train(config, resume=resume)
    except ValueError as e:  # a malformed --hidden
        print(f"error: {e}", file=sys.stderr)
        return 2
    except ArcadeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    last = result.history[-1] if result.history else {}
    print(
        f"trained {result.epochs_run} epochs in {result.seconds:.1f} s: "
        f"best validation loss {result.best_val_loss:.4f}, "
        f"final train loss {last.get('train_loss', float('nan')):.4f}; "
        f"policy in {result.out / 'best.pt'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
