"""The Perceptual Anticipation Model (thesis §3.2, Eq. 3.5, Fig. 3.5).

p(p_t+1..p_t+k | X_t-j..X_t, s_t-j..s_t, a_t-j..a_t) (Eq. 3.5): a stack of stride-2 ConvLSTM /
ConvGRU layers (cells.py; Fig. 3.5: 64x64x1 -> 32x32x32 -> 16x16x64 -> 8x8x64 -> 4x4x128 at
thesis scale; widths from `pam.channels`, resolution from the data), the last layer's hidden state
at step t flattened, fused (concatenated) with the conditioning features, then dense layers and k
logits.

Conditioning `SA`: the window's standardised states and actions through their own recurrent
(GRU / LSTM) or dense encoder; `none`: vision only (the encoder does not exist, so states and
actions cannot reach the output). Modalities: D (depth), F (grayscale), DF (both, 2 channels).

Plan conditioning (`plan_steps` m, thesis ch. 5: predictions conditioned on the robot's control
policy, not only its next action): each step's SA input is [s_t, a_t, ..., a_t+m-1], 28 + 7m
values, Eq. 3.5 with a_t replaced by the plan. m = 1 is the thesis.

Visual normalisation (`visual_norm` batch, beyond the thesis): the cell stack's flattened
features standardised (BatchNorm1d, no affine: the dense head scales them) before the
concatenation. At initialisation they vary about 90 times less across samples than the SA
features (a static scene: only the arm's and the bar's pixels change, and each stacked cell
shrinks the variation further), so the head fits the states and actions first and training can
sit for many epochs on that plateau (docs/models.md). `none` is the thesis' fusion.

`SA-only` (cell and modality `none`): the baseline with no frames, the SA encoder and the dense
head alone, trained with the same loss (Eq. 3.8) and protocol: what the states and actions
predict without vision.

The cell stack runs one of two ways, the same function of the same weights: plain (each step of
each layer through the cell's `step`, the reference) or, where `implementation` is `fast` and it
can run, the CPU fast path in dpm/pam/fast/. The one branch is `PAM._fast`.
"""

from __future__ import annotations

import contextlib
import copy
import os
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from types import ModuleType
from typing import Any

import torch
from torch import Tensor, nn

from dpm.errors import InputError
from dpm.hardware import Choice
from dpm.pam.cells import CELLS

STATE_DIM, ACTION_DIM = 28, 7  # thesis §4: P = 28, Q = 7
MODALITY_CHANNELS = {"D": 1, "F": 1, "DF": 2, "none": 0}
SA_ONLY = "SA-only"  # the no-frames baseline's name (cell and modality `none`)
IMPLEMENTATIONS = ("fast", "plain")
VISUAL_NORMS = ("none", "batch")


def sa_dim(plan_steps: int) -> int:
    """Values per step the SA encoder reads: s_t and the plan's m actions (Eq. 3.5, ch. 5)."""
    return STATE_DIM + ACTION_DIM * plan_steps


def implementation(configured: str = "fast") -> str:
    """The switch: `pam.implementation`, overridden by DPM_IMPLEMENTATION (benchmarks, A/B)."""
    value = os.environ.get("DPM_IMPLEMENTATION") or configured
    if value not in IMPLEMENTATIONS:
        raise InputError(f"pam.implementation / DPM_IMPLEMENTATION: '{value}' is not fast or plain")
    return value


def parse_name(name: str) -> tuple[str, str, str]:
    """'ConvLSTM-SA-D' -> ('ConvLSTM', 'SA', 'D'); 'ConvGRU-F' -> ('ConvGRU', 'none', 'F');
    'SA-only' -> ('none', 'SA', 'none')."""
    if name == SA_ONLY:
        return "none", "SA", "none"
    parts = name.split("-")
    if len(parts) == 2:
        parts = [parts[0], "none", parts[1]]
    if (
        len(parts) != 3
        or parts[0] not in CELLS
        or parts[1] not in ("SA", "none")
        or parts[2] not in ("D", "F", "DF")
        or (len(name.split("-")) == 3 and parts[1] == "none")
    ):
        raise InputError(
            f"--name '{name}': expected <ConvLSTM|ConvGRU>[-SA]-<D|F|DF> or SA-only, "
            "e.g. ConvLSTM-SA-D"
        )
    return parts[0], parts[1], parts[2]


