"""Plan conditioning (`pam.plan_steps` m, thesis ch. 5): the SA encoder reads s_t and the plan
a_t..a_t+m-1; m = 1 is the thesis, byte for byte; the stream scores candidate plans."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from dpm.cli import main as cli_main
from dpm.errors import InputError
from dpm.hardware import choose
from dpm.io import load_safetensors, save_npz, save_safetensors
from dpm.pam.data import Samples, future_actions, normalisation, plan_sa, scale_plan, scale_sa
from dpm.pam.inference import StreamingPAM, load_model, plan_steps, predict, saliency
from dpm.pam.model import PAM, PAMConfig, parse_name
from dpm.pam.stage import header_for
from dpm.pam.synthetic import synthetic_episodes

R, J, K, T = 16, 3, 3, 16
# the header's `config` of a thesis model: PAMConfig's fields before plan conditioning
THESIS_CONFIG = {"cell", "conditioning", "modality", "resolution", "window", "horizons"}
THESIS_CONFIG |= {"channels", "strides", "dense", "sa_encoder", "sa_hidden"}


def _model(tmp_path, name: str, m: int, sa_encoder: str = "gru") -> tuple[PAM, dict, dict]:
    """An untrained tiny model of plan_steps m, saved and loaded as evaluation loads it."""
    cell, cond, mod = parse_name(name)
    res = R if mod != "none" else 1
    # a head of 32: with a few ReLUs a tiny untrained net can have them all off at one step
    arch = dict(channels=[4], dense=[32], sa_encoder=sa_encoder, sa_hidden=5, plan_steps=m)
    cfg = PAMConfig(cell, cond, mod, res, window=J, horizons=K, **arch)
    torch.manual_seed(0)
    model = PAM(cfg).eval()
    data, _ = synthetic_episodes(2, T, R, seed=2)
    p = {"mode": "window", "precision": "fp32", "pos_weight": 3.0}
    record = {"numerics": model.numerics(choose("fp32"))}
    header = header_for(name, cfg, p, normalisation(data), record)
    path = tmp_path / f"{name}-{sa_encoder}-{m}.safetensors"
    save_safetensors(path, model.state_dict(), header)
    loaded, header = load_model(path)
    return loaded, header, data


def _inputs(data: dict, e: int, s: int) -> dict:
    return {"depth": data["depth"][e, s], "frame": data["frame"][e, s]}


def test_plan_sa_puts_the_plan_standardised_in_its_columns() -> None:
    data, _ = synthetic_episodes(2, 6, 4, seed=0)
    states, actions, norm = data["states"], data["actions"], normalisation(data)
    mean, std = np.array(norm["sa_mean"], np.float32), np.array(norm["sa_std"], np.float32)
    sa = plan_sa(states, actions, norm, 3)
    assert sa.shape == (2, 6, 28 + 21) and sa.dtype == np.float32
    np.testing.assert_array_equal(sa[..., :35], scale_sa(states, actions, norm))  # s_t, a_t
    for i in range(3):  # a_t+i in columns 28 + 7i .. 35 + 7i; zero actions past the end
        cols = sa[..., 28 + 7 * i : 35 + 7 * i]
        np.testing.assert_allclose(cols[:, : 6 - i], (actions[:, i:] - mean[28:]) / std[28:])
        held = np.broadcast_to(-mean[28:] / std[28:], (2, i, 7))  # (0 - mean) / std
        np.testing.assert_allclose(cols[:, 6 - i :], held, rtol=1e-6)
    assert future_actions(actions, 3).shape == (2, 6, 3, 7)
    # m = 1 is the thesis' [s_t, a_t], the same bytes; the stream's scale_plan computes the same
    assert plan_sa(states, actions, norm, 1).tobytes() == scale_sa(states, actions, norm).tobytes()
    one = scale_plan(states, actions[..., None, :], norm)
    assert one.tobytes() == scale_sa(states, actions, norm).tobytes()
    assert Samples(data, None, "D", 1, 1, norm, plan_steps=3).sa.shape == (2, 6, 49)


def _write_inputs(tmp_path) -> list[str]:
    paths = []
    for split, (e, seed) in {"train": (2, 0), "val": (1, 1)}.items():
        d, lab = synthetic_episodes(e, T, R, seed=seed)
        save_npz(tmp_path / f"{split}.npz", d)
        save_npz(tmp_path / f"{split}_labels.npz", {"label": lab})
        paths += [str(tmp_path / f"{split}.npz"), str(tmp_path / f"{split}_labels.npz")]
    return paths


def _train(tmp_path, out: str, **extra) -> bytes:
    """`dpm train-pam` of a tiny ConvGRU-SA-D on synthetic episodes -> the model file's bytes."""
    params = {"window": J, "horizons": K, "pos_weight": 3, "channels": [4], "epochs": 1}
    params.update(batch_size=8, lr=1e-3, dense=[8], sa_hidden=5, **extra)
    tr, trl, va, val = _write_inputs(tmp_path)
    argv = ["train-pam", "--params", json.dumps(params), "--seed", "0", "--name", "ConvGRU-SA-D"]
    argv += ["--train-data", tr, "--train-labels", trl, "--val-data", va, "--val-labels", val]
    argv += ["--out", out, "--threads", "1"]
    assert cli_main(argv) == 0
    return open(out, "rb").read()


