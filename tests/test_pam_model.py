"""The stacked PAM (Fig. 3.5): every grid configuration's shapes, SA vs none inputs, the fast
path's window sharing, and the inference API (the fast path against the plain model:
tests/test_pam_fast.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch

from dpm.errors import InputError
from dpm.hardware import choose
from dpm.io import save_safetensors
from dpm.pam.data import normalisation
from dpm.pam.inference import StreamingPAM, load_model, predict, run_precision, saliency
from dpm.pam.model import PAM, PAMConfig, parse_name, precision
from dpm.pam.stage import header_for
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings

GRID = list(itertools.product(["ConvLSTM", "ConvGRU"], ["SA", "none"], ["D", "F", "DF"]))
R, J, K = 16, 4, 3


def small(cell: str, cond: str, mod: str, implementation: str = "fast", **kw) -> PAM:
    torch.manual_seed(0)
    base = dict(window=J, horizons=K, channels=[4, 6], dense=[8], sa_hidden=5)
    cfg = PAMConfig(cell=cell, conditioning=cond, modality=mod, resolution=R, **{**base, **kw})
    return PAM(cfg, implementation)


def inputs(mod: str, b: int = 3, steps: int = J + 1) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    c = 2 if mod == "DF" else 1
    return torch.rand(b, steps, c, R, R, generator=g), torch.randn(b, steps, 35, generator=g)


@pytest.mark.parametrize("cell,cond,mod", GRID)
def test_shapes_every_grid_configuration(cell: str, cond: str, mod: str) -> None:
    model = small(cell, cond, mod)
    frames, sa = inputs(mod)
    assert model(frames, sa).shape == (3, K)  # window mode: p_t+1..p_t+k for step t
    assert model(frames, sa, all_steps=True).shape == (3, J + 1, K)  # sequence mode
    assert model.cells[-1].channels == 6 and model.cfg.feature_resolution == R // 4
    with torch.no_grad():
        assert model.head[0].in_features == 6 * 4 * 4 + (5 if cond == "SA" else 0)


@pytest.mark.parametrize("cell,cond", [("ConvLSTM", "SA"), ("ConvGRU", "none")])
def test_window_mode_is_the_last_step_of_sequence_mode(cell: str, cond: str) -> None:
    for implementation in ("fast", "plain"):
        model = small(cell, cond, "DF", channels=[4, 6, 8], implementation=implementation)
        frames, sa = inputs("DF")
        with torch.no_grad():
            torch.testing.assert_close(model(frames, sa, all_steps=True)[:, -1], model(frames, sa))


@pytest.mark.parametrize("name", ["ConvLSTM-SA-DF", "ConvGRU-D"])
@pytest.mark.parametrize("prec", ["fp32", "bf16"])
def test_shared_frame_windows_equal_per_window_frames(name: str, prec: str) -> None:
    """forward_windows (each frame's first-layer conv once, gathered per window: the prediction
    path) == forward on every window's own frames, bit for bit; window_batch == batch."""
    from dpm.pam.data import Samples

    data, labels = synthetic_episodes(2, 20, R, seed=3)
    cell, cond, mod = parse_name(name)
    model = small(cell, cond, mod).eval()
    samples = Samples(data, labels, mod, J, K, normalisation(data))
    idx = np.arange(len(samples))[3:25]  # crosses from episode 0 into episode 1
    frames, sa, _ = samples.batch(idx)
    shared, index, sa_w = samples.window_batch(idx)
    assert len(shared) < frames.shape[0] * frames.shape[1]  # frames really are shared
    np.testing.assert_array_equal(shared[index], frames)
    np.testing.assert_array_equal(sa_w, sa)
    sa_t = torch.from_numpy(sa) if cond == "SA" else None
    with torch.inference_mode(), precision(prec):
        a = model(torch.from_numpy(frames), sa_t)
        b = model.forward_windows(torch.from_numpy(shared), torch.from_numpy(index), sa_t)
    assert torch.equal(a, b)


