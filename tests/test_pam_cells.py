"""The plain ConvLSTM (Eq. 3.6) and ConvGRU (Eq. 3.7) cells (dpm/pam/cells.py) against their
equations.

Expected values come from numpy with explicit loops over pixels and kernel taps (zero padding 2,
stride on the input path only), not from the code under test. The fast path is held to these
cells in tests/test_pam_fast.py.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dpm.pam.cells import ConvGRUCell, ConvLSTMCell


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


@pytest.mark.parametrize("cin", [1, 3])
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
    x = torch.from_numpy(xs)[:, None]  # [T, B = 1, Cin, H, W]
    state = None
    for t in range(steps):
        h, state = cell.step(x[t], state)
        np.testing.assert_allclose(h.detach().numpy()[0], expected[t], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(state[1].detach().numpy()[0], cm, rtol=1e-6, atol=1e-9)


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
    x = torch.from_numpy(xs)[:, None]
    state = None
    for t in range(steps):
        h, state = cell.step(x[t], state)
        np.testing.assert_allclose(h.detach().numpy()[0], expected[t], rtol=1e-6, atol=1e-9)


def test_stride_and_same_padding_shapes() -> None:
    """Fig. 3.5: each layer halves the resolution (stride 2 on the input path), 5x5 kernels."""
    cell = ConvLSTMCell(1, 4, stride=2)
    assert cell.x2h.kernel_size == (5, 5) and cell.h2h.kernel_size == (5, 5)
    assert cell.x2h.stride == (2, 2) and cell.h2h.stride == (1, 1)
    h, (_, c) = cell.step(torch.zeros(2, 1, 64, 64), None)
    assert h.shape == c.shape == (2, 4, 32, 32)
    h, _ = cell.step(torch.zeros(2, 1, 64, 64), (h, c))
    assert h.shape == (2, 4, 32, 32)
    gru = ConvGRUCell(4, 8, stride=1)
    h, _ = gru.step(torch.zeros(2, 4, 15, 15), None)
    assert h.shape == (2, 8, 15, 15)


