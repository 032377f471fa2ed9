"""Counterfactual training samples: one window, several plans, each with its own outcome.

A branch file (`dpm avoid-branch`, dpm/avoid/branches.py) holds, for branch points b of varied
episodes, the window the PAM reads (frames of steps b-j .. b, per point) and, per candidate plan
tried there in the simulator, the states and actions of the window and the plan's k + 1 steps
(T = j + k + 2). Its DDM labels come from `dpm label` like any episode's. Each branch is one
sample at t = j: the point's frames, the branch's states and plans (data.plan_sa), the labels
of steps j+1 .. j+k; samples of the same point differ in the plan and the targets only, which
is what teaches a plan-conditioned PAM what a plan changes.

`Pooled` trains on episodes and branches together (window mode: a branch is a window).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dpm.errors import InputError
from dpm.io import check_shapes
from dpm.pam.data import Samples, plan_sa, scale_frames
from dpm.pam.model import ACTION_DIM, STATE_DIM


def branch_shapes(modality: str) -> dict[str, tuple[int | str, ...]]:
    shapes: dict[str, tuple[int | str, ...]] = {
        "states": ("N", "T", STATE_DIM),
        "actions": ("N", "T", ACTION_DIM),
        "point": ("N",),
        "window": (),
    }
    for key, mod in (("depth", "D"), ("frame", "F")):
        if mod in modality:
            shapes[key] = ("P", "J", "R", "R")
    return shapes


@dataclass
class BranchSamples:
    """Every branch of one branch file as a sample, gathered into float32 batches on demand."""

    data: dict[str, np.ndarray]
    labels: np.ndarray  # [N, T] bool
    modality: str
    window: int
    horizons: int
    norm: dict[str, Any]
    plan_steps: int = 1

    def __post_init__(self) -> None:
        check_shapes(self.data, branch_shapes(self.modality), "branches")
        n, t = self.data["states"].shape[:2]
        j, k = self.window, self.horizons
        if int(self.data["window"]) != j:
            raise InputError(f"branches: made for window {int(self.data['window'])}, model {j}")
        if t < j + k + 1:
            raise InputError(f"branches of {t} steps: need j + k + 1 = {j + k + 1} for targets")
        if self.plan_steps > t - j - 1:  # a plan past the branch's end would read zeros
            raise InputError(
                f"branches of {t - j - 1} steps after their point: plans of at most that many "
                f"actions, pam.plan_steps is {self.plan_steps}"
            )
        if self.labels.shape != (n, t):
            raise InputError(f"branch labels: shape {self.labels.shape}, expected ({n}, {t})")
        for key in ("depth", "frame"):
            if key in self.data and self.data[key].shape[1] != j + 1:
                raise InputError(f"branches: {key} windows of {self.data[key].shape[1]} frames")
        self.sa = plan_sa(self.data["states"], self.data["actions"], self.norm, self.plan_steps)

    def __len__(self) -> int:
        return int(self.data["states"].shape[0])

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples idx -> frames [B, j+1, c, R, R], sa [B, j+1, 28 + 7m], targets [B, k]."""
        j, k = self.window, self.horizons
        point = self.data["point"][idx]
        depth = self.data["depth"][point] if "D" in self.modality else None
        frame = self.data["frame"][point] if "F" in self.modality else None
        if self.modality == "none":
            frames = np.zeros((len(idx), j + 1, 0, 1, 1), np.float32)
        else:
            frames = scale_frames(depth, frame, self.modality, self.norm)
        sa = self.sa[idx, : j + 1]
        y = self.labels[idx, j + 1 : j + 1 + k].astype(np.float32)
        return frames, sa, y


@dataclass
class Pooled:
    """Episodes and branches as one training set: sample i < len(episodes) is the episodes'
    i, the rest the branches' (window mode only: Samples.batch and BranchSamples.batch)."""

    episodes: Samples
    branches: list[BranchSamples]

    def __post_init__(self) -> None:
        for b in self.branches:
            if b.plan_steps != self.episodes.plan_steps:
                raise InputError("branches and episodes with different plan_steps")
        self.offsets = np.cumsum([len(self.episodes), *(len(b) for b in self.branches)])

    @property
    def norm(self) -> dict[str, Any]:
        return self.episodes.norm

    @property
    def plan_steps(self) -> int:
        return self.episodes.plan_steps

    def __len__(self) -> int:
        return int(self.offsets[-1])

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples idx (in any order) -> the parts' batches, concatenated in idx's order."""
        idx = np.asarray(idx)
        part = np.searchsorted(self.offsets, idx, side="right")
        where, batches = [], []
        for p, source in enumerate([self.episodes, *self.branches]):
            mine = np.nonzero(part == p)[0]
            if len(mine):
                where.append(mine)
                batches.append(source.batch(idx[mine] - (self.offsets[p - 1] if p else 0)))
        back = np.argsort(np.concatenate(where))  # the parts' rows back into idx's order
        frames, sa, y = (np.concatenate([b[n] for b in batches])[back] for n in range(3))
        return frames, sa, y
