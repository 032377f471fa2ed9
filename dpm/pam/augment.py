"""Training-time augmentation of a batch's frames (beyond the thesis, which trained on raw frames).

`pam.augment` (absent or {}: none, and no random number is drawn, so a run without it is the
same bytes as before it existed):
- `shift: s`: each sample's window moved by (dy, dx) pixels drawn from [-s, s], the same for
  all its frames (a person standing elsewhere, a camera a little off); edges replicated.
- `brightness: b`: grayscale only, x -> clip(g x + o, 0, 1) on the [0, 1] scale with
  g ~ U(1 - b, 1 + b), o ~ U(-b/2, b/2) per sample (lighter or darker clothing and skin).
- `depth_noise: sigma`: depth only, Gaussian noise of std sigma on the [0, 1] scale (sigma x
  the camera's range in metres) per pixel and frame (a real depth sensor's noise).
Frames arrive standardised (data.scale_frames); the photometric changes are applied on the
[0, 1] scale through the stored mean and std, so standardisation stays what inference sees.
"""

from __future__ import annotations

from typing import Any

import numpy as np

KEYS = ("shift", "brightness", "depth_noise")


def channels(modality: str) -> dict[str, int]:
    """{'depth' | 'frame': channel index} of scale_frames' stacking (DF: depth, grayscale)."""
    keys = [k for k, m in (("depth", "D"), ("frame", "F")) if m in modality]
    return {k: i for i, k in enumerate(keys)}


def augment(
    frames: np.ndarray,
    params: dict[str, Any],
    modality: str,
    norm: dict[str, Any],
    rng: np.random.Generator,
) -> np.ndarray:
    """frames [B, L, c, R, R] (standardised float32) -> an augmented copy; `params` pam.augment."""
    if not params or modality == "none":
        return frames
    out = frames.copy()
    b = out.shape[0]
    chans = channels(modality)
    s = int(params.get("shift", 0))
    if s > 0:
        out = _shift(out, rng.integers(-s, s + 1, size=(b, 2)), s)
    bright = float(params.get("brightness", 0.0))
    if bright > 0 and "frame" in chans:
        gain = rng.uniform(1 - bright, 1 + bright, size=b).astype(np.float32)
        offset = rng.uniform(-bright / 2, bright / 2, size=b).astype(np.float32)
        _photometric(out, chans["frame"], norm, "frame", gain, offset)
    sigma = float(params.get("depth_noise", 0.0))
    if sigma > 0 and "depth" in chans:
        c = chans["depth"]
        noise = rng.normal(0.0, sigma, size=out[:, :, c].shape).astype(np.float32)
        ones = np.ones(b, np.float32)
        _photometric(out, c, norm, "depth", ones, np.zeros(b, np.float32), noise)
    return out


def _shift(frames: np.ndarray, offsets: np.ndarray, s: int) -> np.ndarray:
    """Each sample's frames moved by its (dy, dx): pad s pixels (edge values), crop R x R."""
    r = frames.shape[-1]
    padded = np.pad(frames, ((0, 0), (0, 0), (0, 0), (s, s), (s, s)), mode="edge")
    out = np.empty_like(frames)
    for i, (dy, dx) in enumerate(offsets):
        out[i] = padded[i, :, :, s - dy : s - dy + r, s - dx : s - dx + r]
    return out


def _photometric(
    frames: np.ndarray,
    c: int,
    norm: dict[str, Any],
    key: str,
    gain: np.ndarray,
    offset: np.ndarray,
    noise: np.ndarray | None = None,
) -> None:
    """In place on channel c: unit = x * std + mean, unit -> clip(gain unit + offset (+ noise)),
    standardised again."""
    mean, std = np.float32(norm[f"{key}_mean"]), np.float32(norm[f"{key}_std"])
    unit = frames[:, :, c] * std + mean
    unit = unit * gain[:, None, None, None] + offset[:, None, None, None]
    if noise is not None:
        unit = unit + noise
    frames[:, :, c] = (np.clip(unit, 0.0, 1.0) - mean) / std
