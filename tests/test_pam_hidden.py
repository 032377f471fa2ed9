"""dpm/pam/hidden.py's packed hidden convs: the same bits as torch's conv and its gradient.

PackedConv hands oneDNN a weight laid out once per sequence instead of on every call (issue
6); the result must be torch's forward conv and convolution_backward's input gradient bit for
bit, so that a training's parameters do not change with it.
"""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from dpm.pam import gates, hidden
from dpm.pam.cells import ConvGRUCell, ConvLSTMCell

packing = pytest.mark.skipif(
    not hidden._packing_available(), reason="torch without oneDNN's packed bf16 convs"
)
CL = torch.channels_last


@packing
@pytest.mark.parametrize(
    "batch,cin,cout,size",
    [(32, 16, 64, 16), (32, 32, 32, 8), (7, 32, 128, 4), (1, 64, 256, 8), (4, 24, 40, 6)],
)
def test_the_packed_conv_gives_torchs_bits(batch, cin, cout, size) -> None:
    """Forward = F.conv2d and input_grad = convolution_backward's dL/dx, bit for bit: the
    quick profile's hidden shapes, the thesis' widths at batch 1, and an odd width and map."""
    torch.manual_seed(0)
    x = torch.randn(batch, cin, size, size).to(torch.bfloat16).contiguous(memory_format=CL)
    w = (torch.randn(cout, cin, 5, 5) * 0.05).to(torch.bfloat16).contiguous(memory_format=CL)
    dy = torch.randn(batch, cout, size, size).to(torch.bfloat16).contiguous(memory_format=CL)
    packed = hidden.PackedConv(w, x.shape)
    assert torch.equal(packed(x), F.conv2d(x, w, padding=2))
    mask = [True, False, False]
    dx = torch.ops.aten.convolution_backward(
        dy, x, w, None, [1, 1], [2, 2], [1, 1], False, [0, 0], 1, mask
    )[0]
    assert torch.equal(packed.input_grad(dy), dx)
    # a batch of another size than the one packed for (an epoch's last, smaller batch)
    assert torch.equal(packed(x[:3]), F.conv2d(x[:3], w, padding=2))


def test_packing_is_only_for_bf16_same_convs() -> None:
    w = torch.zeros(8, 4, 5, 5)
    assert not hidden.PackedConv.usable(w, (2, 2))  # fp32: torch's conv as before
    assert not hidden.PackedConv.usable(w.bfloat16(), (1, 1))  # not "same"
    assert hidden.PackedConv.usable(w.bfloat16(), (2, 2)) == hidden._packing_available()


@packing
@pytest.mark.skipif(gates.library() is None, reason="no C compiler")
@pytest.mark.parametrize("cls", [ConvLSTMCell, ConvGRUCell])
def test_a_sequences_gradients_do_not_change_with_packing(monkeypatch, cls) -> None:
    """A bf16 training sequence through the fused path (HiddenPath) gives the same output and
    every gradient bit for bit with and without the packed weights, and packs them."""

    def run() -> list[torch.Tensor]:
        torch.manual_seed(0)
        cell = cls(8, 16, stride=2).to(memory_format=CL)
        x = torch.randn(5 * 4, 8, 16, 16).contiguous(memory_format=CL).requires_grad_()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out, _ = cell.forward_sequence(x, 5, None, keep_all=True)
        (out.float() * torch.linspace(-1, 1, out.numel()).view_as(out)).sum().backward()
        return [out.detach(), x.grad, *(p.grad for p in cell.parameters())]

    calls = []
    packed_conv = hidden.PackedConv.__call__
    monkeypatch.setattr(
        hidden.PackedConv, "__call__", lambda s, h: calls.append(1) or packed_conv(s, h)
    )
    with_packing = run()
    steps_with_a_hidden_conv = 4
    assert len(calls) == steps_with_a_hidden_conv * (1 if cls is ConvLSTMCell else 2)
    monkeypatch.setattr(hidden.PackedConv, "usable", staticmethod(lambda w, p: False))
    without = run()
    assert all(torch.equal(a, b) for a, b in zip(with_packing, without, strict=True))


@pytest.mark.skipif(gates.library() is None, reason="no C compiler")
@pytest.mark.parametrize("cls", [ConvLSTMCell, ConvGRUCell])
def test_the_hidden_weight_gradient_reads_the_steps_in_place(cls) -> None:
    """HiddenPath's one weight gradient reads every step's (H_t-1, dL/dy) as views of
    per-sequence buffers (the steps' H, the GRU's R ⊙ H_t-1, the gate gradients): a training
    sequence's forward and backward concatenate no per-step maps."""
    from torch.utils._python_dispatch import TorchDispatchMode

    cats = []

    class Cats(TorchDispatchMode):
        def __torch_dispatch__(self, func, types, args=(), kwargs=None):
            if func is torch.ops.aten.cat.default and args[0][0].dim() == 4:
                cats.append([tuple(t.shape) for t in args[0]])
            return func(*args, **(kwargs or {}))

    torch.manual_seed(0)
    cell = cls(8, 16, stride=2).to(memory_format=CL)
    x = torch.randn(5 * 4, 8, 16, 16).contiguous(memory_format=CL).requires_grad_()
    with Cats(), torch.autocast("cpu", dtype=torch.bfloat16):
        out, _ = cell.forward_sequence(x, 5, None, keep_all=True)
        out.float().sum().backward()
    assert cats == []
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in cell.parameters())
