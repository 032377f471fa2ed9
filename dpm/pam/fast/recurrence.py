"""Convolutional recurrent cells of the Perceptual Anticipation Model (thesis §3.2).

ConvLSTM follows Eq. 3.6 and ConvGRU Eq. 3.7: 5x5 kernels, "same" padding, and the layer's
down-sampling (stride 2, Fig. 3.5) on the input path only, so that the hidden state lives at the
output resolution and the hidden-to-hidden convolution has stride 1.

Parameterisation (shared with dpm/pam/reference.py, so the same weights give the same outputs):
the gate convolutions are fused, i.e. one input-path conv `x2h` with all gates' outputs and the
gates' biases b_*, and one hidden-path conv without bias (Eq. 3.6/3.7 have one bias per gate).

- ConvLSTM: x2h: Cin -> 4C, h2h: C -> 4C; gate order (I, J, F, O) as Eq. 3.6 lists them.
- ConvGRU:  x2h: Cin -> 3C (Z, R, candidate), h2zr: C -> 2C (W_hz, W_hr), h2n: C -> C (W_h, on
  R ⊙ H_t-1), with phi = tanh.

Speed (issue 6): `forward_sequence` computes the input-path convolutions of every time step in
one batched conv (the input sequence does not depend on the recurrence), so only the hidden-path
conv remains inside the time loop; the first step's hidden conv is skipped (H_0 = 0). Tensors are
time-major ([T*B, C, H, W] blocks) so that one step is a contiguous slice, and stay in whatever
memory format / autocast dtype the caller chose (the model uses channels_last + bf16 autocast).
On the CPU in fp32/bf16 the gate arithmetic of each step is one C kernel (dpm/pam/fused.py,
`_run_fused`); the torch-op gate functions below are the fallback (GPU, float64, no compiler)
and the reference the kernel is tested against.
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dpm.pam import fused
from dpm.pam.buffers import SequenceGrad, Slot, StepOutputs
from dpm.pam.buffers import image as _image
from dpm.pam.buffers import rows as _rows
from dpm.pam.frames import fp32_conv, patches_conv
from dpm.pam.hidden import HiddenPath, PackedConv, SmallMapConv, small_map

KERNEL = 5  # thesis Fig. 3.5: 5x5 convLSTM everywhere
PAD = KERNEL // 2  # "same" padding; with stride 2 an even R halves exactly


# Convs onto maps this small (the thesis' 4x4 top layer) that are this wide go through unfold +
# GEMM (measured per shape, bf16 fwd+bwd, batch 32: 128 -> 512 42 -> 21 ms, 128 -> 256 15 -> 13,
# but 128 -> 128 6 -> 12, so narrow ones stay direct).
# Batches only: one streamed frame (batch 1) is 16 GEMM rows, and there the direct conv wins
# (bf16 stream update 4.8 vs 10.5 ms, measured).
GEMM_MAX_PIXELS = 16
GEMM_MIN_IN, GEMM_MIN_OUT, GEMM_MIN_BATCH = 64, 256, 16


def _first_layer(conv: nn.Conv2d, x: Tensor, n: int, s: int, ho: int, wo: int) -> Tensor:
    """The 1-2 channel frames' conv (dpm/pam/frames.py): patches + one GEMM, in fp32 even
    under autocast (bf16 frames cost test MCC), the output in autocast's dtype."""
    dev = x.device.type
    if torch.is_autocast_enabled(dev):
        y = fp32_conv(conv, x, s, ho, wo, torch.get_autocast_dtype(dev))
    else:
        y = patches_conv(conv, x, s, ho, wo)
    return y.view(n, ho, wo, -1).permute(0, 3, 1, 2)  # NHWC memory = channels_last


def cell_conv(conv: nn.Conv2d, x: Tensor) -> Tensor:
    """Any of the cells' 5x5 "same" convs (input or hidden path) -> channels_last output.

    Four forms, the same weights and result up to float rounding, chosen by shape:
    - 1-2 input channels (the first layer: depth / grayscale): patches + one GEMM, under
      autocast with fp32's accuracy (dpm/pam/frames.py).
    - a wide conv onto a tiny map (see GEMM_*): unfold + one GEMM; there the kernel is 44 %
      padding and the direct conv was up to 2x slower.
    - in training, a conv onto <= 16 pixels with >= 96 outputs: the direct conv whose weight
      gradient is one GEMM (hidden.SmallMapConv; oneDNN's was 2-2.5x slower there).
    - otherwise the direct conv.
    """
    n, s = x.shape[0], conv.stride[0]
    ho = (x.shape[-2] + 2 * PAD - KERNEL) // s + 1
    wo = (x.shape[-1] + 2 * PAD - KERNEL) // s + 1
    if conv.in_channels <= 2:
        return _first_layer(conv, x, n, s, ho, wo)
    if not _gemm_shape(conv, n, ho * wo):
        if (
            torch.is_grad_enabled()
            and small_map(ho * wo, conv.out_channels)
            and conv.bias is not None
        ):
            return _small_map_conv(conv, x, s)
        return conv(x)
    cols = F.unfold(x, KERNEL, padding=PAD, stride=s).transpose(1, 2).reshape(n * ho * wo, -1)
    w = conv.weight.reshape(conv.out_channels, -1).t()
    y = cols @ w if conv.bias is None else torch.addmm(conv.bias, cols, w)
    return y.view(n, ho, wo, -1).permute(0, 3, 1, 2)  # NHWC memory = channels_last


