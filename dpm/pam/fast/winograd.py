"""The hidden-path 5x5 convs (stride 1, "same") in fp32 as Winograd F(4x4, 5x5): fewer FMAs.

On an AVX2 machine oneDNN's direct conv already runs these convs near the core's FMA peak, so
the fast path could only win by doing less arithmetic. Winograd's minimal filtering (Lavin &
Gray 2016) computes each 4x4 output tile from an 8x8 input tile with 64 products per
(input, output) channel pair instead of 16 x 25 = 400: the conv becomes 64 independent GEMMs
[tiles, Cin] x [Cin, Cout] (one `bmm`), between cheap linear transforms of the input tiles
(B^T d B), the weight (G w G^T) and the products (A^T M A). The same function as the direct
conv in exact arithmetic; in fp32 its rounding error is a few 1e-6 relative here (the direct
conv's is a few 1e-7; tests/test_pam_winograd.py holds both to fp64).

The backward is the exact adjoint of the forward: dM = A dY A^T, dV = dM U^T (a bmm), dH = the
overlap-add of B dV B^T; dU = V^T dM (a bmm), and autograd takes dU through the weight
transform to dW. Maps whose sides are not multiples of 4 (none at the thesis' or the quick
scale), every other dtype, and machines whose torch runs AVX-512 kernels use the direct conv
(`usable`): there oneDNN's AVX-512 direct conv is faster and the Winograd form was measured
no faster (quick ConvLSTM, fp32: 69.1 vs 67.9 samples/s, within noise), so those machines
keep the direct conv's fp32 bits; bf16 never takes this path.

Reference (what this computes): `torch.nn.functional.conv2d(h, w, padding=2)`.
"""

from __future__ import annotations

from functools import cache
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

M, R = 4, 5  # output tile, kernel
A = M + R - 1  # input tile: 8
POINTS = (0.0, 1.0, -1.0, 2.0, -2.0, 0.5, -0.5)  # and infinity: the usual F(4, 5) points


