"""Targets of each PAM sample: the DDM labels and the simulator's contact truth at t+1..t+k.

A sample (episode e, step t) predicts p_t+1..p_t+k (Eq. 3.5); its h-th target is step t+h of the
episode, for the DDM labels (labels/{scenario}/{split}.npz `label` [E,T]: step t's label is the
perturbation during t -> t+1) and for the contact truth (`contact` [E,T], same convention).
"""

from __future__ import annotations

import numpy as np

from dpm.errors import InputError


def window_targets(
    series: np.ndarray, episode: np.ndarray, t: np.ndarray, k: int, where: str
) -> np.ndarray:
    """series[e, t+1..t+k] for every sample, as uint8 [N, k]."""
    series = np.asarray(series)
    if series.ndim != 2:
        raise InputError(f"{where}: expected an [E, T] array, got shape {series.shape}")
    n_ep, steps = series.shape
    episode = np.asarray(episode, np.int64)
    t = np.asarray(t, np.int64)
    if episode.size and (episode.min() < 0 or episode.max() >= n_ep):
        raise InputError(f"{where}: sample episodes outside 0..{n_ep - 1}")
    if t.size and (t.min() < 0 or t.max() + k > steps - 1):
        raise InputError(f"{where}: sample steps need t+{k} <= {steps - 1} (T = {steps})")
    cols = t[:, None] + 1 + np.arange(k)[None, :]  # [N, k]: steps t+1..t+k
    return series[episode[:, None], cols].astype(np.uint8)


def recent_targets(series: np.ndarray, episode: np.ndarray, t: np.ndarray) -> np.ndarray:
    """series[e, t-1..t] for every sample, as uint8 [N, 2]: what happened just before the
    horizons (step t-1 is the last label whose s_t the model has seen). A step before the
    episode's start counts as 0 (nothing happened). Used by the onset-only scores and the
    persistence baseline (label[t+h] := label[t-1]) of dpm/render."""
    series = np.asarray(series)
    episode = np.asarray(episode, np.int64)
    t = np.asarray(t, np.int64)
    cols = t[:, None] + np.array([-1, 0])[None, :]  # [N, 2]: steps t-1, t
    vals = series[episode[:, None], np.maximum(cols, 0)].astype(np.uint8)
    vals[cols < 0] = 0
    return vals


def build_predictions(
    pred: dict[str, np.ndarray],
    data: dict[str, np.ndarray],
    labels: dict[str, np.ndarray],
    where: str,
) -> dict[str, np.ndarray]:
    """Attach the DDM-label and contact targets (t+1..t+k, and t-1..t) to the model's `prob`,
    `episode`, `t`."""
    prob = np.asarray(pred["prob"], np.float32)
    if prob.ndim != 2:
        raise InputError(f"{where}: model returned prob of shape {prob.shape}, expected [N, k]")
    if not np.all(np.isfinite(prob)):
        raise InputError(f"{where}: model returned NaN or infinite probabilities")
    episode = np.asarray(pred["episode"], np.int64)
    t = np.asarray(pred["t"], np.int64)
    k = prob.shape[1]
    return {
        "prob": prob,
        "label": window_targets(labels["label"], episode, t, k, where),
        "contact": window_targets(data["contact"], episode, t, k, where),
        "label_recent": recent_targets(labels["label"], episode, t),
        "contact_recent": recent_targets(data["contact"], episode, t),
        "episode": episode,
        "t": t,
    }