def test_plan_steps_1_is_the_thesis_model_byte_for_byte(tmp_path) -> None:
    absent = _train(tmp_path, str(tmp_path / "absent.safetensors"))
    one = _train(tmp_path, str(tmp_path / "one.safetensors"), plan_steps=1)
    assert absent == one
    _, header = load_safetensors(tmp_path / "one.safetensors")
    assert "plan_steps" not in header and set(header["config"]) == THESIS_CONFIG
    assert plan_steps(header) == 1
    cfg = PAMConfig("ConvGRU", "SA", "D", R)
    assert "plan_steps" not in cfg.to_dict() and PAMConfig.from_dict(cfg.to_dict()) == cfg
    # the config's pam section leaves the key out: today's params, and so their hash
    from dpm.config import load_config
    from dpm.params import stage_params

    config = load_config([], root=Path(__file__).resolve().parents[1])
    assert config is not None and "plan_steps" not in stage_params(config, "train_pam")
    with pytest.raises(InputError):
        PAMConfig("ConvGRU", "SA", "D", R, plan_steps=0)


@pytest.fixture(scope="module")
def plan_model(tmp_path_factory):
    """A ConvGRU-SA-D of plan_steps 3 trained by `dpm train-pam` (dpm.pam.train)."""
    tmp = tmp_path_factory.mktemp("plan")
    _train(tmp, str(tmp / "plan.safetensors"), plan_steps=3)
    return load_model(tmp / "plan.safetensors")


def test_a_plan_model_trains_records_m_and_predicts(plan_model) -> None:
    model, header = plan_model
    assert "plan_steps" not in header and header["config"]["plan_steps"] == 3  # written once
    assert len(header["normalisation"]["sa_mean"]) == 35  # the plan reuses the actions' stats
    assert model.sa is not None and model.sa.dim == 28 + 21
    data, _ = synthetic_episodes(2, T, R, seed=4)
    out = predict(model, header, data)
    assert out["prob"].shape == (2 * (T - J - K), K)
    assert ((out["prob"] > 0) & (out["prob"] < 1)).all()
    later = {**data, "actions": data["actions"].copy()}
    later["actions"][:, J + 1] += 3.0  # a_t+1 of t = j: the plan, not the action, of that step
    moved = predict(model, header, later)["prob"]
    assert np.abs(moved[0] - out["prob"][0]).max() > 1e-6  # t = j reads a_j+1 in its plan
    assert saliency(model, header, data, episode=0, t=J).shape == (J + 1, R, R)


@pytest.mark.parametrize("encoder", ["gru", "lstm", "dense"])
def test_candidates_then_commit_is_step(tmp_path, encoder: str) -> None:
    model, header, data = _model(tmp_path, "ConvLSTM-SA-D", 3, encoder)
    plans = future_actions(data["actions"][0], 3)  # [T, 3, 7]
    rng = np.random.default_rng(0)
    a, b, c = (StreamingPAM(model, header) for _ in range(3))
    for s in range(8):
        one = a.step(data["states"][0, s], plans[s], **_inputs(data, 0, s))
        got = b.candidates(data["states"][0, s], plans[s][None], **_inputs(data, 0, s))
        b.commit(0)
        np.testing.assert_array_equal(got, one[None])
        # four candidates, the arm's own plan third: its row, and the state it leaves, are step's
        others = rng.normal(size=(4, 3, 7)).astype(np.float32)
        others[2] = plans[s]
        rows = c.candidates(data["states"][0, s], others, **_inputs(data, 0, s))
        assert rows.shape == (4, K) and np.abs(rows[0] - rows[1]).max() > 1e-6
        np.testing.assert_allclose(rows[2], one, rtol=1e-5, atol=1e-6)
        c.commit(2)
    # an action [7] is a plan of that one action, then zero actions; a longer plan is cut to m
    x, y = StreamingPAM(model, header), StreamingPAM(model, header)
    held = np.concatenate([data["actions"][0, :1], np.zeros((2, 7), np.float32)])
    s0, s1 = data["states"][0, 0], data["states"][0, 1]
    px = x.step(s0, data["actions"][0, 0], **_inputs(data, 0, 0))
    np.testing.assert_array_equal(px, y.step(s0, held, **_inputs(data, 0, 0)))
    long = np.concatenate([plans[1], rng.normal(size=(4, 7))])
    px = x.step(s1, long, **_inputs(data, 0, 1))
    np.testing.assert_array_equal(px, y.step(s1, plans[1], **_inputs(data, 0, 1)))


