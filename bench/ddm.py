"""The DDM and the labels' MC passes: dropout masks and chunk size, side by side.

- step: one Adam step of the DDM on a batch of 256 (forward, Euclidean loss, backward), with
  dpm's MaskDropout (PCG64 words) against torch's nn.Dropout (bernoulli_), interleaved.
- mc: the MC passes of Eq. 3.2 over 4000 rows x 50 passes (the held-out babbling of the quick
  profile), by rows per forward pass, with either mask source.
"""

from __future__ import annotations

import time
from typing import Any

import torch
from torch import nn

from dpm.config import deterministic_torch
from dpm.ddm.model import DDM, DDMConfig, MaskDropout, euclidean_loss

CONFIGS = (
    DDMConfig(hidden=128, depth=2, dropout=0.05),
    DDMConfig(hidden=256, depth=3, dropout=0.1),
)
CHUNKS = (1 << 18, 1 << 15, 1 << 13, 1 << 11)


def _pair(cfg: DDMConfig) -> dict[str, DDM]:
    """Two DDMs with the same weights: dpm's masks, and torch's nn.Dropout in their place."""
    nets = {}
    for kind in ("MaskDropout", "nn.Dropout"):
        torch.manual_seed(0)
        model = DDM(cfg)
        model.seed_dropout(0)
        if kind == "nn.Dropout":
            for i, layer in enumerate(model.net):
                if isinstance(layer, MaskDropout):
                    model.net[i] = nn.Dropout(cfg.dropout)
        nets[kind] = model.train()
    return nets


def step_ms(cfg: DDMConfig, rounds: int) -> dict[str, float]:
    x, y = torch.randn(16384, 35), torch.randn(16384, 28)
    nets = _pair(cfg)
    opts = {k: torch.optim.Adam(m.parameters(), 1e-3) for k, m in nets.items()}

    def one(kind: str, i: int) -> None:
        idx = slice((i * 256) % 16128, (i * 256) % 16128 + 256)
        loss = euclidean_loss(nets[kind](x[idx]), y[idx])
        opts[kind].zero_grad(set_to_none=True)
        loss.backward()
        opts[kind].step()

    for i in range(20):
        for kind in nets:
            one(kind, i)
    cpu = dict.fromkeys(nets, 0.0)
    for _ in range(rounds):
        for kind in nets:
            t0 = time.process_time()
            for i in range(30):
                one(kind, i)
            cpu[kind] += time.process_time() - t0
    return {k: v / (30 * rounds) * 1e3 for k, v in cpu.items()}


@torch.no_grad()
def mc_s(rows: int, passes: int = 50, n: int = 4000) -> dict[str, float]:
    nets = _pair(DDMConfig(hidden=256, depth=2, dropout=0.05))
    x = torch.randn(n, 35)
    chunk = max(1, rows // passes)
    out = {}
    for kind, model in nets.items():
        t0 = time.process_time()
        for i in range(0, n, chunk):
            model(x[i : i + chunk].repeat(passes, 1))
        out[kind] = time.process_time() - t0
    return out


def measure(rounds: int = 3) -> dict[str, Any]:
    torch.set_num_threads(1)
    deterministic_torch()  # as train_ddm runs
    return {
        "step": [
            {"hidden": c.hidden, "depth": c.depth, "dropout": c.dropout, **step_ms(c, rounds)}
            for c in CONFIGS
        ],
        "mc": [{"rows": r, **mc_s(r)} for r in CHUNKS],
    }
