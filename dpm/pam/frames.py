"""The first layer's input-path conv on the frames (1-2 channels: depth / grayscale), issue 6.

As patches + GEMM (oneDNN's direct conv has a 25-long reduction here and was 3x slower,
fwd+bwd, measured), a block of whole frames at a time: each block's patches [K, rows] (one row
per kernel tap, plus a row of ones that carries the bias) are built in a cache-sized buffer,
multiplied, and the block's output written, so neither the patches of a whole sequence nor its
fp32 output ever go to memory whole; the backward rebuilds each block's patches and adds the
block's weight gradient. With stride 2 the taps come from the frames' four pixel phases (even /
odd rows and columns), so every tap is a unit-stride view of one phase and a block's patches
are one strided copy per phase (a stride-2 slice is gathered one element at a time: stacking
the taps took 2-3x longer, measured).

Under autocast it runs in fp32, the output cast to autocast's dtype: with bf16 frames and
weights test MCC was 0.030 below the fp32 reference over 14 seeds (session 4).
Tried in session 5 and not kept: one bf16 GEMM over hi/lo splits of frames and weights
(fp32's accuracy forward, bf16 memory traffic) whose weight gradient, a bf16 GEMM, came out
rounded to bf16: -0.034 test MCC over the same 14 seeds (5 seeds worse by > 0.05). A frame is
nearly constant over large regions, so each tap's gradient is a large sum and what tells the
taps apart (the edges) is a small difference between such sums, below bf16's resolution of
them; the fp32 GEMM keeps it.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

BLOCK = 1 << 18  # output values of a block of frames: 1 MB of fp32, within L2


def _phases(x: Tensor, pad: int, s: int) -> Tensor:
    """Padded frames [N, cin, H, W] -> their s x s pixel phases [s, s, N, cin, H'', W''],
    phases[py, px, n, c, y, x] = padded[n, c, s*y + py, s*x + px] (one phase for s = 1)."""
    xp = F.pad(x, (pad, pad, pad, pad))
    n, cin, hp, wp = xp.shape
    xp = F.pad(xp, (0, -wp % s, 0, -hp % s))  # whole phases (the extra row is never read)
    hp, wp = xp.shape[-2:]
    return xp.view(n, cin, hp // s, s, wp // s, s).permute(3, 5, 0, 1, 2, 4).contiguous()


def _tap_order(cin: int, k: int, s: int) -> tuple[list[tuple[int, int, int, int]], list[int]]:
    """The patches' row order: tap (c, ky, kx) of phase (ky % s, kx % s), phase by phase.

    Returns the phases (py, px, taps down, taps across) and, per patch row, the index of its
    tap in the weight's (cin, ky, kx) flattening.
    """
    groups, order = [], []
    for py in range(s):
        for px in range(s):
            ys, xs = range(py, k, s), range(px, k, s)
            groups.append((py, px, len(ys), len(xs)))
            order += [(c * k + ky) * k + kx for c in range(cin) for ky in ys for kx in xs]
    return groups, order


def _fill(buf: Tensor, phases: Tensor, groups: list, n0: int, n1: int, ho: int, wo: int) -> None:
    """buf[:taps, :rows] = the patches of frames n0..n1 (rows: frame, y, x), phase by phase."""
    cin, hq, wq = phases.shape[3:]
    nb, r = n1 - n0, 0
    for py, px, ni, nj in groups:
        src = phases[py, px, n0:n1]
        taps = src.as_strided(
            (cin, ni, nj, nb, ho, wo), (hq * wq, wq, 1, cin * hq * wq, wq, 1), src.storage_offset()
        )
        buf[r : r + cin * ni * nj, : nb * ho * wo].view(cin, ni, nj, nb, ho, wo).copy_(taps)
        r += cin * ni * nj


def frames_conv(conv: nn.Conv2d, x: Tensor, ho: int, wo: int, dtype: torch.dtype) -> Tensor:
    """conv(x) -> [N*H'*W', Cout] rows in dtype, computed in fp32 (fp64 for fp64 frames),
    autocast off (see the module docstring)."""
    (k,), (pad,), (s,) = set(conv.kernel_size), set(conv.padding), set(conv.stride)
    compute = torch.promote_types(x.dtype, torch.float32)
    with torch.autocast(x.device.type, enabled=False):
        groups, order = _tap_order(conv.in_channels, k, s)
        w = conv.weight.to(compute).reshape(conv.out_channels, -1)[:, order]
        if conv.bias is not None:
            w = torch.cat([w, conv.bias.to(compute)[:, None]], dim=1)
        phases = _phases(x.to(compute), pad, s)
        return FramesConv.apply(phases, w, (groups, ho, wo, conv.bias is not None), dtype)


class FramesConv(torch.autograd.Function):
    """rows = patches.t() @ w.t() in w's dtype, cast to dtype, a block of frames at a time;
    gradient for w only (the frames need none). w: [Cout, taps (+ bias)] in patch-row order."""

    @staticmethod
    def forward(ctx: Any, phases: Tensor, w: Tensor, meta: tuple, dtype: torch.dtype) -> Tensor:
        groups, ho, wo, _ = meta
        n, pix, cout = phases.shape[2], ho * wo, w.shape[0]
        y = torch.empty(n * pix, cout, dtype=dtype, device=w.device)
        buf, per = _buffer(w, meta, n, pix)
        out = None if dtype == w.dtype else torch.empty(per * pix, cout, dtype=w.dtype)
        wt = w.t()
        for n0 in range(0, n, per):
            n1 = min(n, n0 + per)
            rows = (n1 - n0) * pix
            _fill(buf, phases, groups, n0, n1, ho, wo)
            dst = y[n0 * pix : n1 * pix]
            if out is None:
                torch.mm(buf[:, :rows].t(), wt, out=dst)
            else:
                torch.mm(buf[:, :rows].t(), wt, out=out[:rows])
                dst.copy_(out[:rows])  # cast while the block is in cache
        ctx.save_for_backward(phases)
        ctx.meta, ctx.w_shape, ctx.w_dtype = meta, w.shape, w.dtype
        return y

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[None, Tensor, None, None]:
        (phases,) = ctx.saved_tensors
        groups, ho, wo, _ = ctx.meta
        n, pix = phases.shape[2], ho * wo
        dw = torch.zeros(ctx.w_shape[1], ctx.w_shape[0], dtype=ctx.w_dtype, device=dy.device)
        buf, per = _buffer(dw.t(), ctx.meta, n, pix)
        wide = None if dy.dtype == dw.dtype else torch.empty(per * pix, dw.shape[1], dtype=dw.dtype)
        for n0 in range(0, n, per):
            n1 = min(n, n0 + per)
            rows = (n1 - n0) * pix
            _fill(buf, phases, groups, n0, n1, ho, wo)
            g = dy[n0 * pix : n1 * pix]
            if wide is not None:  # fp32: see the module docstring
                g = wide[:rows].copy_(g)
            dw.addmm_(buf[:, :rows], g)
        return None, dw.t(), None, None


def _buffer(w: Tensor, meta: tuple, n: int, pix: int) -> tuple[Tensor, int]:
    """A patches buffer [taps (+ ones), per * pix] for blocks of `per` frames (BLOCK)."""
    per = max(1, min(n, BLOCK // (w.shape[0] * pix)))
    buf = torch.empty(w.shape[1], per * pix, dtype=w.dtype, device=w.device)
    if meta[3]:  # the bias' row of ones
        buf[-1].fill_(1.0)
    return buf, per