@pytest.mark.parametrize("name", ["ConvGRU-D", "SA-only"])
def test_vision_only_rows_are_equal_and_sa_only_rows_follow_the_plan(tmp_path, name) -> None:
    model, header, data = _model(tmp_path, name, 3)
    stream = StreamingPAM(model, header)
    plans = np.random.default_rng(1).normal(size=(5, 3, 7)).astype(np.float32)
    for s in range(4):
        inputs = _inputs(data, 0, s) if name != "SA-only" else {}
        rows = stream.candidates(data["states"][0, s], plans, **inputs)
        assert rows.shape == (5, K)
        if name == "SA-only":  # no frames: the plans are all it tells apart
            assert np.abs(rows[0] - rows[1]).max() > 1e-6
        else:  # no SA encoder: the plan cannot reach the output
            assert (rows == rows[0]).all()
        stream.commit(s)


@pytest.mark.parametrize(
    "name, encoder", [("ConvLSTM-SA-D", "gru"), ("ConvGRU-SA-F", "lstm"), ("ConvGRU-SA-D", "dense")]
)
def test_stream_after_reset_equals_predict_at_the_episode_end(tmp_path, name, encoder) -> None:
    """m = 5 > k + 1: the last sample's plan runs past the episode's end (zero actions)."""
    model, header, data = _model(tmp_path, name, 5, encoder)
    window = predict(model, header, data)
    e, t = 1, T - 1 - K
    row = int(np.flatnonzero((window["episode"] == e) & (window["t"] == t))[0])
    plans = future_actions(data["actions"][e], 5)
    assert not plans[t, -1].any()  # a_t+4 = a_T is past the end
    stream = StreamingPAM(model, header)
    for s in range(t - J, t + 1):
        prob = stream.step(data["states"][e, s], plans[s], **_inputs(data, e, s))
    np.testing.assert_allclose(prob, window["prob"][row], rtol=1e-4, atol=1e-6)


def test_candidates_take_the_frame_once_on_the_fast_path(tmp_path, monkeypatch) -> None:
    import dpm.pam.fast as fast

    model, header, data = _model(tmp_path, "ConvLSTM-SA-D", 3)
    if not model.runs_fast():
        pytest.skip("the fast path does not run here")
    calls: list[int] = []
    real = fast.stream_visual

    def spy(cells, frame, state):
        calls.append(frame.shape[0])
        return real(cells, frame, state)

    monkeypatch.setattr(fast, "stream_visual", spy)
    stream = StreamingPAM(model, header)
    assert stream.net is not model and stream.net.runs_fast()
    stream.candidates(data["states"][0, 0], np.zeros((6, 3, 7)), **_inputs(data, 0, 0))
    assert calls == [1]  # one frame, batch 1, for the six candidates


def test_candidates_must_be_committed(tmp_path) -> None:
    model, header, data = _model(tmp_path, "ConvGRU-SA-D", 3)
    stream = StreamingPAM(model, header)
    state, plans = data["states"][0, 0], np.zeros((2, 3, 7))
    with pytest.raises(InputError, match="no pending candidates"):
        stream.commit(0)
    stream.candidates(state, plans, **_inputs(data, 0, 0))
    with pytest.raises(InputError, match="not committed"):
        stream.candidates(state, plans, **_inputs(data, 0, 1))
    with pytest.raises(InputError, match="not committed"):
        stream.step(state, plans[0], **_inputs(data, 0, 1))
    with pytest.raises(InputError, match=r"candidate 2 is not one of 0\.\.1"):
        stream.commit(2)
    stream.commit(1)
    with pytest.raises(InputError, match=r"`plans` has shape \(2, 7\)"):
        stream.candidates(state, np.zeros((2, 7)), **_inputs(data, 0, 1))
    with pytest.raises(InputError, match=r"`action` has shape \(6,\)"):
        stream.step(state, np.zeros(6), **_inputs(data, 0, 1))
    with pytest.raises(InputError, match=r"`action` has shape \(2, 3, 7\)"):
        stream.step(state, plans, **_inputs(data, 0, 1))
    stream.reset()  # a reset drops pending candidates too
    stream.candidates(state, plans, **_inputs(data, 0, 0))
    stream.reset()
    assert stream.pending is None


@pytest.mark.parametrize("encoder", ["gru", "lstm", "dense"])
def test_gradients_reach_the_plan_columns(encoder: str) -> None:
    torch.manual_seed(0)
    arch = dict(channels=[4], dense=[8], sa_encoder=encoder, sa_hidden=5, plan_steps=3)
    cfg = PAMConfig("ConvGRU", "SA", "D", R, window=J, horizons=K, **arch)
    model = PAM(cfg)
    frames = torch.rand(2, J + 1, 1, R, R)
    sa = torch.randn(2, J + 1, 49, requires_grad=True)
    (grad,) = torch.autograd.grad(model(frames, sa).sum(), sa)
    assert (grad[:, -1, 35:].abs().sum(dim=-1) > 0).all()  # a_t+1, a_t+2 of the last step
    moved = sa.detach().clone()
    moved[:, -1, 42:] += 1.0  # another a_t+2
    with torch.no_grad():
        assert (model(frames, moved) - model(frames, sa)).abs().max() > 1e-5
