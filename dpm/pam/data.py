"""PAM samples over episodes (Eq. 3.5's inputs and targets), kept compact until batching.

A sample (e, t) exists for j <= t <= T-1-k: frames and states/actions t-j..t, targets
label[e, t+1..t+k]. Windows are never materialised: the arrays stay as loaded (depth float16 in
metres, grayscale uint8) and a batch gathers its windows by index, converting only that batch to
float32. Scaling: depth (d - near) / (far - near) clipped to [0, 1] (the camera's range),
grayscale / 255; states and actions standardised with the training split's statistics, which
the model file stores (header `normalisation`) so inference applies the same.

Plan conditioning (`plan_steps` m > 1, thesis ch. 5): step t's input is [s_t, a_t..a_t+m-1],
the plan being the episode's own next actions (in varied-policy episodes, the maneuvers it had
planned); past the episode's end the arm holds still (zero actions). Every plan action is
standardised with the actions' statistics, so `normalisation` keeps its 35 values.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dpm.errors import InputError
from dpm.io import check_shapes
from dpm.pam.model import ACTION_DIM, STATE_DIM

STD_FLOOR = 1e-3  # dims that barely move (e.g. a quaternion component) are not blown up


def episode_shapes(modality: str) -> dict[str, tuple[int | str, ...]]:
    shapes: dict[str, tuple[int | str, ...]] = {
        "states": ("E", "T", STATE_DIM),
        "actions": ("E", "T", ACTION_DIM),
    }
    if "D" in modality:
        shapes["depth"] = ("E", "T", "R", "R")
    if "F" in modality:
        shapes["frame"] = ("E", "T", "R", "R")
    return shapes


def normalisation(data: dict[str, np.ndarray]) -> dict[str, Any]:
    """Standardisation statistics of states and actions, and the depth range, from train data."""
    sa = np.concatenate([data["states"], data["actions"]], axis=-1).reshape(
        -1, STATE_DIM + ACTION_DIM
    )
    sa = sa.astype(np.float64)
    norm: dict[str, Any] = {
        "sa_mean": sa.mean(axis=0).astype(np.float32).tolist(),
        "sa_std": np.maximum(sa.std(axis=0), STD_FLOOR).astype(np.float32).tolist(),
        "depth_near": float(data["camera_near"]) if "camera_near" in data else 0.0,
        "depth_far": float(data["camera_far"]) if "camera_far" in data else 1.0,
    }
    # Per-channel mean/std of the scaled frames (centred inputs train faster: measured on the
    # synthetic set, the loss plateau shrank), from every 7th step to stay cheap.
    for key in ("depth", "frame"):
        if key in data:
            raw = data[key][:, ::7]
            mod = "D" if key == "depth" else "F"
            x = scale_frames(raw if mod == "D" else None, raw if mod == "F" else None, mod, norm)
            norm[f"{key}_mean"] = float(x.astype(np.float64).mean())
            norm[f"{key}_std"] = float(max(x.astype(np.float64).std(), STD_FLOOR))
    return norm


def scale_frames(
    depth: np.ndarray | None, frame: np.ndarray | None, modality: str, norm: dict[str, Any]
) -> np.ndarray:
    """[..., R, R] raw -> [..., c, R, R] float32 in [0, 1] (c = 2 for DF: depth, grayscale;
    modality `none`, SA-only: c = 0 and R = 1, the model reads no pixel)."""
    if modality == "none":
        raw = depth if depth is not None else frame
        lead = () if raw is None else np.shape(raw)[:-2]
        return np.zeros((*lead, 0, 1, 1), np.float32)
    chans = []
    if "D" in modality:
        assert depth is not None
        near, far = norm["depth_near"], norm["depth_far"]
        d = np.clip((depth.astype(np.float32) - near) / max(far - near, 1e-6), 0.0, 1.0)
        chans.append(_standardise(d, norm, "depth"))
    if "F" in modality:
        assert frame is not None
        chans.append(_standardise(frame.astype(np.float32) / np.float32(255.0), norm, "frame"))
    return np.stack(chans, axis=-3)


def _standardise(x: np.ndarray, norm: dict[str, Any], key: str) -> np.ndarray:
    mean, std = norm.get(f"{key}_mean"), norm.get(f"{key}_std")
    if mean is None:  # statistics not computed yet (normalisation() itself)
        return x
    return (x - np.float32(mean)) / np.float32(std)


def scale_sa(states: np.ndarray, actions: np.ndarray, norm: dict[str, Any]) -> np.ndarray:
    sa = np.concatenate([states, actions], axis=-1).astype(np.float32)
    mean = np.asarray(norm["sa_mean"], np.float32)
    std = np.asarray(norm["sa_std"], np.float32)
    return (sa - mean) / std


def plan_sa(
    states: np.ndarray, actions: np.ndarray, norm: dict[str, Any], plan_steps: int
) -> np.ndarray:
    """Episodes' states [..., T, 28] and actions [..., T, 7] -> [..., T, 28 + 7m] float32: step
    t's s_t and plan a_t..a_t+m-1 (zeros past the end), standardised (Eq. 3.5; ch. 5)."""
    if plan_steps == 1:  # the thesis' [s_t, a_t]: scale_sa, its bytes unchanged
        return scale_sa(states, actions, norm)
    return scale_plan(states, future_actions(actions, plan_steps), norm)


def future_actions(actions: np.ndarray, plan_steps: int) -> np.ndarray:
    """[..., T, 7] -> [..., T, m, 7]: at step t, a_t..a_t+m-1; zero (hold still) past the end."""
    steps = actions.shape[-2]
    padded = np.concatenate(
        [actions, np.zeros((*actions.shape[:-2], plan_steps - 1, ACTION_DIM), actions.dtype)],
        axis=-2,
    )
    index = np.arange(steps)[:, None] + np.arange(plan_steps)[None, :]  # [T, m]
    return padded[..., index, :]


