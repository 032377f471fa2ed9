"""The streaming copy of a model: one frame at a time, batch 1, on the CPU (inference.py's
StreamingPAM on the fast path).

The copy is prepared once for batch-1 steps: weights channels_last like the activations
(otherwise oneDNN copies every weight on every call) and, for a bf16 model, the conv and dense
weights cast to bf16 once (autocast would re-cast them on every call). The values are the ones
autocast uses, so the outputs do not change. The cell convs' weights are packed for oneDNN at
their first call (onednn.py): the same kernels and bits, without the per-call reorder.
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from dpm.pam.fast.onednn import PackedConv2d
from dpm.pam.fast.pieces import PIECES


def stream_copy(model: nn.Module, precision: str) -> nn.Module:
    """A frozen copy of a PAM laid out for batch-1 streaming; eval mode, on the CPU. Build a new
    one after changing the weights."""
    net = copy.deepcopy(model).cpu().eval().to(memory_format=torch.channels_last)
    if precision == "bf16":
        # exactly autocast's casts, done once; the SA encoder stays fp32 (autocast casts it)
        net.cells.to(torch.bfloat16)
        net.head.to(torch.bfloat16)
        if net.cells[0].x2h.in_channels <= 2:  # the frames' conv runs in fp32 (frames.py)
            net.cells[0].x2h.float()
    for param in net.parameters():
        param.requires_grad_(False)
    if not PIECES.packed_stream:
        return net
    for cell in net.cells:  # every cell conv but the frames' (frames.py)
        for name, conv in list(cell.named_children()):
            if isinstance(conv, nn.Conv2d) and conv.in_channels > 2 and PackedConv2d.usable(conv):
                setattr(cell, name, PackedConv2d.from_conv(conv))
    return net
