"""Training-time augmentation (dpm/pam/augment.py): what each transform changes, what it leaves,
and that a run without `pam.augment` is the run it was before."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dpm.pam.augment import augment, channels
from dpm.pam.data import Samples, normalisation
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings, train


def _batch(modality: str = "DF", b: int = 6) -> tuple[np.ndarray, dict]:
    data, labels = synthetic_episodes(2, 40, 16, seed=0)
    norm = normalisation(data)
    samples = Samples(data, labels, modality, 4, 3, norm)
    frames, _, _ = samples.batch(np.arange(b) * 5)
    return frames, norm


def _unit(frames: np.ndarray, norm: dict, key: str, c: int) -> np.ndarray:
    return frames[:, :, c] * norm[f"{key}_std"] + norm[f"{key}_mean"]


def test_no_augmentation_returns_the_batch_and_draws_nothing() -> None:
    frames, norm = _batch()
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    assert augment(frames, {}, "DF", norm, rng) is frames
    assert rng.bit_generator.state == before


def test_shift_moves_every_frame_of_a_window_by_the_same_offset() -> None:
    frames, norm = _batch()
    out = augment(frames, {"shift": 3}, "DF", norm, np.random.default_rng(0))
    offsets = np.random.default_rng(0).integers(-3, 4, size=(len(frames), 2))
    assert (offsets != 0).any()
    for i, (dy, dx) in enumerate(offsets):
        # away from the replicated edges the shifted image is the original, moved by (dy, dx)
        inner = out[i, :, :, 3:-3, 3:-3]
        src = frames[i, :, :, 3 - dy : 13 - dy, 3 - dx : 13 - dx]
        np.testing.assert_array_equal(inner, src)


def test_brightness_changes_grayscale_only_and_stays_in_range() -> None:
    frames, norm = _batch()
    c = channels("DF")
    out = augment(frames, {"brightness": 0.4}, "DF", norm, np.random.default_rng(1))
    np.testing.assert_array_equal(out[:, :, c["depth"]], frames[:, :, c["depth"]])
    unit = _unit(out, norm, "frame", c["frame"])
    assert unit.min() >= -1e-5 and unit.max() <= 1 + 1e-5
    ratio = unit.std(axis=(1, 2, 3)) / _unit(frames, norm, "frame", c["frame"]).std(axis=(1, 2, 3))
    assert ratio.std() > 0.01  # per-sample gains, not one global one


def test_depth_noise_changes_depth_only_with_its_std() -> None:
    frames, norm = _batch()
    c = channels("DF")
    out = augment(frames, {"depth_noise": 0.02}, "DF", norm, np.random.default_rng(2))
    np.testing.assert_array_equal(out[:, :, c["frame"]], frames[:, :, c["frame"]])
    diff = _unit(out, norm, "depth", 0) - _unit(frames, norm, "depth", 0)
    inside = (_unit(frames, norm, "depth", 0) > 0.05) & (_unit(frames, norm, "depth", 0) < 0.95)
    assert diff[inside].std() == pytest.approx(0.02, rel=0.1)


PARAMS = {
    "window": 4,
    "horizons": 3,
    "pos_weight": 3,
    "channels": [4],
    "epochs": 2,
    "batch_size": 8,
    "lr": 3e-3,
    "dense": [8],
    "sa_hidden": 4,
    "patience": 2,
    "mode": "window",
}


def _train(params: dict) -> dict[str, torch.Tensor]:
    torch.set_num_threads(1)
    d, lab = synthetic_episodes(2, 30, 8, seed=0)
    dv, lv = synthetic_episodes(1, 30, 8, seed=1)
    norm = normalisation(d)
    tr, va = Samples(d, lab, "DF", 4, 3, norm), Samples(dv, lv, "DF", 4, 3, norm)
    cfg = model_config(settings(params), "ConvGRU", "SA", "DF", 8)
    model, _ = train(params, cfg, tr, va, seed=0)
    return model.state_dict()


def test_augmentation_reaches_the_training_batches() -> None:
    """With pam.augment set the trained weights change (the batches were augmented); that a run
    without it draws nothing is test_no_augmentation_returns_the_batch_and_draws_nothing."""
    plain = _train(PARAMS)
    shifted = _train({**PARAMS, "augment": {"shift": 1, "brightness": 0.2}})
    assert any(not torch.equal(v, shifted[k]) for k, v in plain.items())
