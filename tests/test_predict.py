"""`dpm predict` and the checks of the Python API on recordings of one's own (no labels)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from dpm.cli import main as cli_main
from dpm.errors import InputError
from dpm.hardware import choose
from dpm.io import load_npz, save_npz, save_safetensors
from dpm.pam.data import normalisation
from dpm.pam.inference import StreamingPAM, check_data, load_model, predict
from dpm.pam.model import PAM, PAMConfig, parse_name
from dpm.pam.stage import header_for
from dpm.pam.synthetic import synthetic_episodes

R = 16


def _model(tmp_path, name: str = "ConvGRU-SA-F") -> str:
    cell, cond, mod = parse_name(name)
    cfg = PAMConfig(cell, cond, mod, R, window=4, horizons=3, channels=[4], dense=[8], sa_hidden=4)
    torch.manual_seed(0)
    model = PAM(cfg).eval()
    data, _ = synthetic_episodes(2, 30, R, seed=0)
    p = {"mode": "window", "precision": "fp32", "pos_weight": 3.0}
    record = {"numerics": model.numerics(choose("fp32"))}
    header = header_for(name, cfg, p, normalisation(data), record)
    path = str(tmp_path / f"{name}.safetensors")
    save_safetensors(path, model.state_dict(), header)
    return path


def _recording(tmp_path, steps: int = 30, resolution: int = R, drop: str | None = None) -> str:
    data, _ = synthetic_episodes(2, steps, resolution, seed=5)
    data = {k: v for k, v in data.items() if k != drop}
    path = str(tmp_path / "mine.npz")
    save_npz(path, data)
    return path


def test_predict_writes_every_samples_probabilities(tmp_path) -> None:
    model_path, data_path = _model(tmp_path), _recording(tmp_path)
    out = str(tmp_path / "p.npz")
    assert cli_main(["predict", "--model", model_path, "--data", data_path, "--out", out]) == 0
    got = load_npz(out)
    assert got["prob"].shape == (2 * (30 - 4 - 3), 3) and got["prob"].dtype == np.float32
    assert list(got["horizons"]) == [1, 2, 3] and got["t"].min() == 4 and got["t"].max() == 26
    model, header = load_model(model_path)
    np.testing.assert_array_equal(got["prob"], predict(model, header, load_npz(data_path))["prob"])
    prov = json.loads(open(out + ".prov.json").read())
    assert prov["stage"] == "predict" and set(prov["inputs"]) == {model_path, data_path}


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"resolution": 24}, "'frame' is 24x24 px; ConvGRU-SA-F (F) was trained on 16x16"),
        ({"drop": "frame"}, "no array 'frame', which ConvGRU-SA-F (F) needs"),
        ({"drop": "actions"}, "no array 'actions'"),
        ({"steps": 7}, "episodes of 7 steps; ConvGRU-SA-F (F) needs at least 8"),
    ],
)
def test_a_recording_that_does_not_fit_is_one_line_and_exit_2(
    tmp_path, capsys, kwargs, needle
) -> None:
    model_path, data_path = _model(tmp_path), _recording(tmp_path, **kwargs)
    out = tmp_path / "p.npz"
    assert cli_main(["predict", "--model", model_path, "--data", data_path, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "mine.npz" in err[0], err
    assert not out.exists()
    model, header = load_model(model_path)  # the Python API says the same
    with pytest.raises(InputError, match="mine.npz|data"):
        predict(model, header, load_npz(data_path))


def test_the_stream_names_a_missing_or_misshapen_input(tmp_path) -> None:
    model, header = load_model(_model(tmp_path, "ConvLSTM-SA-D"))
    stream = StreamingPAM(model, header)
    state, action, depth = np.zeros(28, np.float32), np.zeros(7, np.float32), np.ones((R, R))
    assert stream.step(state, action, depth=depth).shape == (3,)
    with pytest.raises(InputError, match=r"needs `depth`"):
        stream.step(state, action)
    with pytest.raises(InputError, match=r"`depth` has shape \(8, 8\), .* needs \(16, 16\)"):
        stream.step(state, action, depth=np.ones((8, 8)))
    with pytest.raises(InputError, match=r"`state` has shape \(27,\)"):
        stream.step(np.zeros(27), action, depth=depth)
    check_data(header, {"states": np.zeros((1, 9, 28)), "actions": np.zeros((1, 9, 7)),
                        "depth": np.zeros((1, 9, R, R))})
