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
from dpm.pam.fast import fused, winograd
from dpm.pam.fast.buffers import SequenceGrad, Slot, StepOutputs
from dpm.pam.fast.frames import fp32_conv, patches_conv
from dpm.pam.fast.hidden import HiddenPath, SmallMapConv, small_map
from dpm.pam.fast.pieces import PIECES

Cell = ConvLSTMCell | ConvGRUCell


def _first_layer(conv: nn.Conv2d, x: Tensor, n: int, s: int, ho: int, wo: int) -> Tensor:
    """The 1-2 channel frames' conv (frames.py): patches + one GEMM, in fp32 even under
    autocast (bf16 frames and weights cost test MCC), the output in autocast's dtype. The GEMM
    forms give no gradient to the frames (training never needs one): where one is asked for
    (saliency), and in the ablation's control, it is torch's direct conv, in fp32 too."""
    dev = x.device.type
    if x.requires_grad or not PIECES.frames_gemm:
        wide = torch.promote_types(x.dtype, torch.float32)  # fp32, or the tests' fp64
        with torch.autocast(dev, enabled=False):
            y = F.conv2d(x.to(wide), conv.weight.to(wide), conv.bias.to(wide), s, PAD)
        dtype = torch.get_autocast_dtype(dev) if torch.is_autocast_enabled(dev) else wide
        return y.to(dtype).contiguous(memory_format=torch.channels_last)
    if torch.is_autocast_enabled(dev):
        y = fp32_conv(conv, x, s, ho, wo, torch.get_autocast_dtype(dev))
    else:
        y = patches_conv(conv, x, s, ho, wo)
    return y.view(n, ho, wo, -1).permute(0, 3, 1, 2)  # NHWC memory = channels_last


def cell_conv(conv: nn.Conv2d, x: Tensor) -> Tensor:
    """Any of the cells' 5x5 "same" convs (input or hidden path) -> channels_last output.

    Three forms, the same weights and result up to float rounding, chosen by shape:
    - 1-2 input channels (the first layer: depth / grayscale): patches + one GEMM, under
      autocast with fp32's accuracy (frames.py).
    - in training, a conv onto <= 16 pixels with >= 96 outputs: the direct conv whose weight
      gradient is one GEMM (hidden.SmallMapConv).
    - otherwise the direct conv.
    """
    n, s = x.shape[0], conv.stride[0]
    ho = (x.shape[-2] + 2 * PAD - KERNEL) // s + 1
    wo = (x.shape[-1] + 2 * PAD - KERNEL) // s + 1
    if conv.in_channels <= 2:
        return _first_layer(conv, x, n, s, ho, wo)
    if torch.is_grad_enabled() and small_map(ho * wo, conv.out_channels) and conv.bias is not None:
        return _small_map_conv(conv, x, s)
    return conv(x)


def _small_map_conv(conv: nn.Conv2d, x: Tensor, s: int) -> Tensor:
    """conv(x) whose weight gradient is one GEMM (hidden.SmallMapConv), in autocast's dtype."""
    dev = x.device.type
    dtype = torch.get_autocast_dtype(dev) if torch.is_autocast_enabled(dev) else x.dtype
    w, b = conv.weight.to(dtype), conv.bias.to(dtype)
    return SmallMapConv.apply(x.to(dtype), w, b, s)


def _hidden_conv(conv: nn.Conv2d, dtype: torch.dtype, like: Tensor) -> Any:
    """W_h * H for a sequence's steps (H shaped like `like`): in fp32 training as Winograd
    F(4x4, 5x5) GEMMs (winograd.WinogradPath), else with the weight gradient taken once for
    all steps (hidden.HiddenPath); otherwise cell_conv."""
    if torch.is_grad_enabled() and PIECES.winograd_hidden and winograd.usable(like, conv.weight):
        return winograd.WinogradPath(conv)
    if torch.is_grad_enabled() and PIECES.hidden_weight_grad:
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