@cache
def _matrices_f64() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A^T [M, A], G [A, R], B^T [A, A]) of the 1-D F(M, R) (Toom-Cook at POINTS and
    infinity): y = A^T ((G g) * (B^T d)) is the correlation y_i = sum_k g_k d_(i+k)."""
    at, g = np.zeros((M, A)), np.zeros((A, R))
    for j, p in enumerate(POINTS):
        at[:, j] = [p**i for i in range(M)]
        f = np.prod([p - q for q in POINTS if q != p])
        g[j] = [p**k / f for k in range(R)]
    at[M - 1, A - 1] = g[A - 1, R - 1] = 1.0  # the point at infinity
    # B^T from the identity sum_j A^T[i, j] G[j, k] B^T[j, l] = [l == i + k] (exact here)
    p = np.einsum("ij,jk->ikj", at, g).reshape(M * R, A)
    e = np.zeros((M * R, A))
    for i in range(M):
        for k in range(R):
            e[i * R + k, i + k] = 1.0
    bt = np.linalg.lstsq(p, e, rcond=None)[0]
    assert np.abs(p @ bt - e).max() < 1e-9
    return at, g, bt


@cache
def matrices(dtype: torch.dtype = torch.float32) -> tuple[Tensor, Tensor, Tensor]:
    """(A^T, G, B^T) in dtype (fp32; the tests' fp64)."""
    return tuple(torch.tensor(m, dtype=dtype) for m in _matrices_f64())  # type: ignore[return-value]


def helps_here() -> bool:
    """Whether this machine is one the Winograd form was measured to pay on: torch's CPU
    kernels AVX2 (an AVX2-only CPU, or ATEN_CPU_CAPABILITY=avx2, the ISA cap)."""
    return torch.backends.cpu.get_cpu_capability() == "AVX2"


def usable(h: Tensor, weight: Tensor) -> bool:
    """Whether the fast path runs conv2d(h, weight, padding=2) as wino_conv: fp32 (no
    autocast), a 5x5 kernel, map sides multiples of 4, an AVX2 machine (helps_here)."""
    dev = h.device.type
    return (
        helps_here()
        and h.dtype == torch.float32
        and weight.dtype == torch.float32
        and dev == "cpu"
        and not torch.is_autocast_enabled(dev)
        and tuple(weight.shape[-2:]) == (R, R)
        and h.shape[-2] % M == 0
        and h.shape[-1] % M == 0
    )


def weight_transform(weight: Tensor) -> Tensor:
    """U [A*A, Cin, Cout] = G w G^T per (out, in) channel pair (differentiable: dW = G^T dU G)."""
    _, g, _ = matrices(weight.dtype)
    cout, cin = weight.shape[:2]
    u = torch.einsum("ak,oikl,bl->abio", g, weight, g)
    return u.reshape(A * A, cin, cout)


def _input_transform(h: Tensor) -> Tensor:
    """V [A*A, N*T*T, C] = B^T d B of every overlapping 8x8 tile d of the padded map."""
    _, _, bt = matrices(h.dtype)
    n, c, hh, ww = h.shape
    ty, tx = hh // M, ww // M
    hp = F.pad(h, (2, 2, 2, 2)).contiguous(memory_format=torch.channels_last)  # NHWC memory
    wp = ww + 4
    # d[i, j, n, y, x, c] = hp[n, c, M*y + i, M*x + j]
    d = hp.as_strided((A, A, n, ty, tx, c), (wp * c, c, (hh + 4) * wp * c, M * wp * c, M * c, 1))
    t1 = (bt @ d.contiguous().view(A, -1)).view(A, A, -1)  # rows: [a, j, ...]
    return torch.matmul(bt, t1).view(A * A, n * ty * tx, c)  # columns: [a, b, ...]


def _output_transform(m: Tensor, n: int, hh: int, ww: int) -> Tensor:
    """Y = A^T M A per tile: M [A*A, N*T*T, Cout] -> [N, Cout, H, W] channels_last."""
    at, _, _ = matrices(m.dtype)
    ty, tx, co = hh // M, ww // M, m.shape[-1]
    t2 = (at @ m.view(A, -1)).view(M, A, -1)
    y = torch.matmul(at, t2).view(M, M, n, ty, tx, co)  # [i, j, n, y, x, co]
    y = y.permute(2, 3, 0, 4, 1, 5).reshape(n, hh, ww, co).permute(0, 3, 1, 2)
    return y.contiguous(memory_format=torch.channels_last)  # a 1-tile map's view: canonical


def _output_adjoint(dy: Tensor) -> Tensor:
    """dM = A dY A^T per tile: dY [N, Cout, H, W] -> [A*A, N*T*T, Cout]."""
    at, _, _ = matrices(dy.dtype)
    n, co, hh, ww = dy.shape
    ty, tx = hh // M, ww // M
    rows = dy.permute(0, 2, 3, 1).reshape(n, ty, M, tx, M, co)
    t = rows.permute(2, 4, 0, 1, 3, 5).reshape(M, -1)  # [i, j, n, y, x, co]
    t1 = (at.t() @ t).view(A, M, -1)
    return torch.matmul(at.t(), t1).view(A * A, n * ty * tx, co)


def _input_adjoint(dv: Tensor, n: int, c: int, hh: int, ww: int) -> Tensor:
    """dH: B dV B^T per tile, the overlapping tiles added into the padded map, cropped."""
    _, _, bt = matrices(dv.dtype)
    ty, tx = hh // M, ww // M
    t1 = torch.matmul(bt.t(), dv.view(A, A, -1))  # contract b
    dd = (bt.t() @ t1.view(A, -1)).view(2, M, 2, M, n, ty, tx, c)  # [i, j, ...], i = 4*hi + lo
    out = dv.new_zeros(n, ty + 1, M, tx + 1, M, c)  # the padded map, NHWC, in 4x4 blocks
    for p in (0, 1):
        for q in (0, 1):  # the tiles overlap by half: each quarter goes to one block
            out[:, p : p + ty, :, q : q + tx] += dd[p, :, q].permute(2, 3, 0, 4, 1, 5)
    full = out.view(n, hh + 4, ww + 4, c)[:, 2 : hh + 2, 2 : ww + 2]
    return full.permute(0, 3, 1, 2).contiguous(memory_format=torch.channels_last)


class WinogradPath:
    """W_h * H for the steps of one sequence (recurrence.py's hidden convs in fp32 training):
    U is transformed once per sequence, its gradient summed over the steps by autograd and
    taken through the weight transform once."""

    def __init__(self, conv: torch.nn.Conv2d) -> None:
        assert conv.bias is None and conv.stride == (1, 1) and conv.padding == (2, 2)
        self.u = weight_transform(conv.weight)

    def __call__(self, h: Tensor) -> Tensor:
        return wino_conv(h, self.u)


def wino_conv(h: Tensor, u: Tensor) -> Tensor:
    """conv2d(h, w, padding=2) from U = weight_transform(w), with autograd to h and U."""
    return WinogradConv.apply(h, u)


class WinogradConv(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, h: Tensor, u: Tensor) -> Tensor:
        n, _, hh, ww = h.shape
        v = _input_transform(h)
        ctx.save_for_backward(v, u)
        ctx.shape = h.shape
        return _output_transform(torch.bmm(v, u), n, hh, ww)

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[Tensor | None, Tensor | None]:
        v, u = ctx.saved_tensors
        n, c, hh, ww = ctx.shape
        dm = _output_adjoint(dy)
        dh = du = None
        if ctx.needs_input_grad[0]:
            dh = _input_adjoint(torch.bmm(dm, u.transpose(1, 2)), n, c, hh, ww)
        if ctx.needs_input_grad[1]:
            du = torch.bmm(v.transpose(1, 2), dm)
        return dh, du
