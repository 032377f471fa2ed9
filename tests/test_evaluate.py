"""dpm evaluate: the targets of each sample are steps t+1..t+k, for labels and contact truth."""

from __future__ import annotations

import numpy as np
import pytest

from dpm.errors import InputError
from dpm.evaluate import build_predictions
from dpm.evaluate.targets import window_targets


def test_window_targets_are_the_next_k_steps() -> None:
    series = np.arange(2 * 10).reshape(2, 10) % 7 == 0  # [E=2, T=10], an irregular pattern
    episode = np.array([0, 1, 1])
    t = np.array([2, 3, 6])
    got = window_targets(series, episode, t, 3, "x")
    assert got.dtype == np.uint8 and got.shape == (3, 3)
    for n in range(3):
        assert got[n].tolist() == series[episode[n], t[n] + 1 : t[n] + 4].astype(int).tolist()


def test_window_targets_refuse_samples_past_the_episode() -> None:
    series = np.zeros((1, 10), bool)
    window_targets(series, np.array([0]), np.array([6]), 3, "x")  # t = T-1-k: the last valid
    with pytest.raises(InputError, match="t\\+3 <= 9"):
        window_targets(series, np.array([0]), np.array([7]), 3, "x")
    with pytest.raises(InputError, match="episodes outside"):
        window_targets(series, np.array([1]), np.array([0]), 3, "x")


def test_build_predictions_keeps_labels_and_contact_apart() -> None:
    n_ep, steps, k, j = 2, 12, 3, 2
    contact = np.zeros((n_ep, steps), bool)
    contact[0, 6] = contact[1, 9] = True
    label = np.roll(contact, 1, axis=1)  # labels one step after the contact
    ep, t = np.meshgrid(np.arange(n_ep), np.arange(j, steps - k), indexing="ij")
    pred = {"prob": np.full((ep.size, k), 0.5), "episode": ep.ravel(), "t": t.ravel()}
    out = build_predictions(pred, {"contact": contact}, {"label": label}, "x")
    assert out["prob"].dtype == np.float32
    assert set(out) == {"prob", "label", "contact", "episode", "t"}
    # sample (0, t=3) sees the contact at step 6 in its 3rd horizon, the label at 7 not at all
    i = int(np.flatnonzero((out["episode"] == 0) & (out["t"] == 3))[0])
    assert out["contact"][i].tolist() == [0, 0, 1] and out["label"][i].tolist() == [0, 0, 0]
    assert out["label"][i + 1].tolist() == [0, 0, 1]
    assert out["contact"].sum() == 3 * 2 and out["label"].sum() == 3 + 2  # label 10 in ep 1 is cut
    bad = dict(pred, prob=np.full((ep.size, k), np.nan))
    with pytest.raises(InputError, match="NaN"):
        build_predictions(bad, {"contact": contact}, {"label": label}, "x")