@pytest.mark.parametrize("name", ["ConvLSTM-SA-D", "ConvGRU-F"])
@pytest.mark.parametrize("prec", ["fp32", "bf16"])
def test_sliding_windows_read_the_shared_rows_in_place(monkeypatch, name: str, prec: str) -> None:
    """Consecutive windows of one episode (inference batches) take the no-gather path, with the
    same bits as forward on every window's own frames; crossing episodes does not."""
    import dpm.pam.fast as fast_module
    from dpm.pam.data import Samples
    from dpm.pam.inference import _batches

    seen: list[bool] = []
    real = fast_module.run_gates

    def spy(*args, sliding=False, **kwargs):
        seen.append(sliding)
        return real(*args, sliding=sliding, **kwargs)

    monkeypatch.setattr(fast_module, "run_gates", spy)
    data, labels = synthetic_episodes(2, 20, R, seed=4)
    cell, cond, mod = parse_name(name)
    model = small(cell, cond, mod).eval()
    samples = Samples(data, labels, mod, J, K, normalisation(data))
    batches = _batches(samples, 4)
    assert np.array_equal(np.concatenate(batches), np.arange(len(samples)))
    assert all(len(b) <= 4 and len(set(samples.episode[b])) == 1 for b in batches)
    for idx in batches:
        frames, sa, _ = samples.batch(idx)
        shared, index, _ = samples.window_batch(idx)
        sa_t = torch.from_numpy(sa) if cond == "SA" else None
        seen.clear()
        with torch.inference_mode(), precision(prec):
            a = model(torch.from_numpy(frames), sa_t)
            b = model.forward_windows(torch.from_numpy(shared), torch.from_numpy(index), sa_t)
        assert seen[-len(model.cells) :] == [True] + [False] * (len(model.cells) - 1)
        assert torch.equal(a, b)
    n0 = int((samples.episode == 0).sum())
    across = np.arange(n0 - 1, n0 + 2)  # the last window of episode 0, two of episode 1
    shared, index, sa_w = samples.window_batch(across)
    seen.clear()
    with torch.inference_mode():
        model.forward_windows(
            torch.from_numpy(shared),
            torch.from_numpy(index),
            torch.from_numpy(sa_w) if cond == "SA" else None,
        )
    assert not any(seen)


def test_sa_and_none_differ_in_their_inputs() -> None:
    frames, sa = inputs("D")
    sa2 = sa.clone()
    sa2[:, :, :28] += 1.0  # other states, same frames
    with torch.no_grad():
        m_sa = small("ConvLSTM", "SA", "D")
        assert (m_sa(frames, sa) - m_sa(frames, sa2)).abs().max() > 1e-4
        m_none = small("ConvLSTM", "none", "D")
        torch.testing.assert_close(m_none(frames, sa), m_none(frames, sa2), rtol=0, atol=0)
        torch.testing.assert_close(m_none(frames, sa), m_none(frames, None), rtol=0, atol=0)
        assert (m_none(frames, None) - m_none(frames * 0.5, None)).abs().max() > 1e-5
    assert m_none.sa is None and not any(k.startswith("sa.") for k in m_none.state_dict())
    with pytest.raises(ValueError):
        m_sa(frames, None)


def test_parse_name_follows_the_thesis() -> None:
    assert parse_name("ConvLSTM-SA-D") == ("ConvLSTM", "SA", "D")
    assert parse_name("ConvGRU-F") == ("ConvGRU", "none", "F")
    assert parse_name("ConvLSTM-SA-DF") == ("ConvLSTM", "SA", "DF")
    assert parse_name("SA-only") == ("none", "SA", "none")  # the no-frames baseline
    bad_names = ("ConvGRU-none-F", "ConvLSTM-SA-none", "none-SA-none", "LSTM-SA-D", "ConvLSTM")
    for bad in (*bad_names, "ConvLSTM-SA-RGB"):
        with pytest.raises(InputError):
            parse_name(bad)


