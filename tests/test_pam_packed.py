"""Convs with the weight packed for oneDNN once (dpm/pam/onednn.py): torch's bits.

hidden.PackedConv (a training sequence's hidden convs) and onednn.PackedConv2d (the streaming
copy's convs) hand oneDNN a weight laid out once instead of on every call (issue 6); the
results must be torch's forward conv and convolution_backward's input gradient bit for bit,
so that neither a training's parameters nor a stream's predictions change with them.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from dpm.pam import gates, hidden, onednn
from dpm.pam.cells import ConvGRUCell, ConvLSTMCell
from dpm.pam.data import normalisation
from dpm.pam.inference import StreamingPAM
from dpm.pam.model import PAM, parse_name
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings

packing = pytest.mark.skipif(
    not onednn.available(torch.bfloat16), reason="torch without oneDNN's packed bf16 convs"
)
CL = torch.channels_last


def _model(
    name: str, window: int, episodes: int, steps: int, seed: int, prec: str
) -> tuple[PAM, dict, dict]:
    """A small untrained PAM of this name, its inference header and synthetic episodes."""
    cell, cond, mod = parse_name(name)
    data, _ = synthetic_episodes(episodes, steps, 32, seed=seed)
    p = settings({"window": window, "horizons": 4, "channels": [8, 16, 16], "dense": [32]})
    torch.manual_seed(0)
    model = PAM(model_config(p, cell, cond, mod, 32)).eval()
    header = {
        "modality": mod,
        "conditioning": cond,
        "window": window,
        "horizons": 4,
        "normalisation": normalisation(data),
        "precision": prec,
        "mode": "window",
    }
    return model, header, data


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


def test_training_packs_only_bf16_same_convs() -> None:
    w = torch.zeros(8, 4, 5, 5)
    assert not hidden.PackedConv.usable(w, (2, 2))  # fp32 training: torch's conv as before
    assert not hidden.PackedConv.usable(w.bfloat16(), (1, 1))  # not "same"
    assert hidden.PackedConv.usable(w.bfloat16(), (2, 2)) == onednn.available(torch.bfloat16)


@pytest.mark.skipif(not onednn.available(torch.float32), reason="torch without oneDNN")
@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvGRU-F"])
@pytest.mark.parametrize("prec", ["fp32", "bf16"])
def test_the_streams_packed_convs_predict_torchs_bits(monkeypatch, name, prec) -> None:
    """StreamingPAM's copy packs every cell conv but the frames' (fp32, frames.py), and its
    predictions over 12 frames are bit for bit those of the same copy with torch's convs."""
    if prec == "bf16" and not onednn.available(torch.bfloat16):
        pytest.skip("no oneDNN bf16 convs")
    model, header, data = _model(name, window=3, episodes=1, steps=12, seed=0, prec=prec)

    def run() -> tuple[StreamingPAM, np.ndarray]:
        stream = StreamingPAM(model, header)
        probs = [
            stream.step(
                data["states"][0, t],
                data["actions"][0, t],
                depth=data["depth"][0, t],
                frame=data["frame"][0, t],
            )
            for t in range(12)
        ]
        return stream, np.stack(probs)

    stream, packed = run()
    convs = [m for m in stream.net.cells.modules() if isinstance(m, torch.nn.Conv2d)]
    kinds = [isinstance(m, onednn.PackedConv2d) for m in convs]
    assert kinds.count(False) == 1 and not kinds[0]  # the frames' conv only
    assert all(m.packed is not None for m in convs[1:])  # each was called, packed
    monkeypatch.setattr(onednn.PackedConv2d, "usable", staticmethod(lambda conv: False))
    plain_stream, plain = run()
    assert not any(isinstance(m, onednn.PackedConv2d) for m in plain_stream.net.modules())
    assert np.array_equal(packed, plain)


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


@packing
@pytest.mark.skipif(gates.library() is None, reason="no C compiler")
@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvGRU-F"])
def test_bf16_predictions_do_not_change_with_packing(monkeypatch, name) -> None:
    """predict (batched windows, no gradient, bf16) packs each hidden conv once a sequence
    and gives the same probabilities, bit for bit, as with torch's convs."""
    from dpm.pam.inference import predict

    model, header, data = _model(name, window=5, episodes=2, steps=30, seed=1, prec="bf16")
    made = []
    init = hidden.PackedConv.__init__

    def counted(self, *args, **kwargs) -> None:
        made.append(kwargs.get("backward", True))
        init(self, *args, **kwargs)

    monkeypatch.setattr(hidden.PackedConv, "__init__", counted)
    packed = predict(model, header, data, batch_size=16)["prob"]
    assert made and not any(made)  # forward-only packs, one a hidden conv and batch
    monkeypatch.setattr(hidden.PackedConv, "usable", staticmethod(lambda w, p: False))
    assert np.array_equal(packed, predict(model, header, data, batch_size=16)["prob"])
