"""The first layer's input-path conv on the frames (1-2 channels: depth / grayscale).

As patches + one GEMM: oneDNN's direct conv has a 25-long reduction here and was 3x slower
forward and backward. The patches are laid out tap-major, one row [N*H'*W'] per kernel tap
(cin, ky, kx), so every write is contiguous, plus a row of ones that carries the bias into the
GEMM. With stride 2 the taps come from the frames' four pixel phases (unit-stride slices).

Under autocast the conv runs in fp32 and only its output is cast to autocast's dtype: with bf16
frames and weights the test MCC fell (a frame is nearly constant over large regions, so each
tap's gradient is a large sum, and what tells the taps apart, the edges, is a small difference
between such sums, below bf16's resolution). On the CPU in bf16, native/frames.c computes the
conv straight from the padded frames into bf16 rows (`KernelFramesConv`), and the weight
gradient builds the patches one block of GRAD_ROWS rows at a time, in cache, with the same bits
as the patches GEMM; otherwise (`FramesConv`) the GEMM writes its fp32 output a cache-sized
block of rows at a time and casts each block at once.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dpm.pam.fast import kernels
from dpm.pam.fast.pieces import PIECES

BLOCK = 1 << 18  # fp32 values of a block of output rows: 1 MB, within L2
# Rows of the output gradient per block of the weight gradient's GEMM. A multiple of the
# reduction block of MKL's sgemm here (768 on this machine: measured, a sum over blocks of 768k
# rows, the last one taking the tail, gives the one-GEMM's bits), so that on this machine the
# training is bit for bit the one-GEMM form's; elsewhere the same sum in another order.
GRAD_ROWS = 4 * 768


def _taps(xp: Tensor, cin: int, k: int, s: int, ho: int, wo: int) -> list[Tensor]:
    """The kxk kernel taps of padded frames, in the weight's (cin, ky, kx) order: [N, H', W']
    each.

    With stride 2 the frames are first split into their 4 pixel phases (even / odd rows and
    columns), so that every tap is a unit-stride slice of one phase: the gather of a stride-2
    slice copies one element at a time, which made stacking the taps 2-3x slower.
    """
    if s == 1:
        return [
            xp[:, c, ky : ky + ho, kx : kx + wo]
            for c in range(cin)
            for ky in range(k)
            for kx in range(k)
        ]
    n, _, hp, wp = xp.shape
    if hp % s or wp % s:  # whole phases (the extra row is never read)
        xp = F.pad(xp, (0, -wp % s, 0, -hp % s))
        hp, wp = xp.shape[-2:]
    # phases[py, px, n, c, y, x] = xp[n, c, s*y + py, s*x + px]
    phases = xp.view(n, cin, hp // s, s, wp // s, s).permute(3, 5, 0, 1, 2, 4).contiguous()
    return [
        phases[ky % s, kx % s, :, c, ky // s : ky // s + ho, kx // s : kx // s + wo]
        for c in range(cin)
        for ky in range(k)
        for kx in range(k)
    ]


def _weight(conv: nn.Conv2d) -> Tensor:
    """The weight [Cout, K]: (cin, ky, kx) taps, the bias as a last column."""
    w = conv.weight.reshape(conv.out_channels, -1)
    return w if conv.bias is None else torch.cat([w, conv.bias[:, None]], dim=1)


def _patches(conv: nn.Conv2d, x: Tensor, s: int, ho: int, wo: int) -> tuple[Tensor, Tensor]:
    """The tap-major patches [K, N*H'*W'] of x and the weight [Cout, K] (bias as a column)."""
    n, (k,), (pad,) = x.shape[0], set(conv.kernel_size), set(conv.padding)  # square kernels
    xp = F.pad(x, (pad, pad, pad, pad))
    taps = _taps(xp, conv.in_channels, k, s, ho, wo)
    if conv.bias is not None:
        taps.append(xp.new_ones(n, ho, wo))
    return torch.stack(taps).view(len(taps), n * ho * wo), _weight(conv)


def patches_conv(conv: nn.Conv2d, x: Tensor, s: int, ho: int, wo: int) -> Tensor:
    """conv(x) as tap-major patches + one GEMM in x's dtype -> [N*H'*W', Cout] rows."""
    a, w = _patches(conv, x, s, ho, wo)
    return a.t() @ w.t()