def _small_map_conv(conv: nn.Conv2d, x: Tensor, s: int) -> Tensor:
    """conv(x) whose weight gradient is one GEMM (hidden.SmallMapConv), in autocast's dtype."""
    dev = x.device.type
    dtype = torch.get_autocast_dtype(dev) if torch.is_autocast_enabled(dev) else x.dtype
    w, b = conv.weight.to(dtype), conv.bias.to(dtype)
    return SmallMapConv.apply(x.to(dtype), w, b, s)


def _gemm_shape(conv: nn.Conv2d, n: int, pixels: int) -> bool:
    """A wide conv onto a tiny map, in a batch: cell_conv's unfold + GEMM form (GEMM_*)."""
    return (
        pixels <= GEMM_MAX_PIXELS
        and conv.in_channels >= GEMM_MIN_IN
        and conv.out_channels >= GEMM_MIN_OUT
        and n >= GEMM_MIN_BATCH
    )


def _hidden_conv(conv: nn.Conv2d, dtype: torch.dtype, gx: Tensor, steps: int) -> Any:
    """W_h * H for a sequence's steps (gx: one step's gates, for the shape): in training the
    direct convs take their weight gradient once for all steps (dpm/pam/hidden.py); in bf16
    inference over several steps, the direct conv with its weight packed once
    (hidden.PackedConv: autocast's cast of it, torch's bits); otherwise cell_conv."""
    direct = not _gemm_shape(conv, gx.shape[0], gx.shape[-2] * gx.shape[-1])
    if torch.is_grad_enabled() and direct:
        return HiddenPath(conv, dtype)
    if direct and steps > 2 and conv.weight.dtype != dtype:  # not the stream's own bf16 copy
        w = conv.weight.to(dtype)
        if PackedConv.usable(w, conv.padding):
            b, _, hh, ww = gx.shape
            return PackedConv(w, torch.Size([b, conv.in_channels, hh, ww]), backward=False)
    return lambda h: cell_conv(conv, h)


# --- Gate arithmetic (Eq. 3.6, 3.7) from the convolutions' pre-activations, in at least fp32.
# A channels_last [B, G*C, H, W] conv output is, in memory, a row-major [B*H*W, G*C] matrix, so
# one gate's channel slice has rows of only C contiguous values: elementwise ops on such slices
# ran 4-5x slower than on contiguous memory (measured, C = 16-32). So the pre-activations are
# first copied, once, into G contiguous fp32 blocks [G, B*H*W, C] (the copy also widens bf16;
# fp64 stays fp64 for the tests); every op after that is on contiguous memory, and a
# [B*H*W, C] result is already the channels_last layout of the [B, C, H, W] state. H leaves in
# the conv dtype (its consumers are convolutions and the dense head, which would cast it
# anyway); C stays fp32.


def _blocks(gates: int, gx: Tensor, gh: Tensor | None = None) -> Tensor:
    """gx (+ gh), [B, G*C, H, W] -> [G, B*H*W, C]: each gate one contiguous block, fp32+.

    The sum is taken in the conv dtype, on contiguous memory (as autocast would); the one
    strided pass is the widening copy (2x faster than widening first, measured).
    """
    rows = _rows(gx) if gh is None else _rows(gx) + _rows(gh)
    m, c = rows.shape[0], rows.shape[1] // gates
    out = torch.empty(gates, m, c, dtype=torch.promote_types(gx.dtype, torch.float32))
    out.copy_(rows.view(m, gates, c).transpose(0, 1))
    return out


def lstm_gates(gx: Tensor, gh: Tensor | None, c: Tensor | None) -> tuple[Tensor, Tensor]:
    """Eq. 3.6: I, J, F, O = gx + gh; C_t = F ⊙ C_t-1 + I ⊙ J; H_t = O ⊙ tanh(C_t)."""
    i, j, f, o = _blocks(4, gx, gh).unbind(0)
    c_new = torch.sigmoid(i) * torch.tanh(j)
    if c is not None:
        c_new = torch.sigmoid(f) * _rows(c) + c_new
    h = (torch.sigmoid(o) * torch.tanh(c_new)).to(gx.dtype)
    return _image(h, gx), _image(c_new, gx)


