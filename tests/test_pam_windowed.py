"""WindowedPAM: every step's risks are the windowed forward of training (`predict`), unlike the
carried stream past its first j+1 steps."""

from __future__ import annotations

import numpy as np
import pytest

from dpm.errors import InputError
from dpm.pam.data import future_actions
from dpm.pam.inference import StreamingPAM, predict
from dpm.pam.windowed import WindowedPAM
from tests.test_pam_plan import J, K, T, _inputs, _model


@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvGRU-SA-F"])
def test_every_step_equals_predict_on_its_window(tmp_path, name) -> None:
    model, header, data = _model(tmp_path, name, 3)
    window = predict(model, header, data)
    e = 1
    plans = future_actions(data["actions"][e], 3)
    fresh, carried = WindowedPAM(model, header), StreamingPAM(model, header)
    rng = np.random.default_rng(0)
    drift = 0.0
    for t in range(T - K):
        # two other candidates beside the arm's own plan, which is committed
        others = rng.normal(size=(3, 3, 7)).astype(np.float32)
        others[1] = plans[t]
        rows = fresh.candidates(data["states"][e, t], others, **_inputs(data, e, t))
        fresh.commit(1)
        one = carried.step(data["states"][e, t], plans[t], **_inputs(data, e, t))
        if t < J:
            np.testing.assert_allclose(rows[1], one, rtol=1e-5, atol=1e-6)  # both from reset
            continue
        row = int(np.flatnonzero((window["episode"] == e) & (window["t"] == t))[0])
        np.testing.assert_allclose(rows[1], window["prob"][row], rtol=1e-4, atol=1e-6)
        drift = max(drift, float(np.abs(one - window["prob"][row]).max()))
    assert drift > 1e-4  # the carried stream has left the training windows behind


def test_step_commits_and_candidates_must_be_committed(tmp_path) -> None:
    model, header, data = _model(tmp_path, "ConvGRU-SA-D", 3)
    fresh = WindowedPAM(model, header)
    state = data["states"][0, 0]
    fresh.step(state, data["actions"][0, 0], **_inputs(data, 0, 0))
    assert len(fresh.past) == 1 and fresh.past[0][1].shape == (1, 7)
    with pytest.raises(InputError, match="no pending candidates"):
        fresh.commit(0)
    fresh.candidates(state, np.zeros((2, 3, 7)), **_inputs(data, 0, 1))
    with pytest.raises(InputError, match="not committed"):
        fresh.candidates(state, np.zeros((2, 3, 7)), **_inputs(data, 0, 1))
    with pytest.raises(InputError, match="not one of"):
        fresh.commit(5)
