"""PAM training: the loss weighting (Eq. 3.8), samples and chunks, learning on a synthetic
anticipation task, model selection on val loss, and `dpm train-pam` end to end (determinism,
provenance, one-line errors)."""

from __future__ import annotations

import json
import math
import sys

import numpy as np
import pytest
import torch

from dpm.cli import main as cli_main
from dpm.hardware import choose
from dpm.io import load_safetensors, save_npz
from dpm.pam.data import Samples, normalisation
from dpm.pam.fast import kernels
from dpm.pam.inference import load_model, predict, val_loss
from dpm.pam.loss import weighted_bce
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings, train


def test_weighted_bce_matches_hand_computation() -> None:
    z = [[2.0, -1.0, 0.5], [-3.0, 0.0, 1.5]]
    y = [[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    w = 3.0

    def term(zi: float, yi: float) -> float:
        p = 1.0 / (1.0 + math.exp(-zi))
        return -(w * yi * math.log(p) + (1 - yi) * math.log(1 - p))

    terms = [
        [term(zi, yi) for zi, yi in zip(zr, yr, strict=True)] for zr, yr in zip(z, y, strict=True)
    ]
    hand = sum(map(sum, terms)) / 6
    got = float(weighted_bce(torch.tensor(z), torch.tensor(y), w))
    assert got == pytest.approx(hand, rel=1e-6)
    # w weights the positives only: w = 1 is the plain BCE, and the two differ
    plain = (
        sum(
            term(zi, yi) if yi == 0 else term(zi, yi) / w
            for zr, yr in zip(z, y, strict=True)
            for zi, yi in zip(zr, yr, strict=True)
        )
        / 6
    )
    assert float(weighted_bce(torch.tensor(z), torch.tensor(y), 1.0)) == pytest.approx(plain, 1e-6)
    # masked (sequence mode): only the rows with mask = 1 count
    mask = torch.tensor([True, False])
    assert float(weighted_bce(torch.tensor(z), torch.tensor(y), w, mask)) == pytest.approx(
        sum(terms[0]) / 3, rel=1e-6
    )


def _arrays(e: int = 2, t: int = 30, r: int = 8) -> tuple[dict, np.ndarray]:
    rng = np.random.default_rng(0)
    idx = np.arange(e * t, dtype=np.float32).reshape(e, t)
    data = {
        "states": rng.normal(size=(e, t, 28)).astype(np.float32),
        "actions": rng.normal(size=(e, t, 7)).astype(np.float32),
        # each frame's value encodes (episode, step), to check which frames a window holds
        "depth": np.broadcast_to(idx[..., None, None], (e, t, r, r)).astype(np.float16),
        "frame": np.zeros((e, t, r, r), np.uint8),
    }
    labels = np.zeros((e, t), bool)
    labels[:, ::4] = True
    return data, labels


def test_samples_windows_and_targets() -> None:
    data, labels = _arrays()
    norm = {**normalisation(data), "depth_near": 0.0, "depth_far": 1e4}
    norm.pop("depth_mean"), norm.pop("depth_std")
    s = Samples(data, labels, "D", window=9, horizons=10, norm=norm)
    assert len(s) == 2 * (30 - 10 - 9)  # j <= t <= T-1-k
    i = int(np.flatnonzero((s.episode == 1) & (s.t == 12))[0])
    frames, sa, y = s.batch(np.array([i]))
    assert frames.shape == (1, 10, 1, 8, 8) and frames.dtype == np.float32
    np.testing.assert_allclose(frames[0, :, 0, 0, 0] * 1e4, 30 + np.arange(3, 13), rtol=1e-3)
    np.testing.assert_array_equal(y[0], labels[1, 13:23])
    st = (data["states"][1, 3:13] - np.array(norm["sa_mean"][:28])) / np.array(norm["sa_std"][:28])
    np.testing.assert_allclose(sa[0, :, :28], st, rtol=1e-5, atol=1e-5)
    assert s.data["depth"].dtype == np.float16  # kept compact: only batches become float32


@pytest.mark.parametrize("length", [10, 14, 23, 30])
def test_sequence_chunks_score_every_sample_once(length: int) -> None:
    data, labels = _arrays()
    s = Samples(data, labels, "D", 9, 10, normalisation(data))
    chunks = s.chunks(length)
    _, _, y, mask = s.chunk_batch(chunks, length)
    ts = chunks[:, 1][:, None] + np.arange(min(length, 30))[None, :]
    scored = sorted(
        (int(e), int(t))
        for (e, t) in zip(np.broadcast_to(chunks[:, :1], ts.shape)[mask], ts[mask], strict=True)
    )
    assert scored == sorted(zip(s.episode.tolist(), s.t.tolist(), strict=True))
    assert (ts[mask] - np.broadcast_to(chunks[:, 1:2], ts.shape)[mask] >= 9).all()  # warm-up
    e, t = int(chunks[0, 0]), int(ts[0][mask[0]][0])
    np.testing.assert_array_equal(y[0][mask[0]][0], labels[e, t + 1 : t + 11])


def _synthetic_sets(episodes: int = 4, steps: int = 60):
    d, lab = synthetic_episodes(episodes, steps, 16, seed=0)
    dv, lv = synthetic_episodes(2, steps, 16, seed=1)
    norm = normalisation(d)
    return (Samples(d, lab, "D", 9, 10, norm), Samples(dv, lv, "D", 9, 10, norm), dv, lv, norm)


def _auc(y: np.ndarray, p: np.ndarray) -> float:
    order = np.argsort(p)
    ranks = np.empty(len(p))
    ranks[order] = np.arange(1, len(p) + 1)
    pos = y.astype(bool)
    return (ranks[pos].sum() - pos.sum() * (pos.sum() + 1) / 2) / (pos.sum() * (~pos).sum())


@pytest.mark.parametrize("mode", ["window", "sequence"])
def test_training_learns_to_anticipate_and_selects_on_val(mode: str) -> None:
    torch.set_num_threads(1)
    tr, va, dv, lv, norm = _synthetic_sets()
    params = {
        "window": 9,
        "horizons": 10,
        "pos_weight": 3,
        "channels": [6, 8],
        "epochs": 6,
        "batch_size": 16,
        "lr": 3e-3,
        "dense": [32],
        "sa_hidden": 8,
        "patience": 6,
        "mode": mode,
        "sequence_length": 30,
    }
    cfg = model_config(settings(params), "ConvLSTM", "none", "D", 16)
    model, rec = train(params, cfg, tr, va, seed=0)
    assert rec["best_epoch"] == int(np.argmin(rec["val_loss"])) + 1
    ran = {**settings(params), "precision": rec["numerics"]["precision"]}  # as training chose
    assert val_loss(model, ran, va) == pytest.approx(rec["best_val_loss"], abs=1e-5)
    header = {
        "modality": "D",
        "window": 9,
        "horizons": 10,
        "conditioning": "none",
        "normalisation": norm,
        "precision": "bf16",
        "mode": mode,
    }
    out = predict(model, header, dv)
    y = np.stack([lv[e, t + 1 : t + 11] for e, t in zip(out["episode"], out["t"], strict=True)])
    auc = _auc(y.ravel(), out["prob"].ravel())
    assert auc > 0.75  # a constant predictor scores 0.5


def _write_inputs(tmp_path) -> list[str]:
    paths = []
    for split, (e, seed) in {"train": (2, 0), "val": (1, 1)}.items():
        d, lab = synthetic_episodes(e, 30, 16, seed=seed)
        save_npz(tmp_path / f"{split}.npz", d)
        save_npz(tmp_path / f"{split}_labels.npz", {"label": lab})
        paths += [str(tmp_path / f"{split}.npz"), str(tmp_path / f"{split}_labels.npz")]
    return paths


PARAMS = {
    "grid": {"cells": ["ConvGRU"], "conditioning": ["SA"], "modalities": ["DF"]},
    "window": 9,
    "horizons": 10,
    "pos_weight": 3,
    "channels": [4, 8],
    "epochs": 2,
    "batch_size": 8,
    "lr": 0.001,
}


def _argv(tmp_path, out: str, name: str = "ConvGRU-SA-DF", params: dict = PARAMS) -> list[str]:
    tr, trl, va, val = _write_inputs(tmp_path)
    return [
        "train-pam",
        "--params",
        json.dumps(params),
        "--seed",
        "0",
        "--name",
        name,
        "--train-data",
        tr,
        "--train-labels",
        trl,
        "--val-data",
        va,
        "--val-labels",
        val,
        "--out",
        out,
        "--threads",
        "1",
    ]


def test_train_pam_cli_deterministic_with_provenance(tmp_path) -> None:
    a, b = str(tmp_path / "a.safetensors"), str(tmp_path / "b.safetensors")
    assert cli_main(_argv(tmp_path, a)) == 0
    assert cli_main(_argv(tmp_path, b)) == 0
    assert open(a, "rb").read() == open(b, "rb").read()  # same config -> same bytes
    prov = json.loads(open(a + ".prov.json").read())
    assert prov["stage"] == "train_pam" and len(prov["inputs"]) == 4
    model, header = load_model(a)
    assert header["name"] == "ConvGRU-SA-DF" and header["modality"] == "DF"
    assert header["training"]["epochs_run"] == 2 and model.cfg.in_channels == 2
    tensors, _ = load_safetensors(a)
    assert any(k.startswith("sa.") for k in tensors)
    # the numerics, in the header and the sidecar: the fast path with this machine's library
    chosen = choose("auto")  # the default: what this machine computes natively
    numerics = {"implementation": "fast", "native": kernels.key(), "device": "cpu",
                "precision": chosen.precision, "precision_reason": chosen.reason, "threads": 1}
    if kernels.key() is None:
        numerics.update(implementation="plain", native=None)
    assert header["numerics"] == prov["numerics"] == numerics
    assert header["implementation"] == numerics["implementation"]
    assert header["precision"] == chosen.precision


def test_train_pam_cli_init_continues_from_the_model_and_refuses_another_config(
    tmp_path, capsys
) -> None:
    """--init: the weights start where the given model's are (lr 1e-9: they barely move, and
    they differ from a fresh start's, which the given model left at lr 0.05); its
    normalisation is the model's; the model is an input of the sidecar; a model of another
    configuration is refused naming the file."""
    first = str(tmp_path / "first.safetensors")
    assert cli_main(_argv(tmp_path, first, params={**PARAMS, "lr": 0.05})) == 0  # moved far
    still = {**PARAMS, "lr": 1e-9, "epochs": 1}
    warm, cold = str(tmp_path / "warm.safetensors"), str(tmp_path / "cold.safetensors")
    assert cli_main([*_argv(tmp_path, warm, params=still), "--init", first]) == 0
    assert cli_main(_argv(tmp_path, cold, params=still)) == 0
    (a, ha), (w, hw), (c, _) = (load_safetensors(f) for f in (first, warm, cold))
    assert max(float((a[k] - w[k]).abs().max()) for k in a) < 1e-4
    assert max(float((a[k] - c[k]).abs().max()) for k in a) > 1e-2
    assert hw["normalisation"] == ha["normalisation"]
    assert first in json.loads(open(warm + ".prov.json").read())["inputs"]
    other = str(tmp_path / "other.safetensors")
    capsys.readouterr()  # the trainings' lines
    assert cli_main([*_argv(tmp_path, other, name="ConvGRU-SA-D"), "--init", first]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--init" in err[-1] and "first.safetensors" in err[-1]
    assert not (tmp_path / "other.safetensors").exists()


def test_train_pam_cli_plain_records_plain(tmp_path, monkeypatch) -> None:
    """DPM_IMPLEMENTATION=plain trains the plain model and says so; it loads plain."""
    monkeypatch.setenv("DPM_IMPLEMENTATION", "plain")
    out = str(tmp_path / "plain.safetensors")
    assert cli_main(_argv(tmp_path, out)) == 0
    prov = json.loads(open(out + ".prov.json").read())
    assert prov["numerics"]["implementation"] == "plain" and prov["numerics"]["native"] is None
    monkeypatch.delenv("DPM_IMPLEMENTATION")
    model, header = load_model(out)
    assert header["implementation"] == "plain" and not model.runs_fast()


def test_train_pam_cli_bad_input_one_line(tmp_path, capsys) -> None:
    out = str(tmp_path / "m.safetensors")
    argv = _argv(tmp_path, out)
    save_npz(tmp_path / "val_labels.npz", {"label": np.zeros((1, 29), bool)})  # wrong T
    assert cli_main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "val_labels.npz" in err[0]
    assert not (tmp_path / "m.safetensors").exists()
    assert cli_main(_argv(tmp_path, out, params={**PARAMS, "mode": "batch"})) == 2
    assert "pam.mode" in capsys.readouterr().err


def test_audit_reproduce_names_a_backend_difference(tmp_path, monkeypatch) -> None:
    """A model trained on the fast path, reproduced where only the plain path runs: the bytes
    differ and `dpm audit --reproduce` says the backend is why; reproduced as trained, no
    difference."""
    from dpm import audit

    monkeypatch.chdir(tmp_path)
    argv = [a.replace(f"{tmp_path}/", "") for a in _argv(tmp_path, "m.safetensors")]
    monkeypatch.setattr(sys, "argv", ["dpm", *argv])
    assert cli_main(argv) == 0
    if kernels.key() is None:
        pytest.skip("no C compiler: nothing to compare the plain path with")
    assert audit.reproduce("m.safetensors") == []
    monkeypatch.setenv("DPM_IMPLEMENTATION", "plain")
    (problem,) = audit.reproduce("m.safetensors")
    assert "differs from the rerun's bytes" in problem
    assert "the backend differs: implementation fast -> plain" in problem


def test_sa_only_baseline_trains_without_frames_and_predicts_from_sa(tmp_path) -> None:
    """SA-only (item 5 of issue 18): `dpm train-pam --name SA-only` trains the SA encoder and the
    dense head alone (no cell weights), recorded as plain (nothing for the fast path to run);
    its predictions follow the states/actions and ignore the frames."""
    out = str(tmp_path / "sa.safetensors")
    assert cli_main(_argv(tmp_path, out, name="SA-only")) == 0
    model, header = load_model(out)
    assert (header["cell"], header["conditioning"], header["modality"]) == ("none", "SA", "none")
    tensors, _ = load_safetensors(out)
    assert tensors and all(k.startswith(("sa.", "head.")) for k in tensors)
    assert header["implementation"] == "plain" and not model.runs_fast()
    data, _ = synthetic_episodes(1, 30, 16, seed=4)
    base = predict(model, header, data)["prob"]
    blank = {**data, "depth": data["depth"] * 0, "frame": data["frame"] * 0}
    np.testing.assert_array_equal(predict(model, header, blank)["prob"], base)
    moved = {**data, "states": data["states"][:, ::-1].copy()}
    assert np.abs(predict(model, header, moved)["prob"] - base).max() > 1e-4


def test_splits_of_two_training_scenarios_stack_their_episodes(tmp_path) -> None:
    """One bar and two bars (bar_speed [E, T, 1] and [E, T, 2]), each file with its scalars:
    the episodes stack, the scalars both share stay, the scenario's name does not."""
    from dpm.pam.stage import load_splits

    rng = np.random.default_rng(0)
    data, labels = [], []
    for i, (slug, bars) in enumerate([("bar1_cw", 1), ("bar2_cw_cw", 2)]):
        arrays = {
            "states": rng.normal(size=(2 + i, 12, 28)).astype(np.float32),
            "actions": rng.normal(size=(2 + i, 12, 7)).astype(np.float32),
            "frame": rng.integers(0, 255, (2 + i, 12, 8, 8)).astype(np.uint8),
            "bar_speed": np.ones((2 + i, 12, bars), np.float32),
            "scenario": np.array(slug),
            "camera_near": np.array(0.1),
        }
        data.append(str(tmp_path / f"{slug}.npz"))
        labels.append(str(tmp_path / f"{slug}_labels.npz"))
        save_npz(data[-1], arrays)
        save_npz(labels[-1], {"label": rng.random((2 + i, 12)) < 0.2})
    stacked, label = load_splits(data, labels, "F")
    assert stacked["states"].shape == (5, 12, 28) and stacked["frame"].shape == (5, 12, 8, 8)
    assert label.shape == (5, 12) and label.dtype == bool
    assert float(stacked["camera_near"]) == 0.1 and "scenario" not in stacked