def gru_first(gx: Tensor) -> Tensor:
    """Eq. 3.7 with H_t-1 = 0: both hidden convs add 0, H = Z ⊙ tanh(W_x*X + b)."""
    z, _, n = _blocks(3, gx).unbind(0)
    return _image(torch.sigmoid(z) * torch.tanh(n), gx)


def gru_reset(gx_zr: Tensor, gh_zr: Tensor, h: Tensor) -> tuple[Tensor, Tensor]:
    """Eq. 3.7 gates: Z, R = s(W_x*X + W_h*H + b); returns Z and R ⊙ H_t-1 (the h2n input)."""
    z, r = torch.sigmoid(_blocks(2, gx_zr, gh_zr)).unbind(0)
    return _image(z, h), _image((r * _rows(h)).to(gx_zr.dtype), h)


def gru_blend(gx_n: Tensor, gh_n: Tensor, z: Tensor, h: Tensor) -> Tensor:
    """Eq. 3.7: H~ = tanh(W_x*X + W_h*(R ⊙ H_t-1) + b); H_t = (1 - Z) ⊙ H_t-1 + Z ⊙ H~."""
    n = torch.tanh(_blocks(1, gx_n, gh_n)[0])
    zr, hr = _rows(z), _rows(h)
    return _image(hr + zr * (n - hr), h)


class ConvLSTMCell(nn.Module):
    """Eq. 3.6: I, J, F, O gates; C_t = F ⊙ C_t-1 + I ⊙ J; H_t = O ⊙ tanh(C_t)."""

    gates = 4

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 4 * channels, KERNEL, stride, PAD, bias=True)
        self.h2h = nn.Conv2d(channels, 4 * channels, KERNEL, 1, PAD, bias=False)
        with torch.no_grad():
            # Forget-gate bias 1 (Jozefowicz et al. 2015): keeps memory early in training.
            self.x2h.bias[2 * channels : 3 * channels].fill_(1.0)

    def step(self, gx: Tensor, state: tuple[Tensor, Tensor] | None) -> tuple[Tensor, tuple]:
        """One step from precomputed input-path gates gx = W_x*X_t + b."""
        if fused.usable(gx):
            return _run_fused(self, gx, 1, state, keep_all=False)
        if state is None:  # H_0 = 0, C_0 = 0: the hidden conv would add exactly 0
            h, c = lstm_gates(gx, None, None)
        else:
            gh = cell_conv(self.h2h, state[0].to(gx.dtype))
            h, c = lstm_gates(gx, gh, state[1])
        return h, (h, c)

    def forward_sequence(
        self, x: Tensor, steps: int, state: tuple | None = None, keep_all: bool = True
    ) -> tuple[Tensor, tuple]:
        """x: [T*B, Cin, H, W] time-major -> hidden states [T*B, C, H', W'] and the last state.

        keep_all=False returns only the last step's H [B, C, H', W'] (saves a concatenation).
        """
        return _run_sequence(self, x, steps, state, keep_all)


class ConvGRUCell(nn.Module):
    """Eq. 3.7: Z, R gates; H~ = tanh(W_x*X + W_h*(R ⊙ H_t-1) + b); H = (1-Z) ⊙ H_t-1 + Z ⊙ H~."""

    gates = 3

    def __init__(self, in_channels: int, channels: int, stride: int = 2) -> None:
        super().__init__()
        self.in_channels, self.channels, self.stride = in_channels, channels, stride
        self.x2h = nn.Conv2d(in_channels, 3 * channels, KERNEL, stride, PAD, bias=True)
        self.h2zr = nn.Conv2d(channels, 2 * channels, KERNEL, 1, PAD, bias=False)
        self.h2n = nn.Conv2d(channels, channels, KERNEL, 1, PAD, bias=False)

    def cell(self, gx: Tensor, h: Tensor | None) -> Tensor:
        """Eq. 3.7 from input-path pre-activations gx = [W_xz*X+b_z, W_xr*X+b_r, W_x*X+b]."""
        c = self.channels
        if h is None:  # H_0 = 0: both hidden convs contribute 0, and H = Z ⊙ H~
            return gru_first(gx)
        z, rh = gru_reset(gx[:, : 2 * c], cell_conv(self.h2zr, h.to(gx.dtype)), h)
        return gru_blend(gx[:, 2 * c :], cell_conv(self.h2n, rh), z, h)

    def step(self, gx: Tensor, state: Tensor | None) -> tuple[Tensor, Tensor]:
        """One step (streaming): returns (H, H); H fp32 (the torch path) or in gx's dtype."""
        if fused.usable(gx):
            return _run_fused(self, gx, 1, state, keep_all=False)
        h = self.cell(gx, state)
        return h, h

    def forward_sequence(
        self, x: Tensor, steps: int, state: Tensor | None = None, keep_all: bool = True
    ) -> tuple[Tensor, Tensor | None]:
        return _run_sequence(self, x, steps, state, keep_all)


