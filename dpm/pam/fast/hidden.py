"""The hidden-path convolutions W_h * H_t-1 of one sequence, with one weight gradient.

In a recurrence the same W_h serves every step, so autograd would compute its gradient once per
step, each a small convolution backward of one batch, and sum them; on the CPU the weight half
of those calls was two thirds of the hidden convs' backward. Here each step's backward computes
only the gradient to H_t-1, which the recurrence needs at once, and keeps (H_t-1, dL/d(W_h *
H_t-1)); after the last step's backward, one convolution backward over all the pairs gives the
weight gradient (Eq. 3.6/3.7 share W_h over t), summed in fp32 inside one call.

Also the small maps' weight gradient as patches + one GEMM (`conv_weight_grad`), which the
strided input-path convs onto those maps use too (`SmallMapConv`).
"""

from __future__ import annotations

from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from dpm.pam.fast.pieces import PIECES


class HiddenPath:
    """W_h * H for the steps of one sequence; the weight gradient is taken once, at the end."""

    def __init__(self, conv: nn.Conv2d, dtype: torch.dtype) -> None:
        assert conv.bias is None and conv.stride == (1, 1), "hidden convs: no bias, stride 1"
        self.weight = conv.weight.to(dtype)  # under autocast: the cast autocast would make
        self.padding = conv.padding
        self.calls = 0  # forward calls that record a graph
        self.pairs: list[tuple[Tensor, Tensor]] = []  # (H_t-1, dL/d output) from backwards

    def __call__(self, h: Tensor) -> Tensor:
        if torch.is_grad_enabled() and (h.requires_grad or self.weight.requires_grad):
            return _HiddenConv.apply(h, self.weight, self)
        return self.conv(h)

    def conv(self, h: Tensor) -> Tensor:
        return F.conv2d(h, self.weight, padding=self.padding)

    def input_grad(self, dy: Tensor, h: Tensor) -> Tensor:
        """dL/dH_t-1 of one step from dL/d(W_h * H_t-1)."""
        return _conv_backward(dy, h, self.weight, 1, self.padding[0], "input")

    def weight_grad(self) -> Tensor:
        """sum over the steps of dL/dW_h: one weight gradient over all the pairs."""
        pairs = self.pairs[::-1]  # backward ran from the last step: now in step order
        self.pairs = []
        h, dy = (_joined([p[i] for p in pairs]) for i in (0, 1))
        return conv_weight_grad(dy, h, self.weight, 1, self.padding[0])


def _conv_backward(dy: Tensor, x: Tensor, w: Tensor, s: int, pad: int, grad: str) -> Tensor:
    """One of a 5x5 conv's gradients by oneDNN: grad "input" (dL/dx) or "weight" (dL/dW)."""
    mask = [grad == "input", grad == "weight", False]
    out = torch.ops.aten.convolution_backward(
        dy, x, w, None, [s, s], [pad, pad], [1, 1], False, [0, 0], 1, mask
    )
    return out[0] if grad == "input" else out[1]


def _joined(blocks: list[Tensor]) -> Tensor:
    """torch.cat(blocks), or without a copy the view over them when they are consecutive
    blocks of one buffer (the ConvLSTM's gate gradients: buffers.SequenceGrad's rows)."""
    first, size = blocks[0], blocks[0].numel() * blocks[0].element_size()
    consecutive = all(
        b.shape == first.shape
        and b.stride() == first.stride()
        and b.untyped_storage().data_ptr() == first.untyped_storage().data_ptr()
        and b.data_ptr() == first.data_ptr() + i * size
        for i, b in enumerate(blocks)
    )
    dense = first.is_contiguous(memory_format=torch.channels_last) or first.is_contiguous()
    if consecutive and dense:
        shape = (len(blocks) * first.shape[0], *first.shape[1:])
        return first.as_strided(shape, first.stride(), first.storage_offset())
    return torch.cat(blocks)


def conv_weight_grad(dy: Tensor, x: Tensor, weight: Tensor, stride: int, pad: int) -> Tensor:
    """dL/dW of a "same" KxK conv; onto maps of <= SMALL_MAP pixels as patches + one GEMM.

    Why: oneDNN's weight gradient onto a 4x4 map runs at a third of its forward's rate, while
    there the patch matrix is small ([N*16, K*K*C]) and one GEMM over it about twice as fast.
    Larger maps stay with oneDNN (the patch matrix grows with the map and the GEMM loses), and
    so do narrow outputs (the patches cost the same, the GEMM has less to amortise them).
    """
    n, c, _, _ = x.shape
    ho, wo = dy.shape[-2:]
    if not small_map(ho * wo, weight.shape[0]):
        return _conv_backward(dy, x, weight, stride, pad, "weight")
    k = weight.shape[-1]
    xp = F.pad(x, (pad, pad, pad, pad)).contiguous(memory_format=torch.channels_last)
    hp, wp = xp.shape[-2:]
    # patches[n, y, x, ky, kx, c] = xp[n, c, s*y + ky, s*x + kx], as rows of channels_last xp
    patches = xp.as_strided(
        (n, ho, wo, k, k, c), (hp * wp * c, stride * wp * c, stride * c, wp * c, c, 1)
    ).reshape(n * ho * wo, k * k * c)
    rows = dy.permute(0, 2, 3, 1).reshape(n * ho * wo, -1)
    return (rows.t() @ patches).view(-1, k, k, c).permute(0, 3, 1, 2)


SMALL_MAP = 16  # pixels of the output map (the quick profile's top layer, 4x4)
SMALL_MAP_MIN_OUT = 96  # output channels


def small_map(pixels: int, out_channels: int) -> bool:
    """Whether conv_weight_grad takes the GEMM form for this output map and width."""
    return PIECES.small_map_grad and pixels <= SMALL_MAP and out_channels >= SMALL_MAP_MIN_OUT


class SmallMapConv(torch.autograd.Function):
    """A strided input-path conv onto a small map with conv_weight_grad's GEMM gradient."""

    @staticmethod
    def forward(ctx: Any, x: Tensor, weight: Tensor, bias: Tensor, stride: int) -> Tensor:
        ctx.save_for_backward(x, weight)
        ctx.stride = stride
        return F.conv2d(x, weight, bias, stride, weight.shape[-1] // 2)

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[Tensor | None, Tensor, Tensor, None]:
        x, weight = ctx.saved_tensors
        s, pad = ctx.stride, weight.shape[-1] // 2
        dx = None
        if ctx.needs_input_grad[0]:
            dx = _conv_backward(dy, x, weight, s, pad, "input")
        dw = conv_weight_grad(dy, x, weight, s, pad)
        return dx, dw, dy.sum((0, 2, 3)), None


class _HiddenConv(torch.autograd.Function):
    @staticmethod
    def forward(ctx: Any, h: Tensor, weight: Tensor, path: HiddenPath) -> Tensor:
        ctx.save_for_backward(h, weight)
        ctx.path = path
        path.calls += 1
        return path.conv(h)

    @staticmethod
    def backward(ctx: Any, dy: Tensor) -> tuple[Tensor | None, Tensor | None, None]:
        h, weight = ctx.saved_tensors
        path: HiddenPath = ctx.path
        dh = None
        if ctx.needs_input_grad[0]:
            dh = path.input_grad(dy, h)
        dw = None
        if ctx.needs_input_grad[1]:
            path.pairs.append((h, dy))
            if len(path.pairs) == path.calls:  # the last step's backward: all pairs are in
                dw = path.weight_grad()
        return dh, dw, None