def fp32_conv(conv: nn.Conv2d, x: Tensor, s: int, ho: int, wo: int, dtype: torch.dtype) -> Tensor:
    """patches_conv in fp32 (autocast off), the [N*H'*W', Cout] rows leaving in dtype."""
    with torch.autocast(x.device.type, enabled=False):
        native = PIECES.frames_kernel and kernels.library() is not None
        if dtype == torch.bfloat16 and x.device.type == "cpu" and native:
            (k,), (pad,) = set(conv.kernel_size), set(conv.padding)
            xp = F.pad(x.float(), (pad, pad, pad, pad)).contiguous()  # NCHW: the kernel reads
            return KernelFramesConv.apply(xp, _weight(conv), Geometry(k, s, ho, wo))
        a, w = _patches(conv, x.float(), s, ho, wo)
        return FramesConv.apply(a, w, dtype)


def _weight_grad(patches: Callable[[int, int], Tensor], dy: Tensor) -> Tensor:
    """dw [Cout, K] = a @ dy.float() (fp32: see the module docstring), a block of rows at a
    time: `patches(r0, r1)` gives a's columns r0..r1-1, [K, r1 - r0], and each block of dy is
    cast into one cache-sized fp32 buffer, so the whole fp32 copy of dy (21 MB a quick step,
    168 MB at thesis scale) is never written and read back."""
    m = dy.shape[0]
    buf = torch.empty(min(m, 2 * GRAD_ROWS), dy.shape[1], device=dy.device)
    dw, r0 = None, 0
    while r0 < m:
        r1 = m if m - r0 < 2 * GRAD_ROWS else r0 + GRAD_ROWS  # the tail joins the last block
        b = buf[: r1 - r0]
        b.copy_(dy[r0:r1])
        if dw is None:
            dw = torch.mm(patches(r0, r1), b)
        else:
            dw.addmm_(patches(r0, r1), b)
        r0 = r1
    assert dw is not None  # m > 0
    return dw.t()


class FramesConv(torch.autograd.Function):
    """rows = (a.t() @ w.t()).to(dtype), block by block; gradient for w only (a: the frames)."""

    @staticmethod
    def forward(ctx: Any, a: Tensor, w: Tensor, dtype: torch.dtype) -> Tensor:
        m, cout = a.shape[1], w.shape[0]
        ctx.save_for_backward(a)
        rows = max(1, BLOCK // cout)
        y = torch.empty(m, cout, dtype=dtype, device=a.device)
        block = torch.empty(min(rows, m), cout, device=a.device)
        wt = w.t()
        for r0 in range(0, m, rows):
            r1 = min(m, r0 + rows)
            torch.mm(a[:, r0:r1].t(), wt, out=block[: r1 - r0])
            y[r0:r1].copy_(block[: r1 - r0])
        return y

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[None, Tensor, None]:
        (a,) = ctx.saved_tensors
        return None, _weight_grad(lambda r0, r1: a[:, r0:r1], dy), None


class Geometry(NamedTuple):
    """A square kernel's size, the stride and the output map (H', W')."""

    k: int
    s: int
    ho: int
    wo: int


class KernelFramesConv(torch.autograd.Function):
    """FramesConv's rows in bf16 by dpm/pam/frames.c, straight from the padded frames xp
    [N, cin, Hp, Wp]: the patches are never built whole, only a block at a time for the weight
    gradient. The same bits as FramesConv (see frames.c's header; tested)."""

    @staticmethod
    def forward(ctx: Any, xp: Tensor, w: Tensor, g: Geometry) -> Tensor:
        n, cin, hp, wp = xp.shape
        bias = int(w.shape[1] > cin * g.k * g.k)
        y = torch.empty(n * g.ho * g.wo, w.shape[0], dtype=torch.bfloat16)
        flat = xp.view(n * cin * hp, wp)
        args = (n, cin, hp, wp, g.k, g.s, g.ho, g.wo, bias, w.shape[0], flat, w.t().contiguous())
        kernels.call("frames_forward", torch.bfloat16, *args, y)
        ctx.save_for_backward(xp)
        ctx.g, ctx.bias = g, bias
        return y

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[None, Tensor, None]:
        (xp,) = ctx.saved_tensors
        g: Geometry = ctx.g
        n, cin, hp, wp = xp.shape
        taps = cin * g.k * g.k + ctx.bias
        buf = torch.empty(taps * min(dy.shape[0], 2 * GRAD_ROWS))
        flat = xp.view(n * cin * hp, wp)
        geometry = (cin, hp, wp, g.k, g.s, g.ho, g.wo, ctx.bias)

        def patches(r0: int, r1: int) -> Tensor:
            a = buf[: taps * (r1 - r0)].view(taps, r1 - r0)
            kernels.call("frames_patches", torch.float32, *geometry, r0, r1, flat, a)
            return a

        return None, _weight_grad(patches, dy), None
