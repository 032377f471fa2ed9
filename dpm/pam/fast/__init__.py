"""The PAM's CPU fast path: the model of dpm/pam/model.py and the equations of dpm/pam/cells.py,
computed faster. The plain model is the reference; tests/test_pam_fast.py holds the two together
(outputs and every gradient, every grid configuration).

The model runs these functions in place of its plain loop where the switch says `fast`
(`pam.implementation`, or DPM_IMPLEMENTATION), the input is on the CPU, the native kernels are
built (`available()`), and the registry knows every cell of the model (`supports()`); anywhere
else it runs plain. What makes it fast, layer by layer (recurrence.py):
- one batched input-path conv for all time steps, time-major, channels_last memory;
- each step's gate arithmetic in one native kernel, per-step gradients written into one buffer
  (fused.py, buffers.py, native/gates.c);
- the hidden convs' weight gradient once per sequence (hidden.py); on an AVX2 machine, fp32
  training's hidden convs as Winograd F(4x4, 5x5) GEMMs instead (winograd.py);
- the frames' conv as patches + GEMM in fp32 under bf16 autocast (frames.py, native/frames.c);
- in inference, consecutive windows share the first layer's conv; the stream runs a bf16,
  oneDNN-packed copy (stream.py, onednn.py).
Each optional part has a switch in pieces.py for the ablation in docs/performance.md.
"""

from __future__ import annotations

from typing import Any

import torch
from torch import Tensor, nn

from dpm.pam.fast import kernels
from dpm.pam.fast.pieces import PIECES
from dpm.pam.fast.recurrence import cell_conv, run_gates, step
from dpm.pam.fast.registry import supports
from dpm.pam.fast.stream import stream_copy

__all__ = ["available", "usable", "supports", "visual", "visual_windows", "stream_visual"]
__all__ += ["stream_copy", "prepare", "native_key"]


def available() -> bool:
    """The native kernels are built and loaded on this machine."""
    return kernels.library() is not None


def native_key() -> str | None:
    """The native library's build key (provenance), or None."""
    return kernels.key()


def usable(cells: nn.ModuleList, x: Tensor) -> bool:
    """Whether the fast path runs these cells on this input (never an empty stack: SA-only)."""
    return (
        len(cells) > 0
        and x.device.type == "cpu"
        and x.dtype in (torch.float32, torch.bfloat16)
        and available()
        and all(supports(cell) for cell in cells)
    )


def prepare(cells: nn.ModuleList) -> None:
    """Conv weights in the activations' channels_last layout: with NCHW weights oneDNN re-lays
    every weight out on every call, forward and backward. Saved files stay contiguous (io.py)."""
    cells.to(memory_format=torch.channels_last)


def visual(cells: nn.ModuleList, frames: Tensor, all_steps: bool) -> Tensor:
    """frames [B, T, c, R, R] -> the top layer's H flattened: [B, F] at step T-1, or [B, T, F]."""
    b, steps = frames.shape[:2]
    x = frames.transpose(0, 1).reshape(steps * b, *frames.shape[2:])
    x = x.contiguous(memory_format=torch.channels_last)
    return _stack(cells, cell_conv(cells[0].x2h, x), b, steps, all_steps)


def visual_windows(cells: nn.ModuleList, frames: Tensor, index: Tensor) -> Tensor:
    """Window features over shared frames [F, c, R, R], index [B, T] into them -> [B, F].

    Consecutive windows share j of their j+1 frames, so the first layer's input-path conv runs
    once per frame, not per window, and its output rows are gathered per window. When the
    windows are consecutive ones of one episode (index[b, t] = index[0, 0] + b + t, what
    inference batches are) and no gradient is needed, they are not even gathered: step t reads
    the rows of frames t..t+B-1 in place (run_gates' `sliding`).
    """
    b, steps = index.shape
    if not PIECES.sliding_windows:
        return visual(cells, frames[index], all_steps=False)
    x = frames.contiguous(memory_format=torch.channels_last)
    first = cell_conv(cells[0].x2h, x)  # [F, G*C, H, W], channels_last
    i0 = int(index[0, 0])
    ramp = torch.arange(b)[:, None] + torch.arange(steps)[None, :]
    if not torch.is_grad_enabled() and torch.equal(index, i0 + ramp.to(index.device)):
        return _stack(cells, first[i0 : i0 + b + steps - 1], b, steps, False, sliding=True)
    rows = first.permute(0, 2, 3, 1)  # [F, H, W, G*C], contiguous
    gx_all = rows[index.t().reshape(-1)].permute(0, 3, 1, 2)  # time-major, channels_last
    return _stack(cells, gx_all, b, steps, all_steps=False)


def stream_visual(cells: nn.ModuleList, frame: Tensor, state: dict[str, Any]) -> Tensor:
    """One new frame [B, c, R, R] -> the top layer's H flattened [B, F]; `state` updated."""
    x = frame.contiguous(memory_format=torch.channels_last)
    for i, cell in enumerate(cells):
        x, state[f"cell{i}"] = step(cell, x, state.get(f"cell{i}"))
    return x.reshape(x.shape[0], -1)


def _stack(
    cells: nn.ModuleList,
    gx_first: Tensor,
    b: int,
    steps: int,
    all_steps: bool,
    sliding: bool = False,
) -> Tensor:
    """The cell stack from the first layer's input-path gates -> flattened top-layer H."""
    x: Tensor | None = None
    for n, cell in enumerate(cells):
        gx = gx_first if x is None else cell_conv(cell.x2h, x)
        keep = all_steps or n < len(cells) - 1  # window mode needs only the top's last H
        x, _ = run_gates(cell, gx, steps, None, keep, sliding=sliding and n == 0)
    assert x is not None
    visual = x.reshape(x.shape[0], -1)  # logical (C, H, W) order, whatever the memory layout
    if all_steps:
        visual = visual.reshape(steps, b, -1).transpose(0, 1)
    return visual
