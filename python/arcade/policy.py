"""The paper's Behavioral Cloning policy: a GaussianMLP (needs torch: ``pip install 'arcade[train]'``).

Two MLPs read the (normalised) state: one gives the mean of the action, the other its log
standard deviation (per action dimension, clamped to ``[log_std_min, log_std_max]``). Training
maximises the Gaussian likelihood of the demonstrated actions (:meth:`GaussianMLP.nll`). At
rollout time :meth:`GaussianMLP.act` samples an action from the Gaussian, or returns its mean
with ``deterministic=True``.

States and actions are normalised inside the model (``(x - mean) / std`` with the training
set's statistics, stored as buffers), so a checkpoint is self-contained::

    policy = GaussianMLP.load("runs/push/best.pt")
    action = policy.act(state, deterministic=True)     # NumPy in, NumPy out
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from arcade.errors import FileError, InputError

#: ``format`` key of a checkpoint written by :meth:`GaussianMLP.save` or the trainer.
CHECKPOINT_FORMAT = "arcade-gaussian-mlp"
CHECKPOINT_VERSION = 1

_ACTIVATIONS = {"relu": nn.ReLU, "tanh": nn.Tanh, "elu": nn.ELU, "gelu": nn.GELU}


def mlp(
    in_dim: int, out_dim: int, hidden: Sequence[int], activation: str = "relu"
) -> nn.Sequential:
    """A fully connected network ``in_dim -> hidden... -> out_dim`` (no output activation)."""
    if activation not in _ACTIVATIONS:
        raise InputError(f"unknown activation {activation!r}: expected one of {list(_ACTIVATIONS)}")
    layers: list[nn.Module] = []
    d = in_dim
    for h in hidden:
        layers += [nn.Linear(d, int(h)), _ACTIVATIONS[activation]()]
        d = int(h)
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def _stats(x: np.ndarray, min_std: float) -> tuple[np.ndarray, np.ndarray]:
    mean = x.mean(axis=0) if len(x) else np.zeros(x.shape[1])
    std = x.std(axis=0) if len(x) else np.ones(x.shape[1])
    # Constant columns (a gripper that never moves) would divide by zero.
    std = np.where(std < min_std, 1.0, std)
    return mean, std


class GaussianMLP(nn.Module):
    """A Gaussian policy pi(a | s) = N(mu(s), diag(sigma(s)^2)) with separate MLPs for mu and
    log sigma.

    ``state_dim`` / ``action_dim``: input / output widths; ``hidden``: the hidden layer widths
    of each MLP; ``state_names`` / ``action_names``: column names kept in the checkpoint.
    """

    def __init__(
        self,
        state_dim: int,
        action_dim: int,
        hidden: Sequence[int] = (256, 256),
        activation: str = "relu",
        log_std_min: float = -5.0,
        log_std_max: float = 2.0,
        state_names: Sequence[str] | None = None,
        action_names: Sequence[str] | None = None,
    ):
        super().__init__()
        if state_dim < 1 or action_dim < 1:
            raise InputError(
                f"state_dim and action_dim must be >= 1, got {state_dim}, {action_dim}"
            )
        if not log_std_min < log_std_max:
            raise InputError(f"need log_std_min < log_std_max, got {log_std_min}, {log_std_max}")
        self.config: dict[str, Any] = {
            "state_dim": int(state_dim),
            "action_dim": int(action_dim),
            "hidden": [int(h) for h in hidden],
            "activation": activation,
            "log_std_min": float(log_std_min),
            "log_std_max": float(log_std_max),
            "state_names": list(state_names) if state_names is not None else None,
            "action_names": list(action_names) if action_names is not None else None,
        }
        self.mean_net = mlp(state_dim, action_dim, hidden, activation)
        self.log_std_net = mlp(state_dim, action_dim, hidden, activation)
        self.register_buffer("state_mean", torch.zeros(state_dim))
        self.register_buffer("state_std", torch.ones(state_dim))
        self.register_buffer("action_mean", torch.zeros(action_dim))
        self.register_buffer("action_std", torch.ones(action_dim))

    # -- normalisation -----------------------------------------------------------------------
    @property
    def state_dim(self) -> int:
        return self.config["state_dim"]

    @property
    def action_dim(self) -> int:
        return self.config["action_dim"]

    def set_normalization(
        self, states: np.ndarray, actions: np.ndarray, min_std: float = 1e-6
    ) -> None:
        """Sets the normalisation statistics from training data ``states`` (N, S), ``actions``
        (N, A); columns with a standard deviation below ``min_std`` are only centred."""
        states = np.asarray(states, dtype=np.float64)
        actions = np.asarray(actions, dtype=np.float64)
        if states.ndim != 2 or states.shape[1] != self.state_dim:
            raise InputError(f"states must have shape (N, {self.state_dim}), got {states.shape}")
        if actions.ndim != 2 or actions.shape[1] != self.action_dim:
            raise InputError(f"actions must have shape (N, {self.action_dim}), got {actions.shape}")
        for name, value in zip(
            ("state", "action"), (_stats(states, min_std), _stats(actions, min_std))
        ):
            mean, std = value
            getattr(self, f"{name}_mean").copy_(torch.as_tensor(mean, dtype=torch.float32))
            getattr(self, f"{name}_std").copy_(torch.as_tensor(std, dtype=torch.float32))

    def normalize_state(self, state: torch.Tensor) -> torch.Tensor:
        return (state - self.state_mean) / self.state_std

    def normalize_action(self, action: torch.Tensor) -> torch.Tensor:
        return (action - self.action_mean) / self.action_std

    def unnormalize_action(self, action: torch.Tensor) -> torch.Tensor:
        return action * self.action_std + self.action_mean

    # -- the model ---------------------------------------------------------------------------
    def forward(self, state: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(mean, log_std)`` of the *normalised* action for raw ``state`` (B, S)."""
        z = self.normalize_state(state)
        mean = self.mean_net(z)
        log_std = self.log_std_net(z).clamp(self.config["log_std_min"], self.config["log_std_max"])
        return mean, log_std

    def nll(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        """Mean negative log-likelihood per action dimension of raw ``action`` (B, A) under the
        policy at ``state`` (B, S), in normalised action space (the raw-space likelihood up to
        a constant: the normalisation is affine). The training loss."""
        mean, log_std = self(state)
        target = self.normalize_action(action)
        z = (target - mean) * torch.exp(-log_std)
        return (0.5 * z.pow(2) + log_std + 0.5 * np.log(2 * np.pi)).mean()

    def distribution(self, state: torch.Tensor) -> torch.distributions.Normal:
        """The action distribution at raw ``state``, in raw action units."""
        mean, log_std = self(state)
        return torch.distributions.Normal(
            self.unnormalize_action(mean), torch.exp(log_std) * self.action_std
        )

    @torch.no_grad()
    def act(
        self,
        state: Any,
        deterministic: bool = False,
        generator: torch.Generator | None = None,
    ) -> Any:
        """An action for ``state`` (S,) or a batch (B, S): sampled from the Gaussian, or its mean
        with ``deterministic=True``. NumPy in gives NumPy (float64) out; a tensor gives a tensor.
        ``generator`` (a ``torch.Generator`` on the model's device) makes sampling repeatable."""
        as_numpy = not isinstance(state, torch.Tensor)
        device = self.state_mean.device
        x = torch.as_tensor(np.asarray(state, dtype=np.float32) if as_numpy else state)
        x = x.to(device=device, dtype=torch.float32)
        single = x.ndim == 1
        if single:
            x = x.unsqueeze(0)
        if x.ndim != 2 or x.shape[1] != self.state_dim:
            raise InputError(
                f"state must have shape ({self.state_dim},) or (B, {self.state_dim}), "
                f"got {tuple(x.shape)}"
            )
        if not torch.isfinite(x).all():
            raise InputError("state contains a non-finite value")
        mean, log_std = self(x)
        if deterministic:
            z = mean
        else:
            noise = torch.randn(mean.shape, generator=generator, device=device, dtype=mean.dtype)
            z = mean + torch.exp(log_std) * noise
        a = self.unnormalize_action(z)
        if single:
            a = a[0]
        return a.cpu().double().numpy() if as_numpy else a

    # -- checkpoints -------------------------------------------------------------------------
    def checkpoint(self) -> dict[str, Any]:
        """What :meth:`load` needs: format, config and weights (tensors on the CPU)."""
        return {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "config": dict(self.config),
            "state_dict": {k: v.detach().cpu() for k, v in self.state_dict().items()},
        }

    def save(self, path: str | os.PathLike[str], **extra: Any) -> None:
        """Writes a checkpoint with just the policy (plus ``extra`` entries), atomically."""
        _atomic_save({"policy": self.checkpoint(), **extra}, path)

    @classmethod
    def from_checkpoint(cls, policy: dict[str, Any]) -> GaussianMLP:
        """A policy from the ``policy`` entry of a checkpoint."""
        if policy.get("format") != CHECKPOINT_FORMAT:
            raise InputError(f"not an ARCADE policy checkpoint (format {policy.get('format')!r})")
        if policy.get("version", 0) > CHECKPOINT_VERSION:
            raise InputError(
                f"checkpoint version {policy['version']} is newer than this arcade "
                f"({CHECKPOINT_VERSION})"
            )
        model = cls(**policy["config"])
        model.load_state_dict(policy["state_dict"])
        model.eval()
        return model

    @classmethod
    def load(cls, path: str | os.PathLike[str], map_location: Any = "cpu") -> GaussianMLP:
        """Loads a policy from a checkpoint file alone (written by :meth:`save` or
        ``arcade-train``), in eval mode. Raises ``FileError`` / ``InputError``."""
        ckpt = load_checkpoint(path, map_location)
        if "policy" not in ckpt:
            raise InputError(f"no policy in checkpoint {os.fspath(path)}")
        return cls.from_checkpoint(ckpt["policy"]).to(map_location)


def load_checkpoint(path: str | os.PathLike[str], map_location: Any = "cpu") -> dict[str, Any]:
    """Reads a checkpoint dict (``weights_only``: no code runs from the file)."""
    try:
        ckpt = torch.load(os.fspath(path), map_location=map_location, weights_only=True)
    except FileNotFoundError as e:
        raise FileError(f"cannot read {os.fspath(path)}: no such file") from e
    except OSError as e:
        raise FileError(f"cannot read {os.fspath(path)}: {e.strerror or e}") from e
    except Exception as e:  # torch raises many kinds (UnpicklingError, struct.error, ...)
        raise FileError(
            f"not a readable checkpoint ({type(e).__name__}: {e}): {os.fspath(path)}"
        ) from e
    if not isinstance(ckpt, dict):
        raise InputError(f"not an ARCADE checkpoint: {os.fspath(path)}")
    return ckpt


def _atomic_save(obj: Any, path: str | os.PathLike[str]) -> None:
    path = os.fspath(path)
    parent = os.path.dirname(path) or "."
    os.makedirs(parent, exist_ok=True)
    tmp = os.path.join(parent, f".{os.path.basename(path)}.tmp-{os.getpid()}")
    try:
        torch.save(obj, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