def _saved(tmp_path, name: str, mode: str = "window", prec: str = "fp32", plan_steps: int = 1):
    data, _ = synthetic_episodes(2, 20, R, seed=3)
    cell, cond, mod = parse_name(name)
    params = {
        "window": J,
        "horizons": K,
        "pos_weight": 3,
        "channels": [4, 6],
        "epochs": 1,
        "batch_size": 4,
        "lr": 1e-3,
        "dense": [8],
        "sa_hidden": 5,
        "mode": mode,
        "precision": prec,
        **({"plan_steps": plan_steps} if plan_steps > 1 else {}),
    }
    p = settings(params)
    norm = normalisation(data)
    cfg = model_config(p, cell, cond, mod, R)
    torch.manual_seed(0)
    model = PAM(cfg).eval()
    path = tmp_path / f"{name}.safetensors"
    record = {"numerics": model.numerics(choose(prec))}
    save_safetensors(path, model.state_dict(), header_for(name, cfg, p, norm, record))
    return path, model, data


def test_load_predict_saliency(tmp_path) -> None:
    path, model, data = _saved(tmp_path, "ConvGRU-SA-DF")
    loaded, header = load_model(path)
    for key in (
        "name",
        "cell",
        "conditioning",
        "modality",
        "window",
        "horizons",
        "channels",
        "normalisation",
    ):
        assert key in header
    out = predict(loaded, header, data, batch_size=7)  # batches that do not divide N
    n_t = 20 - K - J  # j <= t <= T-1-k
    assert out["prob"].shape == (2 * n_t, K) and out["prob"].dtype == np.float32
    assert out["episode"].dtype == np.int32 and out["t"].dtype == np.int32
    assert list(out["t"][:n_t]) == list(range(J, 20 - K)) and set(out["episode"]) == {0, 1}
    assert ((out["prob"] > 0) & (out["prob"] < 1)).all()
    sal = saliency(loaded, header, data, episode=1, t=J + 2)
    assert sal.shape == (J + 1, R, R) and sal.dtype == np.float32 and sal.max() > 0
    assert not np.allclose(sal, saliency(loaded, header, data, episode=1, t=J + 2, horizon=K))
    with pytest.raises(InputError):
        saliency(loaded, header, data, episode=0, t=0)  # t < j: no sample


def test_load_refuses_wrong_file(tmp_path) -> None:
    path = tmp_path / "x.safetensors"
    save_safetensors(path, {"w": torch.zeros(2)}, {"kind": "ddm"})
    with pytest.raises(InputError, match="not a PAM"):
        load_model(path)
    good, model, _ = _saved(tmp_path, "ConvLSTM-D")
    from dpm.io import load_safetensors

    tensors, header = load_safetensors(good)
    header["config"]["channels"] = [4, 7]
    save_safetensors(path, tensors, header)
    with pytest.raises(InputError, match="do not match"):
        load_model(path)


@pytest.mark.parametrize(
    "name, prec, m",
    [
        ("ConvLSTM-SA-D", "fp32", 1),
        ("ConvGRU-SA-F", "fp32", 1),
        ("ConvLSTM-SA-D", "bf16", 1),
        ("ConvLSTM-SA-D", "fp32", 3),  # a plan model: each step reads a_s..a_s+2 (ch. 5)
        ("ConvGRU-SA-F", "bf16", 3),
    ],
)
def test_streaming_equals_window_after_reset(tmp_path, name: str, prec: str, m: int) -> None:
    from dpm.pam.data import future_actions

    path, _, data = _saved(tmp_path, name, prec=prec, plan_steps=m)
    model, header = load_model(path)
    # m = 1: the action a_s, as the thesis' stream takes it; else the recorded plan [m, 7]
    action = data["actions"] if m == 1 else future_actions(data["actions"], m)
    window = predict(model, header, data)
    stream = StreamingPAM(model, header)
    e, t = 1, J + 3
    row = int(np.flatnonzero((window["episode"] == e) & (window["t"] == t))[0])
    stream.reset()
    for s in range(t - J, t + 1):  # exactly the window's j+1 steps after a reset
        prob = stream.step(
            data["states"][e, s],
            action[e, s],
            depth=data["depth"][e, s],
            frame=data["frame"][e, s],
        )
    # bf16: the stream's pre-cast weights are autocast's casts; only accumulation order differs
    tol = {"fp32": (1e-4, 1e-6), "bf16": (1e-3, 1e-4)}[prec]
    np.testing.assert_allclose(prob, window["prob"][row], rtol=tol[0], atol=tol[1])
    # a bf16 model streams in bf16 where the CPU computes it natively, else in fp32
    low = torch.bfloat16 if run_precision(header).precision == "bf16" else torch.float32
    assert stream.net is not model and stream.net.cells[-1].x2h.weight.dtype == low
    assert stream.net.cells[0].x2h.weight.dtype == torch.float32  # the frames' conv: fp32
    # carrying on: the state has now seen more than j+1 frames -> (in general) not the window
    prob_next = stream.step(
        data["states"][e, t + 1],
        action[e, t + 1],
        depth=data["depth"][e, t + 1],
        frame=data["frame"][e, t + 1],
    )
    assert np.abs(prob_next - window["prob"][row + 1]).max() > 1e-6


