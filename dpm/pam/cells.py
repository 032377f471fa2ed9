"""The recurrent cells of the Perceptual Anticipation Model (thesis §3.2, Eq. 3.6 and 3.7).

This file is the only place the cells' equations are written. Each cell owns its parameters and
one `step`: the input frame (or the layer below's hidden state) X_t and the state of step t-1 in,
H_t and the new state out. 5x5 kernels with "same" padding; the layer's down-sampling (stride 2,
Fig. 3.5) is on the input path only, so the hidden state lives at the output resolution and the
hidden-to-hidden convolution has stride 1. Each equation has one bias per gate, so the gates'
input-path convolutions are one conv `x2h` with all the biases and the hidden path has none.

The CPU fast path (dpm/pam/fast/) computes the same equations with fused kernels. It runs a cell
only while this class's code is the code it was written for (fast/registry.py fingerprints it):
edit a step here, or subclass a cell, and that cell runs this plain step, on every machine.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

KERNEL = 5  # thesis Fig. 3.5: 5x5 kernels everywhere
PAD = KERNEL // 2  # "same" padding; with stride 2 an even R halves exactly


class ConvLSTMCell(nn.Module):
    """Eq. 3.6, gates in the order (I, J, F, O): x2h: Cin -> 4C (+ biases), h2h: C -> 4C."""

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 4 * channels, KERNEL, stride, PAD, bias=True)
        self.h2h = nn.Conv2d(channels, 4 * channels, KERNEL, 1, PAD, bias=False)
        with torch.no_grad():
            # Forget-gate bias 1 (Jozefowicz et al. 2015): keeps memory early in training.
            self.x2h.bias[2 * channels : 3 * channels].fill_(1.0)

    def step(
        self, x: Tensor, state: tuple[Tensor, Tensor] | None
    ) -> tuple[Tensor, tuple[Tensor, Tensor]]:
        """X_t [B, Cin, R, R], (H_t-1, C_t-1) or None (zeros) -> H_t, (H_t, C_t)."""
        gx = self.x2h(x)
        h, c = state if state is not None else (_zeros(gx, self.channels),) * 2
        i, j, f, o = (gx + self.h2h(h)).chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(j)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, (h, c)


class ConvGRUCell(nn.Module):
    """Eq. 3.7 with phi = tanh: x2h: Cin -> 3C (Z, R, candidate; + biases), h2zr: C -> 2C
    (W_hz, W_hr), h2n: C -> C (W_h, applied to R ⊙ H_t-1)."""

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 3 * channels, KERNEL, stride, PAD, bias=True)
        self.h2zr = nn.Conv2d(channels, 2 * channels, KERNEL, 1, PAD, bias=False)
        self.h2n = nn.Conv2d(channels, channels, KERNEL, 1, PAD, bias=False)

    def step(self, x: Tensor, state: Tensor | None) -> tuple[Tensor, Tensor]:
        """X_t [B, Cin, R, R], H_t-1 or None (zeros) -> H_t, H_t."""
        ch = self.channels
        gx = self.x2h(x)
        h = state if state is not None else _zeros(gx, ch)
        z, r = torch.sigmoid(gx[:, : 2 * ch] + self.h2zr(h)).chunk(2, dim=1)
        candidate = torch.tanh(gx[:, 2 * ch :] + self.h2n(r * h))
        h = (1 - z) * h + z * candidate
        return h, h


def _zeros(gx: Tensor, channels: int) -> Tensor:
    """H_0 = C_0 = 0, at the resolution of the input-path output gx."""
    return gx.new_zeros(gx.shape[0], channels, *gx.shape[2:])


CELLS: dict[str, type[nn.Module]] = {"ConvLSTM": ConvLSTMCell, "ConvGRU": ConvGRUCell}
