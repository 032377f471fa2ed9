"""The ConvLSTM (Eq. 3.6) and ConvGRU (Eq. 3.7) cells against their equations.

Expected values come from numpy with explicit loops over pixels and kernel taps (zero padding 2,
stride on the input path only), not from the code under test. Both the fast path
(forward_sequence: batched input convs, patches + GEMM for 1-2 input channels) and the plain
reference (dpm/pam/reference.py) are checked.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dpm.pam import frames, gates, hidden
from dpm.pam.cells import ConvGRUCell, ConvLSTMCell, cell_conv
from dpm.pam.reference import gru_step, lstm_step


def conv_loops(x: np.ndarray, w: np.ndarray, stride: int) -> np.ndarray:
    """x [Cin, H, W], w [Cout, Cin, 5, 5] -> [Cout, H', W'], zero padding 2 ("same")."""
    cin, h, wd = x.shape
    cout = w.shape[0]
    ho, wo = (h - 1) // stride + 1, (wd - 1) // stride + 1
    out = np.zeros((cout, ho, wo))
    for o in range(cout):
        for yy in range(ho):
            for xx in range(wo):
                acc = 0.0
                for c in range(cin):
                    for ky in range(5):
                        for kx in range(5):
                            iy, ix = yy * stride + ky - 2, xx * stride + kx - 2
                            if 0 <= iy < h and 0 <= ix < wd:
                                acc += w[o, c, ky, kx] * x[c, iy, ix]
                out[o, yy, xx] = acc
    return out


def sig(v: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-v))


def _set(conv: torch.nn.Conv2d, w: np.ndarray, b: np.ndarray | None = None) -> None:
    with torch.no_grad():
        conv.weight.copy_(torch.from_numpy(w))
        if b is not None:
            conv.bias.copy_(torch.from_numpy(b))


@pytest.mark.parametrize("cin", [1, 3])  # 1: the patch-GEMM input path; 3: oneDNN's conv
def test_convlstm_matches_eq_3_6(cin: int) -> None:
    rng = np.random.default_rng(1)
    c, steps, size = 2, 3, 6
    # hand-set weights: one (W_x, W_h, b) per gate, in Eq. 3.6's order I, J, F, O
    wx = {g: rng.normal(0, 0.3, (c, cin, 5, 5)) for g in "ijfo"}
    wh = {g: rng.normal(0, 0.3, (c, c, 5, 5)) for g in "ijfo"}
    b = {g: rng.normal(0, 0.3, c) for g in "ijfo"}
    xs = rng.normal(size=(steps, cin, size, size))

    # Eq. 3.6 by hand
    h = np.zeros((c, 3, 3))
    cm = np.zeros((c, 3, 3))
    expected = []
    for t in range(steps):
        pre = {
            g: conv_loops(xs[t], wx[g], 2) + conv_loops(h, wh[g], 1) + b[g][:, None, None]
            for g in "ijfo"
        }
        i, j, f, o = sig(pre["i"]), np.tanh(pre["j"]), sig(pre["f"]), sig(pre["o"])
        cm = f * cm + i * j
        h = o * np.tanh(cm)
        expected.append(h)

    cell = ConvLSTMCell(cin, c, stride=2).double()
    _set(cell.x2h, np.concatenate([wx[g] for g in "ijfo"]), np.concatenate([b[g] for g in "ijfo"]))
    _set(cell.h2h, np.concatenate([wh[g] for g in "ijfo"]))
    x = torch.from_numpy(xs)  # [T*B, Cin, H, W] with B = 1
    hs, (_, c_last) = cell.forward_sequence(x, steps)
    np.testing.assert_allclose(hs.detach().numpy(), np.stack(expected), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(c_last.detach().numpy()[0], cm, rtol=1e-6, atol=1e-9)

    hr = torch.zeros(1, c, 3, 3, dtype=torch.float64)
    cr = hr.clone()
    for t in range(steps):
        hr, cr = lstm_step(cell, x[t : t + 1], hr, cr)
        np.testing.assert_allclose(hr.detach().numpy()[0], expected[t], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("cin", [2, 3])
def test_convgru_matches_eq_3_7(cin: int) -> None:
    rng = np.random.default_rng(2)
    c, steps, size = 2, 3, 5  # odd size: "same" padding with stride 2 gives ceil(5/2) = 3
    wxz, wxr, wx = (rng.normal(0, 0.3, (c, cin, 5, 5)) for _ in range(3))
    whz, whr, wh = (rng.normal(0, 0.3, (c, c, 5, 5)) for _ in range(3))
    bz, br, bn = (rng.normal(0, 0.3, c)[:, None, None] for _ in range(3))
    xs = rng.normal(size=(steps, cin, size, size))

    h = np.zeros((c, 3, 3))
    expected = []
    for t in range(steps):
        z = sig(conv_loops(xs[t], wxz, 2) + conv_loops(h, whz, 1) + bz)
        r = sig(conv_loops(xs[t], wxr, 2) + conv_loops(h, whr, 1) + br)
        cand = np.tanh(conv_loops(xs[t], wx, 2) + conv_loops(r * h, wh, 1) + bn)
        h = (1 - z) * h + z * cand
        expected.append(h)

    cell = ConvGRUCell(cin, c, stride=2).double()
    _set(cell.x2h, np.concatenate([wxz, wxr, wx]), np.concatenate([bz, br, bn]).ravel())
    _set(cell.h2zr, np.concatenate([whz, whr]))
    _set(cell.h2n, wh)
    x = torch.from_numpy(xs)
    hs, _ = cell.forward_sequence(x, steps)
    np.testing.assert_allclose(hs.detach().numpy(), np.stack(expected), rtol=1e-6, atol=1e-9)

    hr = torch.zeros(1, c, 3, 3, dtype=torch.float64)
    for t in range(steps):
        hr = gru_step(cell, x[t : t + 1], hr)
        np.testing.assert_allclose(hr.detach().numpy()[0], expected[t], rtol=1e-6, atol=1e-9)


def test_stride_and_same_padding_shapes() -> None:
    """Fig. 3.5: each layer halves the resolution (stride 2 on the input path), 5x5 kernels."""
    cell = ConvLSTMCell(1, 4, stride=2)
    assert cell.x2h.kernel_size == (5, 5) and cell.h2h.kernel_size == (5, 5)
    assert cell.x2h.stride == (2, 2) and cell.h2h.stride == (1, 1)
    hs, _ = cell.forward_sequence(torch.zeros(3 * 2, 1, 64, 64), 3)
    assert hs.shape == (6, 4, 32, 32)
    gru = ConvGRUCell(4, 8, stride=1)
    hs, _ = gru.forward_sequence(torch.zeros(2, 4, 16, 16), 2)
    assert hs.shape == (2, 8, 16, 16)


@pytest.mark.parametrize(
    "cin,cout,res,stride,batch",
    [
        (64, 256, 4, 1, 16),
        (64, 512, 8, 2, 16),
        (1, 8, 12, 2, 3),
        (2, 8, 12, 2, 3),
        (8, 96, 8, 2, 5),  # onto 4x4: the weight gradient as one GEMM (hidden.SmallMapConv)
    ],
)
def test_gemm_convolutions_equal_direct_convolution(cin, cout, res, stride, batch) -> None:
    """The GEMM forms of the fast path (patch gather for 1-2 input channels; unfold for wide
    convs onto <= 4x4 maps, batches >= 16; the GEMM weight gradient onto <= 16 pixels) compute
    the direct conv, values and gradients."""
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(cin, cout, 5, stride, 2).double()
    x = torch.randn(batch, cin, res, res, dtype=torch.float64)
    x = x.contiguous(memory_format=torch.channels_last).requires_grad_()
    fast = cell_conv(conv, x)
    assert fast.is_contiguous(memory_format=torch.channels_last)
    g = torch.randn_like(fast)
    gx, gw, gb = torch.autograd.grad((fast * g).sum(), (x, conv.weight, conv.bias))
    ref = torch.nn.functional.conv2d(x, conv.weight, conv.bias, stride, 2)
    rx, rw, rb = torch.autograd.grad((ref * g).sum(), (x, conv.weight, conv.bias))
    for a, b in ((fast, ref), (gx, rx), (gw, rw), (gb, rb)):
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-9)
    small = x[:2].detach()  # a streamed frame (batch < 16) takes the direct conv
    if cin > 2:
        torch.testing.assert_close(cell_conv(conv, small), conv(small), rtol=0, atol=0)


@pytest.mark.parametrize("cell_cls", [ConvLSTMCell, ConvGRUCell])
def test_bf16_autocast_keeps_the_recurrent_state_fp32(cell_cls) -> None:
    """Under bf16 autocast (the training path) the gate arithmetic runs in fp32: the carried
    state (LSTM C, GRU H) stays fp32, so rounding does not build up over the steps, and the
    output stays within bf16 rounding of the fp64 cell (measured 0.002-0.003)."""
    torch.manual_seed(0)
    cell = cell_cls(3, 16, stride=2)
    x = torch.randn(4 * 2, 3, 8, 8).contiguous(memory_format=torch.channels_last)
    exact, _ = cell.double().forward_sequence(x.double(), steps=4)
    cell.float()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        fast, state = cell.forward_sequence(x, steps=4)
    carried = state[1] if cell_cls is ConvLSTMCell else state
    assert carried.dtype == torch.float32
    assert fast.shape == exact.shape == (8, 16, 4, 4)
    assert (fast.double() - exact).abs().max() < 0.01


def test_the_frames_conv_is_fp32_under_bf16_autocast() -> None:
    """Frames whose pixels differ by less than bf16 resolves (256 + j/16: all 256 in bf16) and
    a kernel that takes horizontal differences: fp32 inputs give -1/16 inside the image, bf16
    inputs would give 0. The result leaves in bf16, like every conv under autocast. The same
    for weights: (1 + 2^-10) x[j] - x[j] on constant frames is 2^-10, 0 with bf16 weights."""
    cell = ConvLSTMCell(1, 4, stride=1)
    with torch.no_grad():
        cell.x2h.weight.zero_()
        cell.x2h.weight[:, 0, 2, 2] = 1.0
        cell.x2h.weight[:, 0, 2, 3] = -1.0  # x[j] - x[j + 1]
        cell.x2h.bias.zero_()
    x = (256.0 + torch.arange(12.0) / 16).expand(2, 1, 12, 12).contiguous()
    assert torch.equal(x.bfloat16().float(), torch.full_like(x, 256.0))
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = cell_conv(cell.x2h, x)
    assert y.dtype == torch.bfloat16
    inner = y[:, :, :, :-1].float()  # the last column's right neighbour is the zero padding
    assert torch.equal(inner, torch.full_like(inner, -1 / 16))
    with torch.no_grad():
        cell.x2h.weight.zero_()
        cell.x2h.weight[:, 0, 2, 2] = 1.0 + 2**-10
        cell.x2h.weight[:, 0, 2, 1] = -1.0  # (1 + 2^-10) x[j] - x[j - 1]
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = cell_conv(cell.x2h, torch.ones(2, 1, 12, 12))
    inner = y[:, :, 2:-2, 2:-2].float()
    assert torch.equal(inner, torch.full_like(inner, 2**-10))
    with torch.no_grad(), torch.autocast("cpu", dtype=torch.bfloat16):  # inference: the same
        y_inf = cell_conv(cell.x2h, torch.ones(2, 1, 12, 12))
    assert y_inf.dtype == torch.bfloat16 and torch.equal(y_inf, y)


@pytest.mark.parametrize("cin", [1, 2])
def test_the_frames_conv_gradients_under_bf16_autocast(cin: int) -> None:
    """Under bf16 autocast the frames' conv's weight and bias gradients are fp32 and those of
    the fp64 conv (the output gradient arrives in bf16, as autocast hands it). Why it matters:
    a weight gradient rounded to bf16 (tried: a bf16 GEMM) cost 0.034 test MCC over 14 seeds,
    and the second case below is the failure mode: a tap's gradient is a large sum, and what
    tells the taps apart is a difference below bf16's resolution of it."""
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(cin, 8, 5, 2, 2)
    x = torch.randn(6, cin, 12, 12) * 3
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = cell_conv(conv, x)
    g = torch.randn(y.shape).bfloat16()
    gw, gb = torch.autograd.grad(y, (conv.weight, conv.bias), g)
    ref = conv.double()
    y64 = torch.nn.functional.conv2d(x.double(), ref.weight, ref.bias, 2, 2)
    rw, rb = torch.autograd.grad(y64, (ref.weight, ref.bias), g.double())
    assert gw.dtype == torch.float32 and gw.shape == rw.shape
    torch.testing.assert_close(y.double(), y64, rtol=2**-8, atol=2**-8)
    for a, b in ((gw, rw), (gb, rb)):
        assert (a.double() - b).abs().max() <= 2**-8 * b.abs().max()
    # frames bf16 cannot resolve (256 + j/16) under an output gradient of alternating sign:
    # the 256s cancel inside the image, and the inner taps' gradients are what is left
    x = (256.0 + torch.arange(12.0) / 16).expand(2, cin, 12, 12).contiguous()
    g = (-1.0) ** torch.arange(6.0)
    g = g.expand(2, 8, 6, 6).bfloat16()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = cell_conv(conv.float(), x)
    (gw,) = torch.autograd.grad(y, conv.weight, g)
    y64 = torch.nn.functional.conv2d(x.double(), ref.double().weight, ref.bias, 2, 2)
    (rw,) = torch.autograd.grad(y64, ref.weight, g.double())
    # elementwise: the zero padding keeps the border taps' sums large (~2560), the inner ~4
    torch.testing.assert_close(gw.double(), rw, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("kernel", [True, False])
def test_the_frames_conv_blocks_equal_one_gemm_and_cast(monkeypatch, kernel) -> None:
    """The frames' conv under bf16 gives one fp32 GEMM's output, cast once, bit for bit: from
    frames.c (kernel) or, without it, FramesConv casting block by block (here blocks of 8 rows,
    27 of them and a partial one)."""
    monkeypatch.setattr(frames, "BLOCK", 8 * 8)  # 8 output channels: 8 rows a block
    if not kernel:
        monkeypatch.setattr(frames.gates, "library", lambda: None)
    elif frames.gates.library() is None:
        pytest.skip("no C compiler")
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(1, 8, 5, 2, 2)
    x = torch.randn(7, 1, 12, 11)  # 7 * 6 * 6 = 252 output rows
    g = torch.randn(7, 8, 6, 6).bfloat16()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        y = cell_conv(conv, x)
    (gw,) = torch.autograd.grad(y, conv.weight, g)
    one = torch.nn.functional.conv2d(x, conv.weight, conv.bias, 2, 2)
    assert torch.equal(
        y, frames.patches_conv(conv, x, 2, 6, 6).bfloat16().view(7, 6, 6, 8).permute(0, 3, 1, 2)
    )
    torch.testing.assert_close(y.float(), one, rtol=2**-8, atol=2**-8)
    (rw,) = torch.autograd.grad(one, conv.weight, g.float())
    torch.testing.assert_close(gw, rw, rtol=1e-5, atol=1e-5 * rw.abs().max().item())


@pytest.mark.parametrize("grad_rows", [16, 40, 10_000])
def test_the_frames_weight_gradient_sums_every_block_of_rows(monkeypatch, grad_rows) -> None:
    """FramesConv.backward sums the weight gradient GRAD_ROWS rows at a time, the tail joined
    to the last block (here 15 blocks and a tail, 6 and a tail, one block): every row counts
    once, with fp32's accuracy; one block is the one GEMM exactly."""
    monkeypatch.setattr(frames, "GRAD_ROWS", grad_rows)
    torch.manual_seed(0)
    a = torch.randn(26, 263)
    w = torch.randn(8, 26, requires_grad=True)
    y = frames.FramesConv.apply(a, w, torch.bfloat16)
    dy = torch.randn(263, 8).bfloat16()
    (gw,) = torch.autograd.grad(y, w, dy)
    exact = (a.double() @ dy.double()).t()
    torch.testing.assert_close(gw.double(), exact, rtol=1e-5, atol=1e-5)
    if grad_rows >= 263:
        assert torch.equal(gw, (a @ dy.float()).t())


@pytest.mark.skipif(gates.library() is None, reason="no C compiler")
@pytest.mark.parametrize(
    "cin,cout,size,stride,bias,grad_rows",
    [
        (1, 64, 32, 2, True, 3072),
        (2, 128, 13, 2, True, 16),
        (1, 48, 9, 1, False, 40),
        (1, 40, 10, 2, True, 7),
    ],
)
def test_the_frames_kernel_gives_the_patches_gemms_bits(
    monkeypatch, cin, cout, size, stride, bias, grad_rows
) -> None:
    """frames.c's conv straight from the padded frames (KernelFramesConv) against the patches
    + GEMM (FramesConv): the very bits of the output and of the weight gradient (MKL sums a
    reduction this short tap by tap with fused multiply-adds, as the kernel does; the gradient's
    patches are built a block of GRAD_ROWS rows at a time), and each output within half a bf16
    step of the exact sum. Shapes: 16-wide output blocks with rows of 4 and a tail of rows
    (13 -> 7), stride 1, no bias, and the scalar form (40 outputs)."""
    monkeypatch.setattr(frames, "GRAD_ROWS", grad_rows)
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(cin, cout, 5, stride, 2, bias=bias)
    x = torch.randn(3, cin, size, size) * 3
    ho = (size - 1) // stride + 1
    y = frames.fp32_conv(conv, x, stride, ho, ho, torch.bfloat16)
    a, w = frames._patches(conv, x, stride, ho, ho)
    w = w.detach().requires_grad_()
    ref = frames.FramesConv.apply(a, w, torch.bfloat16)
    assert torch.equal(y, ref)
    exact = a.double().t() @ w.double().t()
    assert ((y.double() - exact).abs() <= exact.abs() * 2**-8 + 1e-4).all()
    dy = torch.randn(y.shape).bfloat16()
    params = [conv.weight] + ([conv.bias] if bias else [])
    grads = torch.autograd.grad(y, params, dy)
    (rw,) = torch.autograd.grad(ref, w, dy)
    assert torch.equal(torch.cat([g.reshape(cout, -1) for g in grads], dim=1), rw)


@pytest.mark.skipif(gates.library() is None, reason="no C compiler")
@pytest.mark.parametrize("dtype", [torch.bfloat16, torch.float32])
@pytest.mark.parametrize("size,stride,channels_last", [(8, 2, True), (4, 1, True), (5, 2, False)])
def test_the_small_map_patches_kernel_gives_the_same_weight_gradient(
    monkeypatch, dtype, size, stride, channels_last
) -> None:
    """hidden.conv_weight_grad onto a small map builds its GEMM's patches with patches.c: the
    weight gradient is the one of the padded copy's strided view, bit for bit (the same
    patches, zero padding included, 8x8 -> 4x4 stride 2, 4x4 stride 1, an odd 5x5 input in
    NCHW), and a 5x5 conv's within fp32 / bf16 rounding of the fp64 one."""
    torch.manual_seed(0)
    x = torch.randn(6, 32, size, size).to(dtype)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    w = torch.randn(96, 32, 5, 5).to(dtype)
    ho = (size - 1) // stride + 1
    dy = torch.randn(6, 96, ho, ho).to(dtype).contiguous(memory_format=torch.channels_last)
    assert hidden.small_map(ho * ho, 96)
    dw = hidden.conv_weight_grad(dy, x, w, stride, 2)
    monkeypatch.setattr(hidden.gates, "usable", lambda t: False)
    assert torch.equal(dw, hidden.conv_weight_grad(dy, x, w, stride, 2))
    x64 = x.double().requires_grad_()
    w64 = w.double().requires_grad_()
    y = torch.nn.functional.conv2d(x64, w64, None, stride, 2)
    (rw,) = torch.autograd.grad(y, w64, dy.double())
    tol = 2**-6 if dtype == torch.bfloat16 else 1e-5
    assert (dw.double() - rw).abs().max() <= tol * rw.abs().max()
