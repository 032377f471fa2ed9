"""The Perceptual Anticipation Model (thesis §3.2, Eq. 3.5, Fig. 3.5).

p(p_t+1..p_t+k | X_t-j..X_t, s_t-j..s_t, a_t-j..a_t) (Eq. 3.5): a stack of stride-2 ConvLSTM /
ConvGRU layers (Fig. 3.5: 64x64x1 -> 32x32x32 -> 16x16x64 -> 8x8x64 -> 4x4x128 at thesis scale;
widths from `pam.channels`, resolution from the data), the last layer's hidden state at step t
flattened, fused (concatenated) with the conditioning features, then dense layers and k logits.

Conditioning `SA`: the window's standardised states and actions through their own recurrent
(GRU / LSTM) or dense encoder; `none`: vision only (the encoder does not exist, so states and
actions cannot reach the output). Modalities: D (depth), F (grayscale), DF (both, 2 channels).

The fast path lives here (batched input-path convs, channels_last, bf16 autocast chosen by the
caller through `precision`); the plain fp32 one-step-at-a-time reference with the same parameters
is dpm/pam/reference.py.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import torch
from torch import Tensor, nn

from dpm.errors import InputError
from dpm.pam.cells import CELLS, cell_conv, run_gates

STATE_DIM, ACTION_DIM = 28, 7  # thesis §4: P = 28, Q = 7
MODALITY_CHANNELS = {"D": 1, "F": 1, "DF": 2}


def parse_name(name: str) -> tuple[str, str, str]:
    """'ConvLSTM-SA-D' -> ('ConvLSTM', 'SA', 'D'); 'ConvGRU-F' -> ('ConvGRU', 'none', 'F')."""
    parts = name.split("-")
    if len(parts) == 2:
        parts = [parts[0], "none", parts[1]]
    if (
        len(parts) != 3
        or parts[0] not in CELLS
        or parts[1] not in ("SA", "none")
        or parts[2] not in MODALITY_CHANNELS
        or (len(name.split("-")) == 3 and parts[1] == "none")
    ):
        raise InputError(
            f"--name '{name}': expected <ConvLSTM|ConvGRU>[-SA]-<D|F|DF>, e.g. ConvLSTM-SA-D"
        )
    return parts[0], parts[1], parts[2]


@dataclass
class PAMConfig:
    """Everything needed to rebuild the network (stored in the model file's header)."""

    cell: str  # ConvLSTM | ConvGRU
    conditioning: str  # SA | none
    modality: str  # D | F | DF
    resolution: int  # R = C of the frames
    window: int = 9  # j
    horizons: int = 10  # k
    channels: list[int] = field(default_factory=lambda: [32, 64, 64, 128])
    strides: list[int] | None = None  # default: 2 for every layer (Fig. 3.5)
    dense: list[int] = field(default_factory=lambda: [256])
    sa_encoder: str = "gru"  # gru | lstm | dense
    sa_hidden: int = 64

    def __post_init__(self) -> None:
        if self.strides is None:
            self.strides = [2] * len(self.channels)
        if len(self.strides) != len(self.channels):
            raise InputError("config key 'pam.strides': needs one entry per pam.channels layer")

    @property
    def in_channels(self) -> int:
        return MODALITY_CHANNELS[self.modality]

    @property
    def feature_resolution(self) -> int:
        r = self.resolution
        for s in self.strides or []:
            r = (r + 2 * 2 - 5) // s + 1  # 5x5 kernel, padding 2
        return r

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PAMConfig:
        keys = cls.__dataclass_fields__.keys()
        return cls(**{k: d[k] for k in keys if k in d})


class SAEncoder(nn.Module):
    """States and actions of the window (already standardised) -> a feature vector per step."""

    def __init__(self, kind: str, hidden: int, window: int) -> None:
        super().__init__()
        self.kind, self.hidden, self.steps = kind, hidden, window + 1
        dim = STATE_DIM + ACTION_DIM
        if kind == "gru":
            self.rnn: nn.Module = nn.GRU(dim, hidden, batch_first=True)
        elif kind == "lstm":
            self.rnn = nn.LSTM(dim, hidden, batch_first=True)
        elif kind == "dense":
            self.rnn = nn.Sequential(nn.Linear(dim * self.steps, hidden), nn.ReLU())
        else:
            raise InputError(f"config key 'pam.sa_encoder': '{kind}' is not gru, lstm or dense")

    def forward(self, sa: Tensor, all_steps: bool = False, state: Any = None) -> tuple[Tensor, Any]:
        """sa: [B, T, 35] -> ([B, H] last step, or [B, T, H] every step; recurrent state)."""
        if self.kind == "dense":
            if all_steps:
                raise InputError("pam.sa_encoder 'dense' cannot score every step (sequence mode)")
            return self.rnn(sa.reshape(sa.shape[0], -1)), None
        out, state = self.rnn(sa.float(), state)
        return (out if all_steps else out[:, -1]), state


class PAM(nn.Module):
    """Stacked ConvLSTM/ConvGRU (Fig. 3.5) + optional SA encoder + dense head -> k logits."""

    def __init__(self, cfg: PAMConfig) -> None:
        super().__init__()
        self.cfg = cfg
        cell_cls = CELLS[cfg.cell]
        widths = [cfg.in_channels, *cfg.channels]
        self.cells = nn.ModuleList(
            cell_cls(widths[i], widths[i + 1], cfg.strides[i])  # type: ignore[index]
            for i in range(len(cfg.channels))
        )
        # Conv weights in the activations' channels_last layout: with NCHW weights oneDNN
        # re-laid every weight out on every call, forward and backward (66 weight copies a
        # quick-profile step, 3 % of it). Saved files stay contiguous (dpm/io.py).
        self.cells.to(memory_format=torch.channels_last)
        feat = cfg.channels[-1] * cfg.feature_resolution**2
        # `none` = vision only: no encoder, so no path from states/actions to the output exists.
        sa = cfg.conditioning == "SA"
        self.sa = SAEncoder(cfg.sa_encoder, cfg.sa_hidden, cfg.window) if sa else None
        if self.sa is not None:
            feat += cfg.sa_hidden
        layers: list[nn.Module] = []
        for width in cfg.dense:
            layers += [nn.Linear(feat, width), nn.ReLU()]
            feat = width
        layers.append(nn.Linear(feat, cfg.horizons))
        self.head = nn.Sequential(*layers)

    def fuse(self, visual: Tensor, sa_feat: Tensor | None) -> Tensor:
        """Fusion before the dense head: concatenation [visual features, SA features]."""
        x = visual if sa_feat is None else torch.cat([visual, sa_feat.to(visual.dtype)], dim=-1)
        return self.head(x).float()

    def forward(self, frames: Tensor, sa: Tensor | None = None, all_steps: bool = False) -> Tensor:
        """frames [B, T, c, R, R] (scaled), sa [B, T, 35] (standardised) -> logits.

        Window mode (all_steps=False): T = j+1 frames t-j..t, returns [B, k] for step t.
        Sequence mode: returns [B, T, k], step s's logits from frames 0..s (state carried).
        """
        b, steps = frames.shape[:2]
        x = frames.transpose(0, 1).reshape(steps * b, *frames.shape[2:])
        x = x.contiguous(memory_format=torch.channels_last)
        return self._stack(cell_conv(self.cells[0].x2h, x), b, steps, sa, all_steps)

    def forward_windows(self, frames: Tensor, index: Tensor, sa: Tensor | None = None) -> Tensor:
        """Window mode over shared frames: frames [F, c, R, R] (scaled), index [B, T] long into
        them (window b's frames t-j..t), sa [B, T, 35] -> logits [B, k], == forward(frames[index]).

        Consecutive windows share j of their j+1 frames, so the first layer's input-path conv
        (a third of an inference batch's time, profiled) runs once per frame, not per window,
        and its output rows are gathered per window. When the windows are consecutive ones of
        one episode (index[b, t] = index[0, 0] + b + t, what inference batches are) and no
        gradient is needed, they are not even gathered: step t reads the rows of frames
        t..t+B-1 in place (`run_gates(sliding=True)`; the gather was 16 % of an inference
        batch, profiled).
        """
        b, steps = index.shape
        x = frames.contiguous(memory_format=torch.channels_last)
        first = cell_conv(self.cells[0].x2h, x)  # [F, G*C, H, W], channels_last
        i0 = int(index[0, 0])
        ramp = torch.arange(b)[:, None] + torch.arange(steps)[None, :]
        if not torch.is_grad_enabled() and torch.equal(index, i0 + ramp.to(index.device)):
            return self._stack(first[i0 : i0 + b + steps - 1], b, steps, sa, False, sliding=True)
        rows = first.permute(0, 2, 3, 1)  # [F, H, W, G*C], contiguous
        gx_all = rows[index.t().reshape(-1)].permute(0, 3, 1, 2)  # time-major, channels_last
        return self._stack(gx_all, b, steps, sa, all_steps=False)

    def _stack(
        self,
        gx_first: Tensor,
        b: int,
        steps: int,
        sa: Tensor | None,
        all_steps: bool,
        sliding: bool = False,
    ) -> Tensor:
        """The cell stack from the first layer's input-path gates, then fusion and head."""
        x: Tensor | None = None
        for n, cell in enumerate(self.cells):
            gx = gx_first if x is None else cell_conv(cell.x2h, x)
            # window mode needs only the last step's H of the top layer
            keep = all_steps or n < len(self.cells) - 1
            x, _ = run_gates(cell, gx, steps, None, keep, sliding=sliding and n == 0)
        assert x is not None
        visual = x.reshape(x.shape[0], -1)  # logical (C, H, W) order, whatever the memory layout
        if all_steps:
            visual = visual.reshape(steps, b, -1).transpose(0, 1)
        sa_feat = None
        if self.sa is not None:
            if sa is None:
                raise ValueError("SA model needs states and actions")
            sa_feat, _ = self.sa(sa, all_steps=all_steps)
        return self.fuse(visual, sa_feat)

    def stream_step(self, frame: Tensor, sa: Tensor | None, state: dict[str, Any]) -> Tensor:
        """One new frame [B, c, R, R] (+ sa [B, 35]) -> logits [B, k]; `state` updated in place."""
        x = frame.contiguous(memory_format=torch.channels_last)
        for i, cell in enumerate(self.cells):
            x, state[f"cell{i}"] = cell.step(cell_conv(cell.x2h, x), state.get(f"cell{i}"))
        visual = x.reshape(x.shape[0], -1)
        sa_feat = None
        if self.sa is not None:
            if self.sa.kind == "dense":  # a ring buffer of the last j+1 steps (zeros = the mean)
                buf = state.get("sa_buf")
                if buf is None:
                    buf = sa.new_zeros(sa.shape[0], self.sa.steps, sa.shape[-1])
                buf = torch.cat([buf[:, 1:], sa[:, None]], dim=1)
                state["sa_buf"] = buf
                sa_feat, _ = self.sa(buf)
            else:
                sa_feat, state["sa"] = self.sa(sa[:, None], state=state.get("sa"))
        return self.fuse(visual, sa_feat)


def device() -> torch.device:
    """CUDA when torch sees a GPU (a cluster job with the `gpu` resource), else the CPU.

    DPM_DEVICE=cpu forces the CPU. A GPU run is deterministic from run to run (deterministic
    algorithms, fixed cuBLAS workspace) but not byte-identical to a CPU run.
    """
    if os.environ.get("DPM_DEVICE", "auto") != "cpu" and torch.cuda.is_available():
        os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        return torch.device("cuda")
    return torch.device("cpu")


@contextlib.contextmanager
def precision(mode: str, device_type: str = "cpu") -> Iterator[None]:
    """'bf16': autocast (convs and linears in bfloat16, gate arithmetic in fp32); 'fp32'."""
    if mode == "bf16":
        with torch.autocast(device_type, dtype=torch.bfloat16):
            yield
    else:
        yield
