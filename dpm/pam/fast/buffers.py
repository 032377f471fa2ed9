"""Per-sequence buffers of the fused recurrence, and the row layout the native kernels read.

A channels_last [N, K, H, W] tensor is, in memory, a row-major [N*H*W, K] matrix ("rows"): the
layout of every conv output and of everything the kernels (native/gates.c, called by
fused.py) read and write. The buffers hold one tensor for all steps of a sequence where
the steps would otherwise be separate tensors that autograd or the next conv concatenates:
SequenceGrad for the gradients of the batched input-path conv (and of the GRU's hidden convs),
StepOutputs for the steps' H. Consecutive steps are consecutive rows, so a whole sequence is a
view (hidden.HiddenPath's one weight gradient reads it so).
"""

from __future__ import annotations

import torch
from torch import Tensor


def rows(t: Tensor) -> Tensor:
    """[N, K, H, W] -> its [N*H*W, K] rows (a view when t is channels_last, else a copy)."""
    n, k, h, w = t.shape
    r = t.permute(0, 2, 3, 1)
    if not r.is_contiguous():
        r = r.contiguous()
    return r.view(n * h * w, k)


def empty_image(b: int, h: int, w: int, channels: int, dtype: torch.dtype) -> Tensor:
    """An uninitialised channels_last [b, channels, h, w] tensor."""
    return torch.empty(b, h, w, channels, dtype=dtype).permute(0, 3, 1, 2)


def dense(t: Tensor) -> Tensor:
    """t laid out as gates.c reads it (rows of K: a channels_last [N, K, H, W] or a contiguous
    [M, K]); a copy only when it is not (a gradient autograd hands over in another layout)."""
    if t.dim() == 4:
        cl = torch.channels_last
        return t if t.is_contiguous(memory_format=cl) else t.contiguous(memory_format=cl)
    return t if t.is_contiguous() else t.contiguous()


def image(rows: Tensor, like: Tensor) -> Tensor:
    """[B*H*W, K] rows -> the channels_last [B, K, H, W] tensor over the same memory."""
    b, _, h, w = like.shape
    return rows.view(b, h, w, rows.shape[1]).permute(0, 3, 1, 2)


class SequenceGrad:
    """One [T*M, G*C] gradient buffer for the batched input-path conv of a whole sequence.

    Every step's backward writes its gate gradients into its own rows; the first step's
    backward runs last (every later step depends on it) and hands the whole buffer to the conv,
    so autograd never concatenates per-step gradients.
    """

    def __init__(self, gx_all: Tensor, steps: int) -> None:
        n, k, h, w = gx_all.shape
        self.shape, self.steps, self.dtype = (n, k, h, w), steps, gx_all.dtype
        self.m = n // steps * h * w
        self.buf: Tensor | None = None
        self.written: set[int] = set()
        self.extras: dict[str, Tensor] = {}
        # the GRU blend's gradient of H_t-1 by step, for the reset of the same step to add
        self.blend_dh: dict[int, Tensor] = {}

    def rows(self, t: int) -> Tensor:
        """Step t's rows [M, G*C] of the buffer, for the caller to fill."""
        if self.buf is None:
            n, k, h, w = self.shape
            self.buf = torch.empty(n * h * w, k, dtype=self.dtype)
        self.written.add(t)
        return self.buf[t * self.m : (t + 1) * self.m]

    def extra(self, name: str, t: int, cols: int) -> Tensor:
        """Step t's rows [M, cols] of another per-sequence gradient buffer (the GRU's hidden
        conv outputs): consecutive steps' rows are consecutive, so the hidden convs' one
        weight gradient (hidden.HiddenPath) reads all steps without a concatenation."""
        if name not in self.extras:
            self.extras[name] = torch.empty(self.steps * self.m, cols, dtype=self.dtype)
        return self.extras[name][t * self.m : (t + 1) * self.m]

    def image(self) -> Tensor:
        """The whole buffer as the conv output's gradient; rows no step wrote are zero."""
        assert self.buf is not None
        for t in set(range(self.steps)) - self.written:
            self.buf[t * self.m : (t + 1) * self.m].zero_()
        n, k, h, w = self.shape
        return self.buf.view(n, h, w, k).permute(0, 3, 1, 2)


class StepOutputs:
    """The H_t (in the conv dtype) of every step of a sequence in one time-major channels_last
    buffer [T*B, C, H, W], written by the kernels in place of per-step tensors: the next layer's
    batched input-path conv and the hidden convs' one weight gradient (hidden.HiddenPath) read
    consecutive steps as one view, so nothing is concatenated (torch.cat of the steps' H was
    ~2 % of a quick training step, profiled)."""

    def __init__(self, steps: int, gx0: Tensor, channels: int, dtype: torch.dtype) -> None:
        b, _, h, w = gx0.shape
        self.b = b
        self.buf = empty_image(steps * b, h, w, channels, dtype)

    def step(self, t: int) -> Tensor:
        """Step t's H [B, C, H, W]: a view of the buffer, for a kernel to write."""
        return self.buf[t * self.b : (t + 1) * self.b]

    def joined(self, hs: list[Tensor]) -> Tensor:
        """The whole buffer as the sequence's output; in training the gradient of the output
        reaches each step's H as its block of rows (hs: the steps' H as the kernels returned
        them, the graph's nodes)."""
        if torch.is_grad_enabled() and any(h.requires_grad for h in hs):
            return _Joined.apply(self, *hs)
        return self.buf


Slot = tuple[StepOutputs, int]  # (the buffer, the step whose H a kernel writes)


class _Joined(torch.autograd.Function):
    @staticmethod
    def forward(ctx, out: StepOutputs, *hs: Tensor) -> Tensor:  # type: ignore[override]
        ctx.steps = len(hs)
        return out.buf.view_as(out.buf)  # the steps' H are already in place

    @staticmethod
    def backward(ctx, d: Tensor) -> tuple:  # type: ignore[override]
        return (None, *d.chunk(ctx.steps))
