"""The Winograd F(4x4, 5x5) hidden convs (dpm/pam/fast/winograd.py) held to the direct conv.

Reference: conv2d(h, w, padding=2). In fp64 the two agree to rounding (the transforms are
exact), so the construction and the adjoint backward are right; in fp32 the Winograd form's
error against fp64 is bounded (a few 1e-6 measured here); and the whole model with the piece
on still equals the plain model (the fp32 grid of tests/test_pam_fast.py runs with it on, since
every map there is a multiple of 4). The piece runs only in fp32 training on an AVX2 machine
(winograd.helps_here, forced on here so that an AVX-512 test machine tests it too), never under
bf16 autocast (the bf16 path's bits stay those of the direct conv).
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F
from test_pam_fast import check_fast_equals_plain_fp32

from dpm.pam.fast import kernels, winograd
from dpm.pam.fast.pieces import PIECES
from dpm.pam.model import PAM, PAMConfig


@pytest.fixture
def avx2(monkeypatch):
    """The Winograd piece on whatever this machine's ISA (it runs only on AVX2 ones)."""
    monkeypatch.setattr(winograd, "helps_here", lambda: True)


SHAPES = [(3, 4, 8, 8), (2, 16, 64, 16), (2, 32, 128, 4), (2, 8, 24, 12)]  # N, Cin, Cout, R


def _case(n: int, c: int, co: int, r: int, dtype: torch.dtype):
    torch.manual_seed(0)
    h = torch.randn(n, c, r, r, dtype=dtype).contiguous(memory_format=torch.channels_last)
    w = torch.randn(co, c, 5, 5, dtype=dtype) * 0.1
    dy = torch.randn(n, co, r, r, dtype=dtype)
    return h.requires_grad_(), w.requires_grad_(), dy


def _direct(h, w, dy):
    h, w = (t.detach().double().requires_grad_() for t in (h, w))
    y = F.conv2d(h, w, padding=2)
    return (y, *torch.autograd.grad(y, (h, w), dy.double()))


def _winograd(h, w, dy):
    y = winograd.wino_conv(h, winograd.weight_transform(w))
    return (y, *torch.autograd.grad(y, (h, w), dy))


def _rel(a: torch.Tensor, ref: torch.Tensor) -> float:
    return float((a.detach().double() - ref.detach()).norm() / ref.detach().norm())


@pytest.mark.parametrize("shape", SHAPES)
def test_winograd_equals_the_direct_conv_in_fp64(shape) -> None:
    """Output, dL/dH and dL/dW to fp64 rounding: the transforms and the adjoints are exact."""
    h, w, dy = _case(*shape, torch.float64)
    for got, ref, name in zip(
        _winograd(h, w, dy), _direct(h, w, dy), ("y", "dh", "dw"), strict=True
    ):
        assert _rel(got, ref) < 1e-12, name


@pytest.mark.parametrize("shape", SHAPES)
def test_winograd_fp32_error_is_float_rounding(shape) -> None:
    """In fp32 within 2e-5 (relative, L2) of the exact conv, output and both gradients; the
    output channels_last (the gate kernels read it without a copy)."""
    h, w, dy = _case(*shape, torch.float32)
    got = _winograd(h, w, dy)
    for g, ref, name in zip(got, _direct(h, w, dy), ("y", "dh", "dw"), strict=True):
        assert g.dtype == torch.float32
        assert _rel(g, ref) < 2e-5, name
    assert got[0].is_contiguous(memory_format=torch.channels_last)


def test_usable_only_for_fp32_maps_of_multiples_of_4(avx2) -> None:
    w = torch.zeros(8, 4, 5, 5)
    assert winograd.usable(torch.zeros(2, 4, 8, 8), w)
    assert not winograd.usable(torch.zeros(2, 4, 6, 6), w)
    assert not winograd.usable(torch.zeros(2, 4, 8, 8, dtype=torch.bfloat16), w)
    assert not winograd.usable(torch.zeros(2, 4, 8, 8, dtype=torch.float64), w.double())
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert not winograd.usable(torch.zeros(2, 4, 8, 8), w)


def _calls(monkeypatch, bf16: bool, on: bool = True) -> int:
    """How many Winograd convs one training step of a small fast ConvLSTM makes."""
    count = {"n": 0}
    real = winograd.wino_conv

    def counting(h, u):
        count["n"] += 1
        return real(h, u)

    monkeypatch.setattr(winograd, "wino_conv", counting)
    monkeypatch.setattr(PIECES, "winograd_hidden", on)
    cfg = PAMConfig("ConvLSTM", "none", "D", 16, window=3, horizons=2, channels=[4, 8], dense=[8])
    torch.manual_seed(0)
    model = PAM(cfg, "fast")
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        logits = model(torch.rand(2, 4, 1, 16, 16))
    logits.sum().backward()
    return count["n"]


@pytest.mark.skipif(kernels.library() is None, reason="no C compiler")
def test_the_piece_runs_in_fp32_training_only(monkeypatch, avx2) -> None:
    assert _calls(monkeypatch, bf16=False) == 2 * 3  # 2 layers x the 3 steps after the first
    assert _calls(monkeypatch, bf16=True) == 0
    assert _calls(monkeypatch, bf16=False, on=False) == 0


@pytest.mark.skipif(kernels.library() is None, reason="no C compiler")
def test_the_piece_runs_on_avx2_machines_only(monkeypatch) -> None:
    monkeypatch.setattr(winograd, "helps_here", lambda: False)
    assert _calls(monkeypatch, bf16=False) == 0


@pytest.mark.skipif(kernels.library() is None, reason="no C compiler")
@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvLSTM-DF", "ConvGRU-SA-F", "ConvGRU-D"])
def test_fast_with_winograd_equals_plain_fp32(name: str, avx2) -> None:
    """The fast model with the Winograd hidden convs against the plain model: logits and every
    gradient, at tests/test_pam_fast.py's fp32 tolerance."""
    check_fast_equals_plain_fp32(name)