def scale_plan(states: np.ndarray, plans: np.ndarray, norm: dict[str, Any]) -> np.ndarray:
    """States [..., 28] and plans [..., m, 7] -> standardised [..., 28 + 7m] float32: the
    actions' statistics (the last 7 of sa_mean / sa_std) for every step of the plan."""
    mean = np.asarray(norm["sa_mean"], np.float32)
    std = np.asarray(norm["sa_std"], np.float32)
    s = (states.astype(np.float32) - mean[:STATE_DIM]) / std[:STATE_DIM]
    a = (plans.astype(np.float32) - mean[STATE_DIM:]) / std[STATE_DIM:]
    return np.concatenate([s, a.reshape(*a.shape[:-2], -1)], axis=-1)


@dataclass
class Samples:
    """Every (episode, t) sample of one split, gathered into float32 batches on demand."""

    data: dict[str, np.ndarray]
    labels: np.ndarray | None  # [E, T] bool, or None (prediction without targets)
    modality: str
    window: int
    horizons: int
    norm: dict[str, Any]
    plan_steps: int = 1  # m: the SA input's actions per step (plan_sa)

    def __post_init__(self) -> None:
        check_shapes(self.data, episode_shapes(self.modality), "episodes")
        if self.plan_steps < 1:
            raise InputError(f"plan_steps {self.plan_steps}: a plan has at least one action")
        e, t = self.data["states"].shape[:2]
        if self.labels is not None and self.labels.shape != (e, t):
            raise InputError(f"labels: shape {self.labels.shape}, expected ({e}, {t})")
        if t - self.horizons <= self.window:
            raise InputError(
                f"episodes of {t} steps have no sample for window {self.window} and "
                f"{self.horizons} horizons (need T > j + k)"
            )
        ts = np.arange(self.window, t - self.horizons, dtype=np.int32)
        self.episode = np.repeat(np.arange(e, dtype=np.int32), len(ts))
        self.t = np.tile(ts, e)
        # standardised states/plans are small ([E, T, 28 + 7m] float32): computed once
        self.sa = plan_sa(self.data["states"], self.data["actions"], self.norm, self.plan_steps)

    def __len__(self) -> int:
        return len(self.t)

    @property
    def episodes(self) -> int:
        return self.data["states"].shape[0]

    @property
    def steps(self) -> int:
        return self.data["states"].shape[1]

    def _frames(self, e: np.ndarray, ts: np.ndarray) -> np.ndarray:
        if self.modality == "none":  # SA-only: [..., 0, 1, 1], nothing to gather
            return np.zeros((*np.broadcast_shapes(np.shape(e), np.shape(ts)), 0, 1, 1), np.float32)
        depth = self.data["depth"][e, ts] if "D" in self.modality else None
        frame = self.data["frame"][e, ts] if "F" in self.modality else None
        return scale_frames(depth, frame, self.modality, self.norm)

    def _window(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Samples idx -> (episode [B, 1], steps t-j..t [B, j+1]) of their windows."""
        return self.episode[idx][:, None], self.t[idx][:, None] + np.arange(-self.window, 1)

    def batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Samples idx -> frames [B, j+1, c, R, R], sa [B, j+1, 28 + 7m], targets [B, k]."""
        e, ts = self._window(idx)
        frames = self._frames(e, ts)
        sa = self.sa[e, ts]
        y = None
        if self.labels is not None:
            ty = self.t[idx][:, None] + np.arange(1, self.horizons + 1)[None, :]
            y = self.labels[e, ty].astype(np.float32)
        return frames, sa, y

    def window_batch(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples idx -> (the distinct frames they use [F, c, R, R], index [B, j+1] into them,
        sa [B, j+1, 28 + 7m]): batch()'s windows without repeating shared frames."""
        e, ts = self._window(idx)
        keys, index = np.unique(e * self.steps + ts, return_inverse=True)
        frames = self._frames(keys // self.steps, keys % self.steps)
        return frames, index.reshape(ts.shape), self.sa[e, ts]

    # --- sequence mode: chunks of consecutive steps, every step t >= start+j scored
    def chunks(self, length: int) -> np.ndarray:
        """[(episode, start, first scored t)] of chunks of `length` steps overlapping by j, so
        that every valid t is scored exactly once, each after at least j frames of warm-up."""
        if length <= self.window:
            raise InputError("config key 'pam.sequence_length': must exceed pam.window")
        length = min(length, self.steps)
        last_start = self.steps - length
        rows = []
        for s in range(0, last_start + 1, length - self.window):
            rows.append((s, s + self.window))
        end = rows[-1][0] + length  # first t not yet scored
        if end < self.steps - self.horizons:
            rows.append((last_start, end))  # the tail chunk overlaps more; its t scored once
        return np.array([(e, s, f) for e in range(self.episodes) for s, f in rows], np.int32)

    def chunk_batch(
        self, chunks: np.ndarray, length: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """-> frames [B, L, c, R, R], sa [B, L, 28 + 7m], targets [B, L, k], mask [B, L]."""
        length = min(length, self.steps)
        e = chunks[:, 0][:, None]
        ts = chunks[:, 1][:, None] + np.arange(length)[None, :]
        frames, sa = self._frames(e, ts), self.sa[e, ts]
        ty = np.minimum(ts[..., None] + np.arange(1, self.horizons + 1), self.steps - 1)
        assert self.labels is not None
        y = self.labels[e[..., None], ty].astype(np.float32)
        mask = (ts >= chunks[:, 2][:, None]) & (ts <= self.steps - 1 - self.horizons)
        return frames, sa, y, mask
