"""PLAIN REFERENCE implementation of the PAM forward pass, for the benchmark (issue 6).

Written the obvious way, on purpose: fp32, NCHW, one window at a time (every sample re-runs its
own j+1 frames), and per time step and layer the cell's two convolutions (input path on X_t,
hidden path on H_t-1, even when H_0 = 0; the ConvGRU adds its third, W_h * (R ⊙ H_t-1), which
Eq. 3.7 needs). It reads the parameters of a `dpm.pam.model.PAM` (same parameterisation), so the
same weights give the same outputs as the fast path (tests/test_pam_model.py checks this).

Use `ReferencePAM(model)` wherever a PAM module is expected (training, prediction): it shares the
wrapped model's parameters, so an optimiser over it trains the same weights.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dpm.pam.cells import PAD, ConvGRUCell, ConvLSTMCell
from dpm.pam.model import PAM


def lstm_step(cell: ConvLSTMCell, x: Tensor, h: Tensor, c: Tensor) -> tuple[Tensor, Tensor]:
    """Eq. 3.6, two convolutions: W_x * X_t + b and W_h * H_t-1, gates (I, J, F, O)."""
    g = F.conv2d(x, cell.x2h.weight, cell.x2h.bias, cell.stride, PAD)
    g = g + F.conv2d(h, cell.h2h.weight, None, 1, PAD)
    i, j, f, o = g.chunk(4, dim=1)
    c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(j)
    return torch.sigmoid(o) * torch.tanh(c), c


def gru_step(cell: ConvGRUCell, x: Tensor, h: Tensor) -> Tensor:
    """Eq. 3.7: Z, R from W_x*X + W_h*H; H~ = tanh(W_x*X + W_h*(R ⊙ H) + b); H = (1-Z)H + Z H~."""
    ch = cell.channels
    gx = F.conv2d(x, cell.x2h.weight, cell.x2h.bias, cell.stride, PAD)
    zr = gx[:, : 2 * ch] + F.conv2d(h, cell.h2zr.weight, None, 1, PAD)
    z, r = torch.sigmoid(zr[:, :ch]), torch.sigmoid(zr[:, ch:])
    n = torch.tanh(gx[:, 2 * ch :] + F.conv2d(r * h, cell.h2n.weight, None, 1, PAD))
    return (1 - z) * h + z * n


def reference_forward(model: PAM, frames: Tensor, sa: Tensor | None = None) -> Tensor:
    """frames [B, T, c, R, R], sa [B, T, 35] -> logits [B, k] for the window's last step."""
    cfg = model.cfg
    b, steps = frames.shape[:2]
    states: list = []
    r = cfg.resolution
    for cell in model.cells:
        r = (r + 2 * PAD - 5) // cell.stride + 1
        z = frames.new_zeros(b, cell.channels, r, r)
        states.append([z, z.clone()] if isinstance(cell, ConvLSTMCell) else [z])
    for t in range(steps):  # time-major, then layer by layer: the textbook order
        x = frames[:, t]
        for cell, st in zip(model.cells, states, strict=True):
            if isinstance(cell, ConvLSTMCell):
                st[0], st[1] = lstm_step(cell, x, st[0], st[1])
            else:
                st[0] = gru_step(cell, x, st[0])
            x = st[0]
    visual = x.reshape(b, -1)
    sa_feat = None
    if model.sa is not None:
        if sa is None:
            raise ValueError("SA model needs states and actions")
        sa_feat, _ = model.sa(sa)
    return model.fuse(visual, sa_feat)


class ReferencePAM(nn.Module):
    """A PAM whose forward is the plain reference; parameters shared with `model`."""

    def __init__(self, model: PAM) -> None:
        super().__init__()
        model.cells.to(memory_format=torch.contiguous_format)  # the plain layout: NCHW throughout
        self.model = model
        self.cfg = model.cfg

    def forward(self, frames: Tensor, sa: Tensor | None = None, all_steps: bool = False) -> Tensor:
        if all_steps:
            raise ValueError("the reference implements window mode only")
        return reference_forward(self.model, frames, sa)
