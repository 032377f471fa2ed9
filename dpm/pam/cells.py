"""Convolutional recurrent cells of the Perceptual Anticipation Model (thesis §3.2).

ConvLSTM follows Eq. 3.6 and ConvGRU Eq. 3.7: 5x5 kernels, "same" padding, and the layer's
down-sampling (stride 2, Fig. 3.5) on the input path only, so that the hidden state lives at the
output resolution and the hidden-to-hidden convolution has stride 1.

Parameterisation (shared with dpm/pam/reference.py, so the same weights give the same outputs):
the gate convolutions are fused, i.e. one input-path conv `x2h` with all gates' outputs and the
gates' biases b_*, and one hidden-path conv without bias (Eq. 3.6/3.7 have one bias per gate).

- ConvLSTM: x2h: Cin -> 4C, h2h: C -> 4C; gate order (I, J, F, O) as Eq. 3.6 lists them.
- ConvGRU:  x2h: Cin -> 3C (Z, R, candidate), h2zr: C -> 2C (W_hz, W_hr), h2n: C -> C (W_h, on
  R ⊙ H_t-1), with phi = tanh.

Speed (issue 6): `forward_sequence` computes the input-path convolutions of every time step in
one batched conv (the input sequence does not depend on the recurrence), so only the hidden-path
conv remains inside the time loop; the first step's hidden conv is skipped (H_0 = 0). Tensors are
time-major ([T*B, C, H, W] blocks) so that one step is a contiguous slice, and stay in whatever
memory format / autocast dtype the caller chose (the model uses channels_last + bf16 autocast).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

KERNEL = 5  # thesis Fig. 3.5: 5x5 convLSTM everywhere
PAD = KERNEL // 2  # "same" padding; with stride 2 an even R halves exactly


def input_conv(conv: nn.Conv2d, x: Tensor) -> Tensor:
    """The input-path conv of many frames at once; returns a channels_last [N, G*C, H', W'].

    With 1-2 input channels (the first layer: depth / grayscale) oneDNN's direct convolution is
    slow (a 25-long reduction; 3x slower than this on the measured CPU, fwd+bwd), so it becomes
    im2col + one GEMM. Same weights, same result up to float rounding.
    """
    if conv.in_channels > 2:
        return conv(x)
    n, _, h, w = x.shape
    ho = (h + 2 * PAD - KERNEL) // conv.stride[0] + 1
    wo = (w + 2 * PAD - KERNEL) // conv.stride[0] + 1
    cols = F.unfold(x, KERNEL, padding=PAD, stride=conv.stride)  # [N, Cin*25, H'*W']
    cols = cols.transpose(1, 2).reshape(n * ho * wo, -1)
    y = torch.addmm(conv.bias, cols, conv.weight.reshape(conv.out_channels, -1).t())
    return y.view(n, ho, wo, -1).permute(0, 3, 1, 2)  # NHWC memory = channels_last


def _wide(t: Tensor) -> Tensor:
    """Gate arithmetic in at least fp32 (bf16 convs under autocast; fp64 kept for tests)."""
    return t.float() if t.dtype in (torch.bfloat16, torch.float16) else t


class ConvLSTMCell(nn.Module):
    """Eq. 3.6: I, J, F, O gates; C_t = F ⊙ C_t-1 + I ⊙ J; H_t = O ⊙ tanh(C_t)."""

    gates = 4

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 4 * channels, KERNEL, stride, PAD, bias=True)
        self.h2h = nn.Conv2d(channels, 4 * channels, KERNEL, 1, PAD, bias=False)
        with torch.no_grad():
            # Forget-gate bias 1 (Jozefowicz et al. 2015): keeps memory early in training.
            self.x2h.bias[2 * channels : 3 * channels].fill_(1.0)

    def cell(self, g: Tensor, c: Tensor) -> tuple[Tensor, Tensor]:
        """Eq. 3.6 nonlinearities from the summed pre-activations g = W_x*X + W_h*H + b."""
        # fp32 gate arithmetic: bf16 elementwise ops on channel slices of a channels_last tensor
        # are not vectorised here (7x slower than fp32); one conversion pass is cheaper.
        i, j, f, o = _wide(g).chunk(4, dim=1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(j)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, c

    def step(self, gx: Tensor, state: tuple[Tensor, Tensor] | None) -> tuple[Tensor, tuple]:
        """One step from precomputed input-path gates gx = W_x*X_t + b."""
        if state is None:  # H_0 = 0, C_0 = 0: the hidden conv would add exactly 0
            h, c = self.cell(gx, torch.zeros_like(_wide(gx[:, : self.channels])))
        else:
            h, c = self.cell(gx + self.h2h(state[0].to(gx.dtype)), state[1])
        return h, (h, c)

    def forward_sequence(
        self, x: Tensor, steps: int, state: tuple | None = None, keep_all: bool = True
    ) -> tuple[Tensor, tuple]:
        """x: [T*B, Cin, H, W] time-major -> hidden states [T*B, C, H', W'] and the last state.

        keep_all=False returns only the last step's H [B, C, H', W'] (saves a concatenation).
        """
        return _run_sequence(self, x, steps, state, keep_all)


class ConvGRUCell(nn.Module):
    """Eq. 3.7: Z, R gates; H~ = tanh(W_x*X + W_h*(R ⊙ H_t-1) + b); H = (1-Z) ⊙ H_t-1 + Z ⊙ H~."""

    gates = 3

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 3 * channels, KERNEL, stride, PAD, bias=True)
        self.h2zr = nn.Conv2d(channels, 2 * channels, KERNEL, 1, PAD, bias=False)
        self.h2n = nn.Conv2d(channels, channels, KERNEL, 1, PAD, bias=False)

    def cell(self, gx: Tensor, h: Tensor | None) -> Tensor:
        """Eq. 3.7 from input-path pre-activations gx = [W_xz*X+b_z, W_xr*X+b_r, W_x*X+b]."""
        c = self.channels
        if h is None:  # H_0 = 0: both hidden convs contribute 0, and H = Z ⊙ H~
            z = torch.sigmoid(_wide(gx[:, :c]))
            return z * torch.tanh(_wide(gx[:, 2 * c :]))
        zr = _wide(gx[:, : 2 * c] + self.h2zr(h.to(gx.dtype)))
        z, r = torch.sigmoid(zr[:, :c]), torch.sigmoid(zr[:, c:])
        n = torch.tanh(_wide(gx[:, 2 * c :] + self.h2n((r * h).to(gx.dtype))))
        return (1 - z) * h + z * n

    def step(self, gx: Tensor, state: Tensor | None) -> tuple[Tensor, Tensor]:
        h = self.cell(gx, state)
        return h, h

    def forward_sequence(
        self, x: Tensor, steps: int, state: Tensor | None = None, keep_all: bool = True
    ) -> tuple[Tensor, Tensor | None]:
        return _run_sequence(self, x, steps, state, keep_all)


def _run_sequence(
    cell: ConvLSTMCell | ConvGRUCell, x: Tensor, steps: int, state: Any, keep_all: bool
) -> tuple[Tensor, Any]:
    """The fast recurrence: one batched input-path conv for all steps, then only W_h * H."""
    gx = input_conv(cell.x2h, x).chunk(steps, dim=0)
    hs = []
    for t in range(steps):
        h, state = cell.step(gx[t], state)
        if keep_all:
            hs.append(h)
    return (torch.cat(hs, dim=0) if keep_all else h), state


CELLS: dict[str, type[nn.Module]] = {"ConvLSTM": ConvLSTMCell, "ConvGRU": ConvGRUCell}