def _run_sequence(
    cell: ConvLSTMCell | ConvGRUCell, x: Tensor, steps: int, state: Any, keep_all: bool
) -> tuple[Tensor, Any]:
    """The fast recurrence: one batched input-path conv for all steps, then only W_h * H."""
    return run_gates(cell, cell_conv(cell.x2h, x), steps, state, keep_all)


def run_gates(
    cell: ConvLSTMCell | ConvGRUCell,
    gx_all: Tensor,
    steps: int,
    state: Any,
    keep_all: bool,
    sliding: bool = False,
) -> tuple[Tensor, Any]:
    """The recurrence from precomputed input-path gates gx_all = W_x * X + b, [T*B, G*C, H, W]
    time-major (what forward_sequence computes first; PAM.forward_windows shares them).

    sliding: gx_all is [B+T-1, ...] per frame instead, and window b's step t is frame b+t (the
    consecutive windows of one episode), so step t's gates are the contiguous rows t..t+B-1:
    no per-window copy. Inference only (no gradient flows through the shared rows).
    """
    gx: list[Tensor] | tuple[Tensor, ...]
    if sliding:
        assert not torch.is_grad_enabled(), "sliding windows are for inference"
        b = gx_all.shape[0] - steps + 1
        gx = [gx_all[t : t + b] for t in range(steps)]
    if fused.usable(gx_all):
        return _run_fused(cell, gx if sliding else gx_all, steps, state, keep_all)
    if not sliding:
        gx = gx_all.chunk(steps, dim=0)
    hs = []
    for t in range(steps):
        h, state = cell.step(gx[t], state)
        if keep_all:
            hs.append(h)
    return (torch.cat(hs, dim=0) if keep_all else h), state


def _run_fused(
    cell: ConvLSTMCell | ConvGRUCell,
    gx_all: Tensor | list[Tensor],
    steps: int,
    state: Any,
    keep_all: bool,
) -> tuple[Tensor, Any]:
    """_run_sequence with dpm/pam/gates.c doing the gates (same equations, see fused.py).

    gx_all: the time-major conv output, or (sliding windows, inference) one tensor per step."""
    if isinstance(gx_all, list):  # step t's gates are their own tensor: "step 0 of 1"
        grads, low, gx0 = None, gx_all[0].dtype, gx_all[0]

        def step(t: int) -> tuple[Tensor, int, int]:
            return gx_all[t], 0, 1
    else:
        grads, low = SequenceGrad(gx_all, steps), gx_all.dtype
        gx0 = gx_all[: gx_all.shape[0] // steps]  # step 0's gates (the hidden convs' shapes)

        def step(t: int) -> tuple[Tensor, int, int]:
            return gx_all, t, steps

    # H goes to the next conv / the dense head in the conv dtype (low): all steps in one buffer
    # where they are all read (the layer's output, or the hidden convs' weight gradient)
    keep = keep_all or torch.is_grad_enabled()
    out = StepOutputs(steps, gx0, cell.channels, low) if keep else None

    def slot(t: int) -> Slot | None:
        return None if out is None else (out, t)

    hs = []
    if isinstance(cell, ConvLSTMCell):
        h2h = _hidden_conv(cell.h2h, low, gx0, steps)
        for t in range(steps):
            gh = None if state is None else h2h(state[0].to(low))
            c = None if state is None else state[1]
            h, c = fused.lstm_step(*step(t), gh, c, grads, slot(t))
            state = (h, c)
            hs.append(h)
    else:
        h_low = None if state is None else state.to(low)
        h2zr, h2n = (_hidden_conv(conv, low, gx0, steps) for conv in (cell.h2zr, cell.h2n))
        # in training the steps' R ⊙ H_t-1 (h2n's inputs) go into one buffer too, for h2n's
        # one weight gradient to read as a view (hidden.HiddenPath)
        rhs = StepOutputs(steps, gx0, cell.channels, low) if torch.is_grad_enabled() else None
        for t in range(steps):
            if state is None:
                state, h_low = fused.gru_first(*step(t), grads, slot(t))
            else:
                gh_zr = h2zr(h_low)
                rh_slot = None if rhs is None else (rhs, t)
                z, rh = fused.gru_reset(*step(t), gh_zr, state, grads, rh_slot)
                gh_n = h2n(rh)
                state, h_low = fused.gru_blend(*step(t), gh_n, z, state, grads, slot(t))
            hs.append(h_low)
    if keep_all:
        assert out is not None  # keep_all implies the buffer
        return out.joined(hs), state
    return hs[-1], state


CELLS: dict[str, type[nn.Module]] = {"ConvLSTM": ConvLSTMCell, "ConvGRU": ConvGRUCell}
