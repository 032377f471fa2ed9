"""The fast path's kernels (dpm/pam/fast/) piece by piece: each conv form against torch's conv,
the native frames kernel against the GEMM it replaces (bit for bit), the packed
oneDNN convs against torch's, and the native library's build and argument checks."""

from __future__ import annotations

import logging

import pytest
import torch

from dpm.pam.cells import ConvGRUCell, ConvLSTMCell
from dpm.pam.fast import frames, fused, hidden, kernels, onednn
from dpm.pam.fast.recurrence import cell_conv, run_gates

native = pytest.mark.skipif(kernels.library() is None, reason="no C compiler")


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
    """The GEMM forms of the fast path (patch gather for 1-2 input channels; the GEMM weight
    gradient onto <= 16 pixels) compute the direct conv, values and gradients."""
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
    small = x[:2].detach()  # the forward of every form but the frames' is torch's conv
    if cin > 2:
        torch.testing.assert_close(cell_conv(conv, small), conv(small), rtol=0, atol=0)


@native
@pytest.mark.parametrize("cell_cls", [ConvLSTMCell, ConvGRUCell])
def test_bf16_autocast_keeps_the_recurrent_state_fp32(cell_cls) -> None:
    """Under bf16 autocast (the training path) the gate arithmetic runs in fp32: the carried
    state (LSTM C, GRU H) stays fp32, so rounding does not build up over the steps, and the
    output stays within bf16 rounding of the fp64 plain cell (measured 0.002-0.003)."""
    torch.manual_seed(0)
    cell = cell_cls(3, 16, stride=2)
    x = torch.randn(4 * 2, 3, 8, 8).contiguous(memory_format=torch.channels_last)
    cell.double()
    state, steps = None, []
    for t in range(4):
        h, state = cell.step(x[2 * t : 2 * t + 2].double(), state)
        steps.append(h)
    exact = torch.cat(steps)
    cell.float()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        fast, state = run_gates(cell, cell_conv(cell.x2h, x), 4, None, keep_all=True)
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
        monkeypatch.setattr(frames.PIECES, "frames_kernel", False)
    elif kernels.library() is None:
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


@native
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


@pytest.mark.parametrize("dtype", [torch.bfloat16, torch.float32])
@pytest.mark.parametrize("size,stride,channels_last", [(8, 2, True), (4, 1, True), (5, 2, False)])
def test_the_small_map_weight_gradient_is_the_convs(dtype, size, stride, channels_last) -> None:
    """hidden.conv_weight_grad onto a small map (patches of the padded input + one GEMM; 8x8 ->
    4x4 stride 2, 4x4 stride 1, an odd 5x5 input in NCHW) is a 5x5 conv's weight gradient
    within fp32 / bf16 rounding of the fp64 one."""
    torch.manual_seed(0)
    x = torch.randn(6, 32, size, size).to(dtype)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    w = torch.randn(96, 32, 5, 5).to(dtype)
    ho = (size - 1) // stride + 1
    dy = torch.randn(6, 96, ho, ho).to(dtype).contiguous(memory_format=torch.channels_last)
    assert hidden.small_map(ho * ho, 96)
    dw = hidden.conv_weight_grad(dy, x, w, stride, 2)
    x64 = x.double().requires_grad_()
    w64 = w.double().requires_grad_()
    y = torch.nn.functional.conv2d(x64, w64, None, stride, 2)
    (rw,) = torch.autograd.grad(y, w64, dy.double())
    tol = 2**-6 if dtype == torch.bfloat16 else 1e-5
    assert (dw.double() - rw).abs().max() <= tol * rw.abs().max()


@native
def test_a_tensor_of_another_width_is_refused() -> None:
    """The bf16 variant reads 2-byte gate inputs: an fp64 (or, for the fp32 variant, a bf16)
    buffer would be read past its end, so `call` refuses it before the kernel runs; so too a
    tensor whose memory is not the rows the kernel reads."""
    gx = torch.randn(2, 4 * 16, 4, 4).contiguous(memory_format=torch.channels_last)
    with pytest.raises(ValueError, match="bfloat16"):
        fused._lstm_forward(gx, gx.bfloat16(), None, 0, 1, None, save=False)  # fp32 kernel, bf16 gh
    h, c, _ = fused._lstm_forward(gx, gx, None, 0, 1, None, save=False)  # consistent: runs
    assert h.dtype == torch.float32 and torch.isfinite(c).all()
    m, k = 2 * 4 * 4, 4 * 16  # NCHW memory is not rows of K: it would be read as garbage
    with pytest.raises(ValueError, match="not rows"):
        kernels.call("lstm_forward", torch.float32, m, 16, gx.contiguous(), k, None, k, None, c, h)


@native
def test_the_library_is_built_once_per_cache(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("DPM_CACHE", str(tmp_path))
    first, key = kernels.build()
    stamp = first.stat().st_mtime_ns
    assert kernels.build() == (first, key) and first.stat().st_mtime_ns == stamp
    assert [p.name for p in (tmp_path / "kernels").iterdir()] == [first.name]  # no temporaries
    assert key in first.name


@native
def test_another_cpu_gets_the_portable_flags_and_a_failing_flag_falls_back(
    tmp_path, monkeypatch, caplog
) -> None:
    """Not x86: no -march / vector-width flags. x86 flags the compiler rejects: one logged
    warning, then the portable build (never a failure)."""
    monkeypatch.setenv("DPM_CACHE", str(tmp_path))
    monkeypatch.setattr(kernels.platform, "machine", lambda: "aarch64")
    assert kernels.flags() == kernels.PORTABLE
    _, portable_key = kernels.build()
    monkeypatch.setattr(kernels.platform, "machine", lambda: "x86_64")
    monkeypatch.setenv("DPM_NATIVE_ARCH", "x86-64-v3")  # the ISA cap's AVX2 build
    assert "-march=x86-64-v3" in kernels.flags()
    monkeypatch.setenv("DPM_NATIVE_ARCH", "no-such-arch")
    with caplog.at_level(logging.WARNING, logger=kernels.__name__):
        lib, key = kernels.build()
    assert key == portable_key and lib.exists()
    assert any("portable" in r.getMessage() for r in caplog.records)


@pytest.mark.skipif(not onednn.available(torch.bfloat16), reason="torch without bf16 oneDNN")
@pytest.mark.parametrize("cin,cout,size", [(16, 64, 16), (32, 128, 8), (128, 512, 4)])
def test_the_packed_conv_gives_torchs_bits(cin: int, cout: int, size: int) -> None:
    """The stream's packed-weight conv (onednn.PackedConv2d) is torch's conv bit for bit."""
    torch.manual_seed(0)
    conv = torch.nn.Conv2d(cin, cout, 5, 1, 2).to(torch.bfloat16)
    conv = conv.to(memory_format=torch.channels_last).requires_grad_(False)
    x = torch.randn(1, cin, size, size).to(torch.bfloat16)
    x = x.contiguous(memory_format=torch.channels_last)
    packed = onednn.PackedConv2d.from_conv(conv)
    with torch.no_grad():
        assert torch.equal(packed(x), conv(x))
        assert torch.equal(packed(x), conv(x))  # the second call: the packed weight reused
