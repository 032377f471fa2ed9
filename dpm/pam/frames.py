"""The first layer's input-path conv on the frames (1-2 channels: depth / grayscale), issue 6.

Two forms of the same 5x5 "same" conv, both as patches + one GEMM (oneDNN's direct conv has a
25-long reduction here and was 3x slower, fwd+bwd, measured):

- fp32 (`patches_conv`): the patches are laid out tap-major, one row [N*H'*W'] per kernel tap
  (cin, ky, kx), each row one strided slice of the padded frames (so every write is
  contiguous), plus a row of ones that carries the bias into the GEMM (addmm's broadcast copy
  of the bias was a full extra pass over the output). Measured (bf16, fwd+bwd, 320 frames of
  32x32, one thread): 18.4 ms pixel-major patches, 12.6 ms tap-major.
- under bf16 autocast (`FramesConv`): frames and weights each split into a bf16 high part
  and a bf16 low part (x = x_hi + x_lo to 16 bits), and one bf16 GEMM over
  [x_hi | x_lo | 1 | x_hi | 1] x [W_hi | W_hi | b_hi | W_lo | b_lo] = W x + b to about 2^-16
  (the W_lo x_lo term is below that), rounded once to bf16 as autocast's output would be.
  Why: with the frames and this layer's weights rounded to bf16 (a plain bf16 conv), test MCC
  was 0.030 below the fp32 reference over 14 seeds (95 % CI -0.058 .. -0.001); in fp32 this
  conv cost 6-16 % of a quick step (an fp32 output the size of the first layer's gates, then
  a cast); the split keeps fp32's accuracy at bf16's memory traffic. The weight gradient is
  one bf16 GEMM over the [x_hi | x_lo | 1] rows, i.e. against the unrounded frames, rounded to
  bf16 like every other layer's weight gradient under autocast.
"""

from __future__ import annotations

from typing import Any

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


def _split(t: Tensor, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """t = hi + lo, both in dtype (hi: t rounded; lo: what the rounding lost, rounded)."""
    hi = t.to(dtype)
    return hi, (t - hi.float()).to(dtype)


class FramesConv(torch.autograd.Function):
    """The frames' conv under autocast by the hi/lo split (see the module docstring)."""

    @staticmethod
    def forward(  # type: ignore[override]
        ctx: Any, x: Tensor, weight: Tensor, bias: Tensor, s: int, dtype: torch.dtype
    ) -> Tensor:
        n, cin = x.shape[:2]
        ho = (x.shape[-2] + 2 * PAD - KERNEL) // s + 1
        wo = (x.shape[-1] + 2 * PAD - KERNEL) // s + 1
        pad = (PAD, PAD, PAD, PAD)
        x_hi, x_lo = (F.pad(t, pad) for t in _split(x.float(), dtype))
        hi, lo = _taps(x_hi, cin, s, ho, wo), _taps(x_lo, cin, s, ho, wo)
        one = x_hi.new_ones(n, ho, wo)
        # the backward's rows first: [x_hi | x_lo | 1], then the W_lo x_hi and b_lo terms
        a = torch.stack([*hi, *lo, one, *hi, one]).view(-1, n * ho * wo)
        w_hi, w_lo = _split(weight.reshape(weight.shape[0], -1).float(), dtype)
        b_hi, b_lo = _split(bias.float()[:, None], dtype)
        b = torch.cat([w_hi, w_hi, b_hi, w_lo, b_lo], dim=1)
        y = a.t() @ b.t()  # [N*H'*W', Cout] in dtype, fp32 accumulation inside the GEMM
        ctx.save_for_backward(a)
        ctx.taps, ctx.shape = len(hi), weight.shape
        return y.view(n, ho, wo, -1).permute(0, 3, 1, 2)  # NHWC memory = channels_last

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[None, Tensor, Tensor, None, None]:
        (a,) = ctx.saved_tensors
        k = ctx.taps
        n, cout, ho, wo = dy.shape
        rows = dy.permute(0, 2, 3, 1).reshape(n * ho * wo, cout).to(a.dtype)
        g = (a[: 2 * k + 1] @ rows).float()  # [x_hi | x_lo | 1] rows: the unrounded frames
        dw = (g[:k] + g[k : 2 * k]).t().reshape(ctx.shape)
        return None, dw, g[2 * k], None, None
