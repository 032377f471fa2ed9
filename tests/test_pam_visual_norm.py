"""Visual normalisation (`pam.visual_norm` batch, dpm/pam/model.py): the cell stack's features
standardised before the fusion; absent, the thesis' model and file; the fast path, the stream
and the plain model agree; the statistics recomputed after each epoch are those of the drawn
training windows; training stays deterministic; a bad value is one line naming the key."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from dpm.cli import main as cli_main
from dpm.errors import InputError
from dpm.pam.data import Samples, normalisation
from dpm.pam.model import PAM, PAMConfig, precision
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import STATS_WINDOWS, model_config, recalibrate, settings, train

R, J, K = 16, 4, 3


def _config(norm: str = "batch", plan_steps: int = 1) -> PAMConfig:
    return PAMConfig("ConvLSTM", "SA", "D", R, window=J, horizons=K, channels=[4, 8],
                     dense=[8], sa_hidden=5, plan_steps=plan_steps, visual_norm=norm)  # fmt: skip


def _model(implementation: str = "fast", norm: str = "batch") -> PAM:
    torch.manual_seed(0)
    return PAM(_config(norm), implementation)


def _inputs(b: int = 6) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    return torch.rand(b, J + 1, 1, R, R, generator=g), torch.randn(b, J + 1, 35, generator=g)


def _fused(model: PAM, frames: torch.Tensor, sa: torch.Tensor) -> torch.Tensor:
    """What the dense head reads: [visual features, SA features]."""
    seen: list[torch.Tensor] = []
    hook = model.head.register_forward_hook(lambda _m, args, _out: seen.append(args[0]))
    model(frames, sa)
    hook.remove()
    return seen[0]


def test_absent_it_is_the_thesis_model_and_header() -> None:
    thesis = _model(norm="none")
    assert thesis.visual_norm is None and "visual_norm" not in thesis.cfg.to_dict()
    assert not any(k.startswith("visual_norm") for k in thesis.state_dict())
    normed = _model()
    assert normed.cfg.to_dict()["visual_norm"] == "batch"
    extra = set(normed.state_dict()) - set(thesis.state_dict())
    assert extra == {f"visual_norm.{k}" for k in ("running_mean", "running_var",
                                                  "num_batches_tracked")}  # fmt: skip
    # the same weights, the same outputs once the statistics are the identity's (mean 0, var 1)
    normed.load_state_dict(thesis.state_dict(), strict=False)
    frames, sa = _inputs()
    with torch.no_grad():
        torch.testing.assert_close(normed.eval()(frames, sa), thesis.eval()(frames, sa))


def test_training_batches_are_standardised_before_the_fusion() -> None:
    model = _model().train()
    frames, sa = _inputs(32)
    raw: list[torch.Tensor] = []
    hook = model.visual_norm.register_forward_hook(lambda _m, args, _o: raw.append(args[0]))
    with torch.no_grad():
        visual = _fused(model, frames, sa)[:, : -model.cfg.sa_hidden]
    hook.remove()
    x = raw[0]
    assert visual.shape == x.shape == (32, 8 * model.cfg.feature_resolution**2)
    eps = model.visual_norm.eps
    expected = (x - x.mean(0)) / torch.sqrt(x.var(0, unbiased=False) + eps)
    torch.testing.assert_close(visual, expected, rtol=1e-4, atol=1e-5)
    # the features vary little across samples (their variance is of the order of eps), the
    # standardised ones about 1: what the head sees of the frames is no longer negligible
    assert x.std(0).mean() < 0.1 < 0.5 < visual.std(0).mean()


@pytest.mark.parametrize("train_mode", [False, True])
def test_fast_path_equals_the_plain_model(train_mode: bool) -> None:
    fast, plain = _model("fast"), _model("plain")
    plain.load_state_dict(fast.state_dict())
    assert fast.runs_fast() and not plain.runs_fast()
    frames, sa = _inputs()
    out = {}
    for name, model in (("fast", fast), ("plain", plain)):
        model.train(train_mode).zero_grad()
        logits = model(frames, sa)
        logits.sum().backward()
        grads = {n: p.grad.clone() for n, p in model.named_parameters()}
        out[name] = logits.detach(), grads, model.visual_norm.running_mean.clone()
    torch.testing.assert_close(out["fast"][0], out["plain"][0], rtol=1e-4, atol=1e-6)
    for n, g in out["plain"][1].items():
        torch.testing.assert_close(out["fast"][1][n], g, rtol=1e-3, atol=1e-6, msg=n)
    torch.testing.assert_close(out["fast"][2], out["plain"][2])  # the same running statistics


@pytest.mark.parametrize("prec", ["fp32", "bf16"])
def test_stream_equals_the_window(prec: str) -> None:
    model = _model()
    frames, sa = _inputs()
    model.train()(frames, sa)  # statistics of a batch, not the identity's
    model.eval()
    with torch.no_grad(), precision(prec):
        window = model(frames[:1], sa[:1])
        net, state = model.for_streaming(prec), {}
        for t in range(J + 1):
            logits, pending = net.stream_candidates(frames[:1, t], sa[:1, t], state)
            state.update(pending)
    tol = {"fp32": 1e-5, "bf16": 2e-2}[prec]
    torch.testing.assert_close(logits.float(), window.float(), rtol=tol, atol=tol)


def _sets(episodes: int = 3, steps: int = 40) -> tuple[Samples, Samples]:
    d, lab = synthetic_episodes(episodes, steps, R, seed=0)
    dv, lv = synthetic_episodes(1, steps, R, seed=1)
    norm = normalisation(d)
    return Samples(d, lab, "D", J, K, norm), Samples(dv, lv, "D", J, K, norm)


def test_recalibrate_takes_the_statistics_of_the_drawn_windows() -> None:
    tr, _ = _sets()
    assert len(tr) < min(STATS_WINDOWS, 256)  # one pass over every window: exact statistics
    model = _model()
    model.train()(*_inputs())  # statistics of another batch first
    recalibrate(model, tr, "fp32", seed=0)
    assert not model.training and model.visual_norm.momentum == 0.1
    frames, sa, _ = tr.batch(np.arange(len(tr)))
    captured: list[torch.Tensor] = []
    hook = model.visual_norm.register_forward_hook(lambda _m, args, _o: captured.append(args[0]))
    with torch.no_grad():
        model(torch.from_numpy(frames), torch.from_numpy(sa))
    hook.remove()
    visual = captured[0]
    torch.testing.assert_close(model.visual_norm.running_mean, visual.mean(0), rtol=1e-4, atol=1e-6)
    torch.testing.assert_close(model.visual_norm.running_var, visual.var(0), rtol=1e-3, atol=1e-7)


def test_training_is_deterministic_and_passes_over_a_batch_of_one() -> None:
    tr, va = _sets()
    params = {"window": J, "horizons": K, "pos_weight": 3, "channels": [4, 8], "epochs": 2,
              "lr": 3e-3, "dense": [8], "sa_hidden": 5, "patience": 2, "precision": "fp32",
              "visual_norm": "batch", "batch_size": len(tr) - 1}  # fmt: skip
    assert len(tr) % params["batch_size"] == 1  # the epoch's last batch holds one window
    cfg = model_config(settings(params), "ConvLSTM", "SA", "D", R)
    assert cfg.visual_norm == "batch"
    torch.set_num_threads(1)
    runs = [train(params, cfg, tr, va, seed=0) for _ in range(2)]
    (a, rec), (b, _) = runs
    assert rec["epochs_run"] == 2 and np.isfinite(rec["val_loss"]).all()
    for key, value in a.state_dict().items():
        torch.testing.assert_close(value, b.state_dict()[key], rtol=0, atol=0, msg=key)
    # the kept epoch's statistics are the recalibrated ones, not the training batches' average
    kept = {k: v.clone() for k, v in a.visual_norm.state_dict().items()}
    recalibrate(a, tr, "fp32", seed=0)
    for key, value in a.visual_norm.state_dict().items():
        torch.testing.assert_close(value, kept[key], msg=key)


def test_a_bad_value_is_one_line_naming_the_key(tmp_path, capsys) -> None:
    with pytest.raises(InputError, match="pam.visual_norm"):
        _config("layer")
    params = {"window": J, "horizons": K, "pos_weight": 3, "channels": [4], "epochs": 1,
              "batch_size": 4, "lr": 1e-3, "visual_norm": "layer"}  # fmt: skip
    files = ["--train-data", "x", "--train-labels", "x", "--val-data", "x", "--val-labels", "x"]
    argv = ["train-pam", "--params", json.dumps(params), "--seed", "0", "--name", "ConvLSTM-SA-D"]
    code = cli_main([*argv, *files, "--out", str(tmp_path / "m")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "visual_norm" in err[0]
    assert not (tmp_path / "m").exists()
