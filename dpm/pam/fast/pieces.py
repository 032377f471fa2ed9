"""The fast path's optional parts, each one switch, so that an ablation can turn one off at a time
(bench/ablation.py; the table is in docs/performance.md). All are on in every dpm run."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Pieces:
    hidden_weight_grad: bool = True  # hidden.HiddenPath: W_h's gradient once per sequence
    frames_gemm: bool = True  # frames.py: the frames' conv as patches + GEMM (else direct, fp32)
    frames_kernel: bool = True  # native/frames.c: that conv's bf16 forward from the frames
    small_map_grad: bool = True  # hidden.conv_weight_grad: small maps' weight gradient as a GEMM
    sliding_windows: bool = True  # inference: consecutive windows share the first layer's conv
    winograd_hidden: bool = True  # winograd.py: fp32 training's hidden convs as F(4x4, 5x5)
    packed_stream: bool = True  # stream.py: the stream's conv weights packed for oneDNN once


PIECES = Pieces()
