"""dpm/pam/gates.c (the fused gate kernels) against the cells' torch-op gate arithmetic.

The torch ops are themselves checked against explicit numpy loops of Eq. 3.6 / 3.7
(tests/test_pam_cells.py, fp64); here the fused path must give the same values and gradients
(input, initial state, every parameter), in fp32 to float rounding and under bf16 autocast to
bf16 rounding, whichever conv form feeds it.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from dpm.pam import gates
from dpm.pam.cells import ConvGRUCell, ConvLSTMCell

pytestmark = pytest.mark.skipif(gates.library() is None, reason="no C compiler")


def _run(
    monkeypatch,
    cls,
    use_fused: bool,
    bf16: bool,
    keep_all: bool,
    init: bool,
    cin: int,
    res: int = 8,
    ch: int = 16,
):
    monkeypatch.setenv("DPM_FUSED", "1" if use_fused else "0")
    torch.manual_seed(0)
    cell = cls(cin, ch, stride=2)
    cl = torch.channels_last
    r = res // 2
    x = torch.randn(4 * 3, cin, res, res).contiguous(memory_format=cl).requires_grad_()
    h0 = torch.randn(3, ch, r, r).contiguous(memory_format=cl).requires_grad_()
    c0 = torch.randn(3, ch, r, r).contiguous(memory_format=cl).requires_grad_()
    state = None
    if init:
        state = (h0, c0) if cls is ConvLSTMCell else h0
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
        out, last = cell.forward_sequence(x, 4, state, keep_all=keep_all)
    carried = last[1] if cls is ConvLSTMCell else last
    weights = torch.linspace(-1, 1, out.numel()).view_as(out)
    loss = (out.float() * weights).sum() + (carried.float() ** 2).sum()
    loss.backward()
    grads = [x.grad] + [p.grad for p in cell.parameters()]
    if init:
        grads += [h0.grad] + ([c0.grad] if cls is ConvLSTMCell else [])
    return out.float(), carried, grads


@pytest.mark.parametrize("cls", [ConvLSTMCell, ConvGRUCell])
@pytest.mark.parametrize("keep_all", [True, False])
@pytest.mark.parametrize("init", [False, True])
@pytest.mark.parametrize("cin", [1, 3])  # patch-GEMM and direct-conv input paths
# hidden maps of 16 pixels, convs >= 96 wide (the GEMM form of the hidden convs' one weight
# gradient, hidden.small_map; the GRU's h2n stays direct), and of 64 pixels (oneDNN's)
@pytest.mark.parametrize("res,ch", [(8, 48), (16, 16)])
def test_fused_equals_torch_ops_fp32(monkeypatch, cls, keep_all, init, cin, res, ch) -> None:
    a_out, a_state, a_grads = _run(monkeypatch, cls, True, False, keep_all, init, cin, res, ch)
    b_out, b_state, b_grads = _run(monkeypatch, cls, False, False, keep_all, init, cin, res, ch)
    assert a_state.dtype == torch.float32
    torch.testing.assert_close(a_out, b_out, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(a_state, b_state, rtol=1e-5, atol=1e-6)
    assert len(a_grads) == len(b_grads)
    for ga, gb in zip(a_grads, b_grads, strict=True):
        assert ga is not None and gb is not None
        torch.testing.assert_close(ga, gb, rtol=1e-4, atol=1e-5 * gb.abs().max().item())


@pytest.mark.parametrize("cls", [ConvLSTMCell, ConvGRUCell])
def test_fused_equals_torch_ops_bf16(monkeypatch, cls) -> None:
    """bf16 autocast: both sum gx + gh and round the gradients differently (fp32 in the
    kernel, bf16 in torch), so they agree to bf16 rounding (measured 0.1-1 %), not exactly."""
    a_out, a_state, a_grads = _run(monkeypatch, cls, True, True, True, True, 3)
    b_out, b_state, b_grads = _run(monkeypatch, cls, False, True, True, True, 3)
    assert a_state.dtype == b_state.dtype == torch.float32
    assert (a_out - b_out).abs().max() < 0.02
    assert (a_state - b_state).abs().max() < 0.02
    for ga, gb in zip(a_grads, b_grads, strict=True):
        assert (ga.float() - gb.float()).abs().max() <= 0.03 * gb.float().abs().max()


def test_streaming_step_equals_the_sequence(monkeypatch) -> None:
    """cell.step (one frame, no gradient: the streaming path) == forward_sequence's steps."""
    monkeypatch.setenv("DPM_FUSED", "1")
    torch.manual_seed(1)
    for cls in (ConvLSTMCell, ConvGRUCell):
        cell = cls(2, 8, stride=2)
        x = torch.randn(5 * 2, 2, 8, 8).contiguous(memory_format=torch.channels_last)
        with torch.no_grad():
            seq, _ = cell.forward_sequence(x, 5)
            state, outs = None, []
            for t in range(5):
                h, state = cell.step(
                    torch.nn.functional.conv2d(
                        x[2 * t : 2 * t + 2], cell.x2h.weight, cell.x2h.bias, 2, 2
                    ).contiguous(memory_format=torch.channels_last),
                    state,
                )
                outs.append(h.float())
        torch.testing.assert_close(torch.cat(outs), seq.float(), rtol=1e-5, atol=1e-6)


def test_no_compiler_falls_back_to_torch_ops(tmp_path) -> None:
    """Without a C compiler the cells still run (torch ops), after one line on stderr."""
    code = (
        "import torch\n"
        "from dpm.pam import gates\n"
        "from dpm.pam.cells import ConvLSTMCell\n"
        "assert gates.library() is None\n"
        "h, _ = ConvLSTMCell(1, 4).forward_sequence(torch.randn(4, 1, 8, 8), 2)\n"
        "print(tuple(h.shape))\n"
    )
    env = {"CC": str(tmp_path / "no-such-cc"), "DPM_CACHE": str(tmp_path), "PATH": "/usr/bin"}
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "(4, 4, 4, 4)"
    warnings = [line for line in run.stderr.splitlines() if line.startswith("dpm:")]
    assert len(warnings) == 1 and "gates.c" in warnings[0]


def test_kernel_is_built_once_per_cache(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("DPM_CACHE", str(tmp_path))
    first = gates.build()
    stamp = first.stat().st_mtime_ns
    assert gates.build() == first and first.stat().st_mtime_ns == stamp
    assert [p.name for p in (tmp_path / "kernels").iterdir()] == [first.name]  # no temporaries


def test_a_tensor_of_another_width_is_refused() -> None:
    """The bf16 variant reads 2-byte gate inputs: an fp64 (or, for the fp32 variant, a bf16)
    buffer would be read past its end, so `call` refuses it before the kernel runs; so too a
    tensor whose memory is not the rows the kernel reads."""
    from dpm.pam import fused

    gx = torch.randn(2, 4 * 16, 4, 4).contiguous(memory_format=torch.channels_last)
    with pytest.raises(ValueError, match="bfloat16"):
        fused._lstm_forward(gx, gx.bfloat16(), None, 0, 1, None, save=False)  # fp32 kernel, bf16 gh
    h, c, _ = fused._lstm_forward(gx, gx, None, 0, 1, None, save=False)  # consistent: runs
    assert h.dtype == torch.float32 and torch.isfinite(c).all()
    # a tensor laid out otherwise than rows of K (here NCHW) would be read as garbage: refused
    m, k = 2 * 4 * 4, 4 * 16
    with pytest.raises(ValueError, match="not rows"):
        gates.call("lstm_forward", torch.float32, m, 16, gx.contiguous(), k, None, k, None, c, h)
