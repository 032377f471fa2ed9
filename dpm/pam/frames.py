"""The first layer's input-path conv on the frames (1-2 channels: depth / grayscale), issue 6.

As patches + one GEMM (oneDNN's direct conv has a 25-long reduction here and was 3x slower,
fwd+bwd, measured). The patches are laid out tap-major, one row [N*H'*W'] per kernel tap
(cin, ky, kx), so every write is contiguous, plus a row of ones that carries the bias into the
GEMM (addmm's broadcast copy of the bias was a full extra pass over the output). Measured
(bf16, fwd+bwd, 320 frames of 32x32, one thread): 18.4 ms pixel-major patches, 12.6 ms
tap-major. With stride 2 the taps come from the frames' four pixel phases (unit-stride
slices; a stride-2 slice is gathered one element at a time: stacking the taps took 2-3x
longer, measured).

Under autocast the caller (cells._first_layer) runs it in fp32 and casts the output: with
bf16 frames and weights test MCC was 0.030 below the fp32 reference over 14 seeds (session 4).
Tried in session 5 and not kept: one bf16 GEMM over hi/lo splits of frames and weights
(fp32's accuracy forward, bf16 memory traffic) whose weight gradient, a bf16 GEMM, came out
rounded to bf16: -0.034 test MCC over the same 14 seeds (5 seeds worse by > 0.05). A frame is
nearly constant over large regions, so each tap's gradient is a large sum and what tells the
taps apart (the edges) is a small difference between such sums, below bf16's resolution of
them; the fp32 GEMM keeps it.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor, nn

KERNEL, PAD = 5, 2


def _taps(xp: Tensor, cin: int, s: int, ho: int, wo: int) -> list[Tensor]:
    """The kernel taps of padded frames, in the weight's (cin, ky, kx) order: [N, H', W'] each.

    With stride 2 the frames are first split into their 4 pixel phases (even / odd rows and
    columns), so that every tap is a unit-stride slice of one phase: the gather of a stride-2
    slice copies one element at a time, and stacking the taps took 2-3x longer (measured).
    """
    if s == 1:
        return [
            xp[:, c, ky : ky + ho, kx : kx + wo]
            for c in range(cin)
            for ky in range(KERNEL)
            for kx in range(KERNEL)
        ]
    n, _, hp, wp = xp.shape
    xp = F.pad(xp, (0, -wp % s, 0, -hp % s))  # whole phases (the extra row is never read)
    hp, wp = xp.shape[-2:]
    # phases[py, px, n, c, y, x] = xp[n, c, s*y + py, s*x + px]
    phases = xp.view(n, cin, hp // s, s, wp // s, s).permute(3, 5, 0, 1, 2, 4).contiguous()
    return [
        phases[ky % s, kx % s, :, c, ky // s : ky // s + ho, kx // s : kx // s + wo]
        for c in range(cin)
        for ky in range(KERNEL)
        for kx in range(KERNEL)
    ]


def patches_conv(conv: nn.Conv2d, x: Tensor, s: int, ho: int, wo: int) -> Tensor:
    """conv(x) as tap-major patches + one GEMM in x's dtype -> [N*H'*W', Cout] rows."""
    n = x.shape[0]
    xp = F.pad(x, (PAD, PAD, PAD, PAD))
    taps = _taps(xp, conv.in_channels, s, ho, wo)
    w = conv.weight.reshape(conv.out_channels, -1)
    if conv.bias is not None:
        taps.append(xp.new_ones(n, ho, wo))
        w = torch.cat([w, conv.bias[:, None]], dim=1)
    return torch.stack(taps).view(len(taps), n * ho * wo).t() @ w.t()