def test_sequence_model_predicts_like_streaming_from_episode_start(tmp_path) -> None:
    path, _, data = _saved(tmp_path, "ConvLSTM-SA-D", mode="sequence")
    model, header = load_model(path)
    out = predict(model, header, data)
    stream = StreamingPAM(model, header)
    e = 0
    for s in range(0, J + 5):
        prob = stream.step(data["states"][e, s], data["actions"][e, s], depth=data["depth"][e, s])
    row = int(np.flatnonzero((out["episode"] == e) & (out["t"] == J + 4))[0])
    np.testing.assert_allclose(prob, out["prob"][row], rtol=1e-4, atol=1e-6)


def test_sa_only_streams_like_its_window() -> None:
    """SA-only: no cell stack, window and sequence mode agree, the stream equals the window."""
    torch.manual_seed(0)
    cfg = PAMConfig(cell="none", conditioning="SA", modality="none", resolution=1,
                    window=J, horizons=K, channels=[4, 6], dense=[8], sa_hidden=5)
    model = PAM(cfg).eval()
    assert len(model.cells) == 0 and cfg.channels == [] and not model.runs_fast()
    _, sa = inputs("D")
    frames = torch.zeros(3, J + 1, 0, 1, 1)
    with torch.no_grad():
        out = model(frames, sa)
        torch.testing.assert_close(model(frames, sa, all_steps=True)[:, -1], out)
        state: dict = {}
        for s in range(J + 1):
            step = model.stream_step(frames[:, s], sa[:, s], state)
    torch.testing.assert_close(step, out)
    with pytest.raises(InputError):
        PAMConfig(cell="ConvLSTM", conditioning="SA", modality="none", resolution=1)


def test_paper_stack_is_fig_3_5() -> None:
    """configs/paper.yaml's stack (docs/architecture.md): 64x64x1 -> 64x64x32 (stride 1) ->
    32x32x32 -> 16x16x64 -> 8x8x64 -> 4x4x128, layer by layer, on both paths."""
    from pathlib import Path

    import yaml

    from dpm.config import load_config

    root = Path(__file__).resolve().parents[1]
    pam = load_config(["configs/paper.yaml"], root=root)["pam"]  # type: ignore[index]
    assert pam["strides"][0] == 1
    cfg = PAMConfig(cell="ConvLSTM", conditioning="SA", modality="D", resolution=64,
                    channels=pam["channels"], strides=pam["strides"], dense=[8], sa_hidden=5)
    assert cfg.feature_resolution == 4
    quick = yaml.safe_load((root / "config.yaml").read_text())["pam"]
    assert "strides" not in quick  # the quick stack: stride 2 each (its bytes unchanged)
    want = [(64, 32), (32, 32), (16, 64), (8, 64), (4, 128)]
    for implementation in ("fast", "plain"):
        model = PAM(cfg, implementation)
        x = torch.rand(2, 64, 64)[:, None]
        for cell, (r, c) in zip(model.cells, want, strict=True):
            x, _ = cell.step(x, None)
            assert tuple(x.shape) == (2, c, r, r)
        assert model.head[0].in_features == 4 * 4 * 128 + 5
    out = model(torch.rand(1, 2, 1, 64, 64), torch.randn(1, 2, 35))  # the fast path end to end
    assert out.shape == (1, 10)