@dataclass
class PAMConfig:
    """Everything needed to rebuild the network (stored in the model file's header)."""

    cell: str  # ConvLSTM | ConvGRU | none (SA-only)
    conditioning: str  # SA | none
    modality: str  # D | F | DF | none (SA-only)
    resolution: int  # R = C of the frames
    window: int = 9  # j
    horizons: int = 10  # k
    channels: list[int] = field(default_factory=lambda: [32, 64, 64, 128])
    strides: list[int] | None = None  # default: 2 for every layer (Fig. 3.5)
    dense: list[int] = field(default_factory=lambda: [256])
    sa_encoder: str = "gru"  # gru | lstm | dense
    sa_hidden: int = 64
    plan_steps: int = 1  # m: the SA input's actions a_t..a_t+m-1 (ch. 5); 1 = the thesis
    visual_norm: str = "none"  # none (the thesis) | batch: the visual features standardised

    def __post_init__(self) -> None:
        if self.plan_steps < 1:
            raise InputError("config key 'pam.plan_steps': must be at least 1")
        if self.visual_norm not in VISUAL_NORMS:
            raise InputError(f"config key 'pam.visual_norm': '{self.visual_norm}': none or batch")
        if self.modality == "none":  # SA-only: no frames, so no cell stack
            if self.cell != "none" or self.conditioning != "SA":
                raise InputError("PAM without frames needs cell 'none' and conditioning SA")
            self.channels, self.strides = [], []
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
        d = asdict(self)
        # The thesis' m = 1 is left out, so its header (and the model file's bytes, which
        # reproductions and the workflow's hashes compare) is the one it was without the key.
        if self.plan_steps == 1:
            del d["plan_steps"]
        if self.visual_norm == "none":  # likewise
            del d["visual_norm"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PAMConfig:
        keys = cls.__dataclass_fields__.keys()
        return cls(**{k: d[k] for k in keys if k in d})


class SAEncoder(nn.Module):
    """States and actions (or plans) of the window, standardised -> a feature vector per step."""

    def __init__(self, kind: str, hidden: int, window: int, plan_steps: int) -> None:
        super().__init__()
        self.kind, self.hidden, self.steps = kind, hidden, window + 1
        self.dim = dim = sa_dim(plan_steps)
        if kind == "gru":
            self.rnn: nn.Module = nn.GRU(dim, hidden, batch_first=True)
        elif kind == "lstm":
            self.rnn = nn.LSTM(dim, hidden, batch_first=True)
        elif kind == "dense":
            self.rnn = nn.Sequential(nn.Linear(dim * self.steps, hidden), nn.ReLU())
        else:
            raise InputError(f"config key 'pam.sa_encoder': '{kind}' is not gru, lstm or dense")

    def forward(self, sa: Tensor, all_steps: bool = False, state: Any = None) -> tuple[Tensor, Any]:
        """sa: [B, T, 28 + 7m] -> ([B, H] last step, or [B, T, H] every step; recurrent state)."""
        if self.kind == "dense":
            if all_steps:
                raise InputError("pam.sa_encoder 'dense' cannot score every step (sequence mode)")
            return self.rnn(sa.reshape(sa.shape[0], -1)), None
        out, state = self.rnn(sa.to(self.rnn.weight_ih_l0.dtype), state)
        return (out if all_steps else out[:, -1]), state


class PAM(nn.Module):
    """Stacked ConvLSTM/ConvGRU (Fig. 3.5) + optional SA encoder + dense head -> k logits."""

    def __init__(self, cfg: PAMConfig, implementation: str = "fast") -> None:
        super().__init__()
        self.cfg = cfg
        self.implementation = implementation
        widths = [cfg.in_channels, *cfg.channels]
        self.cells = nn.ModuleList(
            CELLS[cfg.cell](widths[i], widths[i + 1], cfg.strides[i])  # type: ignore[index]
            for i in range(len(cfg.channels))
        )
        if (fast := self._fast()) is not None:
            fast.prepare(self.cells)
        feat = cfg.channels[-1] * cfg.feature_resolution**2 if cfg.channels else 0
        # `none` = vision only: no encoder, so no path from states/actions to the output exists.
        sa = cfg.conditioning == "SA"
        self.sa = (
            SAEncoder(cfg.sa_encoder, cfg.sa_hidden, cfg.window, cfg.plan_steps) if sa else None
        )
        # batch: running statistics at inference (eval mode), the batch's in training
        self.visual_norm = (
            nn.BatchNorm1d(feat, affine=False) if cfg.visual_norm == "batch" and feat else None
        )
        if self.sa is not None:
            feat += cfg.sa_hidden
        layers: list[nn.Module] = []
        for width in cfg.dense:
            layers += [nn.Linear(feat, width), nn.ReLU()]
            feat = width
        layers.append(nn.Linear(feat, cfg.horizons))
        self.head = nn.Sequential(*layers)

    def _fast(self, x: Tensor | None = None) -> ModuleType | None:
        """dpm.pam.fast when the switch says fast and it runs these cells (on x), else None."""
        if self.implementation != "fast" or not len(self.cells):  # SA-only: nothing to run
            return None
        from dpm.pam import fast  # behind the switch: a plain model never loads it

        probe = x if x is not None else next(self.cells.parameters()).new_empty(0)
        return fast if fast.usable(self.cells, probe) else None

    def runs_fast(self) -> bool:
        """Whether a forward of this model on its device takes the fast path."""
        return self._fast() is not None

    def numerics(self, precision: Choice) -> dict[str, Any]:
        """How a forward of this model computes (the model header and provenance record it: the
        two implementations and the two precisions round differently)."""
        fast = self._fast()
        return {
            "implementation": "plain" if fast is None else "fast",
            "native": None if fast is None else fast.native_key(),
            "device": next(self.head.parameters()).device.type,
            "precision": precision.precision,
            "precision_reason": precision.reason,
            "threads": torch.get_num_threads(),
        }

    def forward(self, frames: Tensor, sa: Tensor | None = None, all_steps: bool = False) -> Tensor:
        """frames [B, T, c, R, R] (scaled), sa [B, T, 28 + 7m] (standardised) -> logits.

        Window mode (all_steps=False): T = j+1 frames t-j..t, returns [B, k] for step t.
        Sequence mode: returns [B, T, k], step s's logits from frames 0..s (state carried).
        SA-only: the frames' channel axis is empty and only their leading shape is read.
        """
        if not len(self.cells):
            visual = frames.new_zeros(*frames.shape[: 2 if all_steps else 1], 0)
        elif (fast := self._fast(frames)) is not None:
            visual = fast.visual(self.cells, frames, all_steps)
        else:  # plain: each step of each layer through the cell's step (cells.py)
            states: list[Any] = [None] * len(self.cells)
            tops = []
            for t in range(frames.shape[1]):
                x = frames[:, t]
                for n, cell in enumerate(self.cells):
                    x, states[n] = cell.step(x, states[n])
                tops.append(x.reshape(x.shape[0], -1))
            visual = torch.stack(tops, dim=1) if all_steps else tops[-1]
        return self.fuse(visual, self._sa_features(sa, all_steps))

    def forward_windows(self, frames: Tensor, index: Tensor, sa: Tensor | None = None) -> Tensor:
        """Window mode over shared frames: frames [F, c, R, R] (scaled), index [B, T] long into
        them (window b's frames t-j..t), sa [B, T, 28 + 7m] -> logits [B, k], equal to
        forward(frames[index]).
        """
        if (fast := self._fast(frames)) is not None:  # shares the frames' conv between windows
            return self.fuse(fast.visual_windows(self.cells, frames, index), self._sa_features(sa))
        return self.forward(frames[index], sa)

    def stream_step(self, frame: Tensor, sa: Tensor | None, state: dict[str, Any]) -> Tensor:
        """One new frame [B, c, R, R] (+ sa [B, 28 + 7m]) -> logits [B, k]; `state` updated in
        place."""
        logits, pending = self.stream_candidates(frame, sa, state)
        state.update(pending)
        return logits

    def stream_candidates(
        self, frame: Tensor, sa: Tensor | None, state: dict[str, Any]
    ) -> tuple[Tensor, dict[str, Any]]:
        """One new frame [B, c, R, R] and C candidate inputs sa [C, 28 + 7m] (C = B, or any C
        for B = 1: candidate plans from one carried state) -> (logits [C, k], the C candidates'
        SA states). The frame's state in `state` advances; the SA state does not: `pick` one
        of the pending ones (what the arm does) and update `state` with it. A vision-only model
        reads only C from sa (None: C = B)."""
        visual = self._stream_visual(frame, state)
        if self.sa is None:
            logits = self.fuse(visual, None)
            return (logits if sa is None else logits.expand(sa.shape[0], -1).clone()), {}
        if sa is None:
            raise ValueError("SA model needs states and actions")
        sa_feat, pending = self._stream_sa(sa, state)
        return self.fuse(visual.expand(sa.shape[0], -1), sa_feat), pending

    def _stream_visual(self, frame: Tensor, state: dict[str, Any]) -> Tensor:
        """One new frame [B, c, R, R] -> the top layer's H flattened [B, F]; `state` updated."""
        if not len(self.cells):
            return frame.new_zeros(frame.shape[0], 0)
        if (fast := self._fast(frame)) is not None:
            return fast.stream_visual(self.cells, frame, state)
        x = frame
        for i, cell in enumerate(self.cells):
            x, state[f"cell{i}"] = cell.step(x, state.get(f"cell{i}"))
        return x.reshape(x.shape[0], -1)

    def _stream_sa(self, sa: Tensor, state: dict[str, Any]) -> tuple[Tensor, dict[str, Any]]:
        """sa [C, 28 + 7m] from the carried SA state (batch C, or 1: shared by the C) -> (the
        features [C, H], the C states after this step), `state` untouched."""
        assert self.sa is not None
        c = sa.shape[0]
        if self.sa.kind == "dense":  # a ring buffer of the last j+1 steps (zeros = the mean)
            buf = state.get("sa_buf")
            if buf is None:
                buf = sa.new_zeros(1, self.sa.steps, sa.shape[-1])
            buf = torch.cat([buf[:, 1:].expand(c, -1, -1), sa[:, None]], dim=1)
            return self.sa(buf)[0], {"sa_buf": buf}
        carried = state.get("sa")
        if carried is not None:  # [layers, 1 or C, H] (LSTM: a pair): one row per candidate
            carried = _rows(carried, c)
        feat, new = self.sa(sa[:, None], state=carried)
        return feat, {"sa": new}

    @staticmethod
    def pick(pending: dict[str, Any], c: int) -> dict[str, Any]:
        """Candidate c's state (batch 1) from stream_candidates' pending ones, to carry on."""
        out: dict[str, Any] = {}
        for key, value in pending.items():
            if key == "sa_buf":  # [C, j+1, 28 + 7m]
                out[key] = value[c : c + 1]
            else:  # nn.GRU: h [layers, C, H]; nn.LSTM: the pair (h, c)
                out[key] = _rows_of(value, slice(c, c + 1))
        return out

    def for_streaming(self, precision: str) -> PAM:
        """A frozen copy on the CPU for one frame at a time (the robot-side loop: one frame at 5
        Hz does not pay a GPU transfer); the fast path's copy is laid out and cast once for
        `precision` (what runs: dpm.hardware.for_inference chooses it)."""
        net = copy.deepcopy(self).cpu().eval().requires_grad_(False)
        fast = net._fast()
        return net if fast is None else fast.stream_copy(net, precision)

    def _sa_features(self, sa: Tensor | None, all_steps: bool = False) -> Tensor | None:
        if self.sa is None:
            return None
        if sa is None:
            raise ValueError("SA model needs states and actions")
        return self.sa(sa, all_steps=all_steps)[0]

    def fuse(self, visual: Tensor, sa_feat: Tensor | None) -> Tensor:
        """Fusion before the dense head: concatenation [visual features, SA features], the
        visual ones standardised first where `visual_norm` is batch (in fp32, either precision)."""
        if self.visual_norm is not None:
            flat = visual.float().reshape(-1, visual.shape[-1])  # sequence mode: [B * T, F]
            visual = self.visual_norm(flat).reshape(visual.shape).to(visual.dtype)
        x = visual if sa_feat is None else torch.cat([visual, sa_feat.to(visual.dtype)], dim=-1)
        return self.head(x).float()


def _rows(state: Tensor | tuple[Tensor, ...], c: int) -> Any:
    """A recurrent state [layers, 1 or C, H] (or an LSTM's pair) with C rows: a state of one
    row is shared by C candidates (contiguous: nn.GRU / nn.LSTM take no expanded state)."""
    if isinstance(state, tuple):
        return tuple(_rows(s, c) for s in state)
    return state.expand(-1, c, -1).contiguous() if state.shape[1] != c else state


def _rows_of(state: Tensor | tuple[Tensor, ...], rows: slice) -> Any:
    if isinstance(state, tuple):
        return tuple(s[:, rows] for s in state)
    return state[:, rows]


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
    """'bf16': autocast (convs and linears in bfloat16, gate arithmetic in fp32); 'fp32'. A
    request such as `auto` is resolved once by the stage (dpm.hardware) before it gets here."""
    if mode not in ("fp32", "bf16"):
        raise ValueError(f"precision {mode!r}: fp32 or bf16 (resolve 'auto' with dpm.hardware)")
    if mode == "bf16":
        with torch.autocast(device_type, dtype=torch.bfloat16):
            yield
    else:
        yield
