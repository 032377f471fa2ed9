"""The fast recurrence of one cell layer over a sequence (the equations: dpm/pam/cells.py).

The input sequence does not depend on the recurrence, so the input-path convolutions of every
time step are one batched conv, and only the hidden-path conv stays inside the time loop; the
first step's hidden conv is skipped (H_0 = 0). Tensors are time-major ([T*B, C, H, W] blocks, one
step a contiguous slice) in channels_last memory and whatever autocast dtype the caller chose.
Each step's gate arithmetic is one native kernel (fused.py, native/gates.c); the hidden convs'
weight gradient is taken once per sequence (hidden.py); the convs take the fastest of four forms
by shape (`cell_conv`).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dpm.pam.cells import KERNEL, PAD, ConvGRUCell, ConvLSTMCell
from dpm.pam.fast import fused
from dpm.pam.fast.buffers import SequenceGrad, Slot, StepOutputs
from dpm.pam.fast.frames import fp32_conv, patches_conv
from dpm.pam.fast.hidden import HiddenPath, SmallMapConv, small_map
from dpm.pam.fast.pieces import PIECES

Cell = ConvLSTMCell | ConvGRUCell

# Convs onto maps this small (the thesis' 4x4 top layer) that are this wide go through unfold +
# GEMM (measured per shape, bf16 fwd+bwd, batch 32: 128 -> 512 42 -> 21 ms, 128 -> 256 15 -> 13,
# but 128 -> 128 6 -> 12, so narrow ones stay direct).
# Batches only: one streamed frame (batch 1) is 16 GEMM rows, and there the direct conv wins
# (bf16 stream update 4.8 vs 10.5 ms, measured).
GEMM_MAX_PIXELS = 16
GEMM_MIN_IN, GEMM_MIN_OUT, GEMM_MIN_BATCH = 64, 256, 16


def _first_layer(conv: nn.Conv2d, x: Tensor, n: int, s: int, ho: int, wo: int) -> Tensor:
    """The 1-2 channel frames' conv (frames.py): patches + one GEMM, in fp32 even under
    autocast (bf16 frames and weights cost test MCC), the output in autocast's dtype. The GEMM
    forms give no gradient to the frames (training never needs one): where one is asked for
    (saliency), and in the ablation's control, it is torch's direct conv, in fp32 too."""
    dev = x.device.type
    if x.requires_grad or not PIECES.frames_gemm:
        with torch.autocast(dev, enabled=False):
            y = F.conv2d(x.float(), conv.weight.float(), conv.bias.float(), s, PAD)
        dtype = torch.get_autocast_dtype(dev) if torch.is_autocast_enabled(dev) else y.dtype
        return y.to(dtype).contiguous(memory_format=torch.channels_last)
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
        PIECES.tiny_map_gemm
        and pixels <= GEMM_MAX_PIXELS
        and conv.in_channels >= GEMM_MIN_IN
        and conv.out_channels >= GEMM_MIN_OUT
        and n >= GEMM_MIN_BATCH
    )


def _hidden_conv(conv: nn.Conv2d, dtype: torch.dtype, gx: Tensor) -> Any:
    """W_h * H for a sequence's steps (gx: one step's gates, for the shape): in training the
    direct convs take their weight gradient once for all steps (hidden.HiddenPath); otherwise
    cell_conv."""
    direct = not _gemm_shape(conv, gx.shape[0], gx.shape[-2] * gx.shape[-1])
    if torch.is_grad_enabled() and direct and PIECES.hidden_weight_grad:
        return HiddenPath(conv, dtype)
    return lambda h: cell_conv(conv, h)


def step(cell: Cell, x: Tensor, state: Any) -> tuple[Tensor, Any]:
    """One step of one layer (the stream): X_t [B, Cin, H, W] and the state -> (H_t, state)."""
    return run_gates(cell, cell_conv(cell.x2h, x), 1, state, keep_all=False)


def run_gates(
    cell: Cell,
    gx_all: Tensor,
    steps: int,
    state: Any,
    keep_all: bool,
    sliding: bool = False,
) -> tuple[Tensor, Any]:
    """The recurrence from precomputed input-path gates gx_all = W_x * X + b, [T*B, G*C, H, W]
    time-major; the native kernels do each step's gates (fused.py).

    sliding: gx_all is [B+T-1, ...] per frame instead, and window b's step t is frame b+t (the
    consecutive windows of one episode), so step t's gates are the contiguous rows t..t+B-1:
    no per-window copy. Inference only (no gradient flows through the shared rows).
    """
    if sliding:
        assert not torch.is_grad_enabled(), "sliding windows are for inference"
        b = gx_all.shape[0] - steps + 1
        per_step = [gx_all[t : t + b] for t in range(steps)]
        grads, low, gx0 = None, gx_all.dtype, per_step[0]

        def gates(t: int) -> tuple[Tensor, int, int]:  # step t's gates are their own tensor
            return per_step[t], 0, 1
    else:
        grads, low = SequenceGrad(gx_all, steps), gx_all.dtype
        gx0 = gx_all[: gx_all.shape[0] // steps]  # step 0's gates (the hidden convs' shapes)

        def gates(t: int) -> tuple[Tensor, int, int]:
            return gx_all, t, steps

    # H goes to the next conv / the dense head in the conv dtype (low): all steps in one buffer
    # where they are all read (the layer's output, or the hidden convs' weight gradient)
    keep = keep_all or torch.is_grad_enabled()
    out = StepOutputs(steps, gx0, cell.channels, low) if keep else None

    def slot(t: int) -> Slot | None:
        return None if out is None else (out, t)

    hs = []
    if isinstance(cell, ConvLSTMCell):
        h2h = _hidden_conv(cell.h2h, low, gx0)
        for t in range(steps):
            gh = None if state is None else h2h(state[0].to(low))
            c = None if state is None else state[1]
            h, c = fused.lstm_step(*gates(t), gh, c, grads, slot(t))
            state = (h, c)
            hs.append(h)
    else:
        h_low = None if state is None else state.to(low)
        h2zr, h2n = (_hidden_conv(conv, low, gx0) for conv in (cell.h2zr, cell.h2n))
        # in training the steps' R ⊙ H_t-1 (h2n's inputs) go into one buffer too, for h2n's
        # one weight gradient to read as a view (hidden.HiddenPath)
        rhs = StepOutputs(steps, gx0, cell.channels, low) if torch.is_grad_enabled() else None
        for t in range(steps):
            if state is None:
                state, h_low = fused.gru_first(*gates(t), grads, slot(t))
            else:
                gh_zr = h2zr(h_low)
                rh_slot = None if rhs is None else (rhs, t)
                z, rh = fused.gru_reset(*gates(t), gh_zr, state, grads, rh_slot)
                gh_n = h2n(rh)
                state, h_low = fused.gru_blend(*gates(t), gh_n, z, state, grads, slot(t))
            hs.append(h_low)
    if keep_all:
        assert out is not None  # keep_all implies the buffer
        return out.joined(hs), state
    return hs[-1], state
