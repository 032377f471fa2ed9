"""The Deep Dynamics Model (thesis §3.1, Fig. 3.3): an MLP with dropout, (s_t, a_t) -> s_t+1.

The network predicts the change of state s_t+1 - s_t; inputs and outputs are standardised with
the babbling training split's statistics (`Normalisation`). Dropout follows every hidden layer so
that, kept on at inference, T stochastic passes give the MC-dropout moments of Eq. 3.2. The
file format (`save_ddm` / `load_ddm`) is .safetensors with a JSON header holding the
architecture, the normalisation and the training record (docs/models.md).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from dpm.errors import InputError
from dpm.io import load_safetensors, save_safetensors

FORMAT = "dpm.ddm/1"
STATE_DIM = 28  # thesis §4: P = 28
ACTION_DIM = 7  # thesis §4: Q = 7
# A babbling dimension that never moves would get std 0; flooring keeps the standardisation
# finite (such a dimension then contributes ~0 error, as it should).
STD_FLOOR = 1e-6


@dataclass(frozen=True)
class DDMConfig:
    """Architecture, nanoGPT-style: everything needed to rebuild the network."""

    state_dim: int = STATE_DIM
    action_dim: int = ACTION_DIM
    hidden: int = 256
    depth: int = 3  # hidden layers
    dropout: float = 0.1


@dataclass(frozen=True)
class Normalisation:
    """Babbling statistics: x = [s, a] and y = s_t+1 - s_t, each standardised per dimension."""

    x_mean: np.ndarray
    x_std: np.ndarray
    y_mean: np.ndarray
    y_std: np.ndarray

    @classmethod
    def fit(cls, states: np.ndarray, actions: np.ndarray, next_states: np.ndarray) -> Normalisation:
        x = np.concatenate([states, actions], axis=1).astype(np.float64)
        y = (next_states - states).astype(np.float64)
        return cls(
            x_mean=x.mean(0).astype(np.float32),
            x_std=np.maximum(x.std(0), STD_FLOOR).astype(np.float32),
            y_mean=y.mean(0).astype(np.float32),
            y_std=np.maximum(y.std(0), STD_FLOOR).astype(np.float32),
        )

    def to_json(self) -> dict[str, list[float]]:
        return {k: np.asarray(v, np.float32).tolist() for k, v in asdict(self).items()}

    @classmethod
    def from_json(cls, obj: dict[str, list[float]]) -> Normalisation:
        return cls(
            **{k: np.asarray(obj[k], np.float32) for k in ("x_mean", "x_std", "y_mean", "y_std")}
        )

    def inputs(self, states: np.ndarray, actions: np.ndarray) -> torch.Tensor:
        """Standardised network input for rows of (s_t, a_t)."""
        x = np.concatenate([states, actions], axis=-1)
        return torch.from_numpy(((x - self.x_mean) / self.x_std).astype(np.float32))

    def targets(self, states: np.ndarray, next_states: np.ndarray) -> torch.Tensor:
        """Standardised target: the change of state in units of the babbling change's std."""
        y = (next_states - states - self.y_mean) / self.y_std
        return torch.from_numpy(y.astype(np.float32))


class MaskDropout(nn.Module):
    """nn.Dropout's inverted dropout (zero with probability p, the rest scaled by 1/(1-p)), with
    masks from a numpy PCG64 stream that the owner seeds (`DDM.seed_dropout`).

    Why not nn.Dropout: torch's CPU bernoulli_ draws a double from mt19937 per element, 398 us
    for a 256 x 256 mask: 20-24 % of a DDM training step and over half of an MC-dropout pass
    (profiled). Here each element is one 32-bit PCG64 word compared with (1-p) * 2^32: 68 us.
    """

    def __init__(self, p: float) -> None:
        super().__init__()
        self.p = float(p)
        # P(keep) = threshold / 2^32, (1-p) to within 2^-32
        self.threshold = np.uint32(min(2**32 - 1, round((1.0 - self.p) * 2**32)))
        self.rng = np.random.default_rng(0)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not self.training or self.p == 0.0:
            return x
        n = x.numel()
        words = self.rng.bit_generator.random_raw((n + 1) // 2).view(np.uint32)[:n]
        keep = torch.from_numpy(words < self.threshold).view(x.shape).to(x.device)
        return x * keep.to(x.dtype).mul_(1.0 / (1.0 - self.p))

    def extra_repr(self) -> str:
        return f"p={self.p}"


class DDM(nn.Module):
    """depth x (Linear -> ReLU -> Dropout), then a linear read-out of the standardised change."""

    def __init__(self, cfg: DDMConfig) -> None:
        super().__init__()
        self.cfg = cfg
        layers: list[nn.Module] = []
        width = cfg.state_dim + cfg.action_dim
        for _ in range(cfg.depth):
            layers += [nn.Linear(width, cfg.hidden), nn.ReLU(), MaskDropout(cfg.dropout)]
            width = cfg.hidden
        layers.append(nn.Linear(width, cfg.state_dim))
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)

    def seed_dropout(self, seed: int) -> None:
        """One mask stream for all dropout layers, drawn in forward order: the same seed and the
        same calls give the same masks (training, and the MC passes of Eq. 3.2)."""
        rng = np.random.default_rng(seed)
        for layer in self.net:
            if isinstance(layer, MaskDropout):
                layer.rng = rng


def euclidean_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """L = 1/M sum_i ||s^_i - s_i|| over the mini-batch (thesis §3.1, Model Learning)."""
    return torch.linalg.vector_norm(pred - target, dim=-1).mean()


def save_ddm(
    path: str | os.PathLike[str],
    model: DDM,
    norm: Normalisation,
    training: dict[str, Any],
) -> None:
    header = {
        "format": FORMAT,
        "arch": asdict(model.cfg),
        "norm": norm.to_json(),
        "training": training,
    }
    save_safetensors(path, model.state_dict(), header)


def load_ddm(path: str | os.PathLike[str]) -> tuple[DDM, Normalisation, dict[str, Any]]:
    """Rebuild the DDM from its file; InputError naming the file if it is not a DDM."""
    tensors, header = load_safetensors(path)
    if header.get("format") != FORMAT:
        raise InputError(
            f"{path}: not a DDM file (header format {header.get('format')!r}, expected {FORMAT!r})"
        )
    try:
        cfg = DDMConfig(**header["arch"])
        norm = Normalisation.from_json(header["norm"])
    except (KeyError, TypeError) as exc:
        raise InputError(f"{path}: DDM header lacks architecture/normalisation ({exc})") from None
    model = DDM(cfg)
    try:
        model.load_state_dict(tensors)
    except RuntimeError as exc:
        first = str(exc).splitlines()[0]
        raise InputError(
            f"{path}: weights do not fit the header's architecture ({first})"
        ) from None
    dims = cfg.state_dim + cfg.action_dim
    if norm.x_mean.shape != (dims,) or norm.y_mean.shape != (cfg.state_dim,):
        raise InputError(f"{path}: normalisation has the wrong size for the architecture")
    return model, norm, header
