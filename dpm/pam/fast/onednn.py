"""oneDNN convolutions with the weight handed over once, in oneDNN's blocked layout.

torch's CPU conv re-derives oneDNN's blocked copy of the weight on every call. Where one weight
serves many calls (every conv of the streaming copy, stream.py), packing it once saves that
reorder on each. The ops are the ones torch's inductor uses for the same purpose
(`mkldnn._reorder_convolution_weight`, `mkldnn._convolution_pointwise`); the same oneDNN kernels
run, so the result is bit for bit torch's conv (tests/test_pam_fast.py). Without them (a torch
built without oneDNN) the stream keeps torch's conv.
"""

from __future__ import annotations

import functools

import torch
from torch import Tensor, nn

_OPS = torch.ops.mkldnn


@functools.cache
def available(dtype: torch.dtype) -> bool:
    """torch has the packed-weight ops, and oneDNN's convs in this dtype on this CPU."""
    if not (
        torch.backends.mkldnn.is_available()
        and hasattr(_OPS, "_convolution_pointwise")
        and hasattr(_OPS, "_reorder_convolution_weight")
    ):
        return False
    if dtype == torch.bfloat16:
        return bool(_OPS._is_mkldnn_bf16_supported())
    return dtype == torch.float32


def pack(weight: Tensor, padding: list[int], stride: list[int], input_size: list[int]) -> Tensor:
    """weight [O, C, K, K] in oneDNN's layout for inputs of input_size (a hint: other batch
    sizes still run, on the same kernel)."""
    with torch.no_grad():
        return _OPS._reorder_convolution_weight(
            weight.detach(), padding, stride, [1, 1], 1, input_size
        )


def conv(
    x: Tensor, packed: Tensor, bias: Tensor | None, padding: list[int], stride: list[int]
) -> Tensor:
    """F.conv2d(x, weight, bias, stride, padding) from the packed weight (no fused op)."""
    return _OPS._convolution_pointwise(x, packed, bias, padding, stride, [1, 1], 1, "none", [], "")


class PackedConv2d(nn.Conv2d):
    """A frozen nn.Conv2d (inference: the streaming copy) whose weight is packed at its first
    call; parameters and state_dict are the Conv2d's. Change the weight -> build a new one."""

    packed: Tensor | None = None

    @classmethod
    def from_conv(cls, conv: nn.Conv2d) -> PackedConv2d:
        """The same settings, sharing conv's parameters (no copy)."""
        new = cls(
            conv.in_channels,
            conv.out_channels,
            conv.kernel_size,  # type: ignore[arg-type]
            conv.stride,  # type: ignore[arg-type]
            conv.padding,  # type: ignore[arg-type]
            bias=conv.bias is not None,
            device="meta",
        )
        new.weight, new.bias = conv.weight, conv.bias
        return new

    def forward(self, x: Tensor) -> Tensor:
        if torch.is_grad_enabled() or x.dtype != self.weight.dtype:
            return super().forward(x)  # training, or autocast would cast: torch's path
        if self.packed is None:
            self.packed = pack(self.weight, list(self.padding), list(self.stride), list(x.shape))
        return conv(x, self.packed, self.bias, list(self.padding), list(self.stride))

    @staticmethod
    def usable(conv: nn.Conv2d) -> bool:
        return (
            available(conv.weight.dtype)
            and conv.weight.device.type == "cpu"
            and conv.groups == 1
            and conv.dilation == (1, 1)
            and conv.padding_mode == "zeros"
            and isinstance(conv.padding, tuple)
        )
