"""dpm tables / figures: protocols on hand-made cases, table shapes and columns, determinism."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from render_synth import evaluated_workspace, write_episodes, write_model, write_predictions

from dpm import metrics
from dpm.errors import InputError
from dpm.io import sha256
from dpm.render import figures, tables
from dpm.render.common import Predictions, load_predictions, onsets, prob_grid, timeline

CONFIGS = {"ConvLSTM-SA-D": 0.6, "ConvGRU-F": 1.5, "ConvLSTM-D": 1.0}
PARAMS = json.dumps({"saliency_config": "ConvLSTM-SA-D", "batch_size": 8})


@pytest.fixture(scope="module")
def synth(tmp_path_factory) -> list[Path]:
    return write_predictions(tmp_path_factory.mktemp("pred"), CONFIGS, k=4, window=3)


def _run(prob: list[float], label: list[int]) -> dict[str, np.ndarray]:
    p = np.asarray(prob, np.float32)[:, None]
    y = np.asarray(label, np.uint8)[:, None]
    return {
        "prob": p,
        "label": y,
        "contact": 1 - y,
        "episode": np.zeros(len(p)),
        "t": np.arange(len(p)),
    }


def test_val_threshold_is_chosen_on_val_and_applied_to_test() -> None:
    # val: the best split is at 0.6 (scores >= 0.6 are exactly the positives)
    val = _run([0.9, 0.6, 0.5, 0.2], [1, 1, 0, 0])
    # test: its own best threshold is 0.4, but the val protocol must use 0.6
    test = _run([0.7, 0.55, 0.4, 0.3, 0.1], [1, 1, 1, 0, 0])
    preds = Predictions(runs={("M-D", "bar1_cw", "val"): val, ("M-D", "bar1_cw", "test"): test})
    preds.configs.append("M-D")
    assert preds.val_threshold("M-D", "ddm") == pytest.approx(0.6)
    own = preds.row("M-D", "bar1_cw", "test", "ddm", "set")
    honest = preds.row("M-D", "bar1_cw", "test", "ddm", "val")
    assert own["threshold"] == pytest.approx(0.4) and own["MCC"] == 1.0
    assert honest["threshold"] == pytest.approx(0.6)
    assert (honest["true+"], honest["pred+"]) == (1, 1)  # only 0.7 reaches 0.6
    # tp 1, fp 0, fn 2, tn 2: MCC = 2 / sqrt(1 * 3 * 2 * 4)
    assert honest["MCC"] == pytest.approx(2 / np.sqrt(24))
    assert honest["AUC"] == own["AUC"] == 1.0
    # contact labels (here the complement) get their own val threshold
    assert preds.val_threshold("M-D", "contact") != preds.val_threshold("M-D", "ddm")


def test_table_shapes_and_columns(synth: list[Path]) -> None:
    preds = load_predictions(synth)
    out = tables.build_tables(preds)
    for name in ("test", "train"):
        df = out[name]
        assert list(df.columns) == tables.MAIN_COLUMNS
        assert len(df) == len(CONFIGS) and set(df["config"]) == set(CONFIGS)
        assert df["MCC"].is_monotonic_decreasing
    assert out["test"]["config"].iloc[0] == "ConvLSTM-SA-D"  # the least noisy config wins
    prot = out["test_protocols"]
    assert len(prot) == len(CONFIGS) * 4
    assert set(zip(prot["labels"], prot["threshold_from"], strict=True)) == {
        ("ddm", "set"),
        ("ddm", "val"),
        ("contact", "set"),
        ("contact", "val"),
    }
    # the set protocol is the optimum on the set: the val threshold can never beat it
    for (_c, _l), grp in prot.groupby(["config", "labels"]):
        mcc = dict(zip(grp["threshold_from"], grp["MCC"], strict=True))
        assert mcc["set"] >= mcc["val"] - 1e-12
    gen = out["generalization"]
    assert len(gen) == len(CONFIGS) * 6 and gen["scenario"].nunique() == 6
    assert {"config", "scenario", "precision", "recall", "MCC", "MCC_val"} <= set(gen.columns)
    assert "1-Bar Anti-Clockwise" in set(gen["scenario"])


def test_horizons_rows_add_up_to_the_pooled_counts(synth: list[Path]) -> None:
    preds = load_predictions(synth)
    hz = tables.horizons_table(preds, "ConvLSTM-SA-D")
    k = 4
    assert list(hz["horizon"]) == [f"p_t+{h}" for h in range(1, k + 1)] + ["Overall"]
    assert list(hz.columns[:7]) == [
        "horizon",
        "true+",
        "pred+",
        "precision",
        "recall",
        "MCC",
        "AUC",
    ]
    pooled = preds.row("ConvLSTM-SA-D", "bar1_cw", "test")
    rows, overall = hz.iloc[:k], hz.iloc[k]
    assert rows["true+"].sum() == pooled["true+"] and rows["pred+"].sum() == pooled["pred+"]
    assert overall["true+"] == pooled["true+"] / k and overall["MCC"] == pooled["MCC"]
    assert (rows["threshold"] == pooled["threshold"]).all()
    assert (rows["MCC_own"] >= rows["MCC"] - 1e-12).all()
    # synthetic noise grows with the horizon: p_t+1 beats p_t+k, as Table 4.3
    assert rows["AUC"].iloc[0] > rows["AUC"].iloc[-1]


def test_tables_main_writes_every_table_with_sidecars_deterministically(
    synth: list[Path], tmp_path: Path
) -> None:
    hashes = []
    for rep in range(2):
        out = tmp_path / f"t{rep}"
        args = argparse.Namespace(
            params=PARAMS, predictions=[str(p) for p in synth], out_dir=str(out)
        )
        assert tables.main(args) == 0
        for name in tables.TABLES:
            assert (out / f"{name}.csv").is_file()
            assert (out / f"{name}.csv.prov.json").is_file()
        hashes.append([sha256(out / f"{n}.csv") for n in tables.TABLES])
        assert len(pd.read_csv(out / "test.csv")) == len(CONFIGS)
    assert hashes[0] == hashes[1]


def test_missing_validation_predictions_is_a_clear_input_error(synth: list[Path]) -> None:
    no_val = [p for p in synth if not (p.parent.name == "bar1_cw" and p.stem == "val")]
    with pytest.raises(InputError, match="split val"):
        tables.build_tables(load_predictions(no_val))
    with pytest.raises(InputError, match="not a scenario split"):
        load_predictions([synth[0].parent.parent / "bar9" / "test.npz"])


def test_timeline_and_onsets_rebuild_the_episode() -> None:
    contact = np.zeros((1, 12), np.uint8)
    contact[0, [5, 6, 9]] = 1
    t = np.arange(2, 12 - 3)  # window j = 2, k = 3: samples t in 2..8
    cols = t[:, None] + 1 + np.arange(3)
    run = {
        "contact": contact[0, cols],
        "episode": np.zeros_like(t),
        "t": t,
        "prob": np.zeros((len(t), 3), np.float32),
    }
    series = timeline(run, "contact")
    assert series.shape == (1, 12) and (series[0, :3] == -1).all()
    assert (series[0, 3:] == contact[0, 3:]).all()
    assert onsets(series) == [(0, 5), (0, 9)]
    assert np.isnan(prob_grid(run)[0, 1]).all() and not np.isnan(prob_grid(run)[0, 2]).any()


def test_anticipation_rules_by_hand() -> None:
    k, c = 3, 6
    probs = np.zeros((10, k))
    for h in range(1, k + 1):  # a perfect anticipator: p_t+h fires exactly at t = c - h
        probs[c - h, h - 1] = 0.9
    assert figures.anticipated(probs, c, k, 0.5) == (True, True)
    probs[c - 2, 1] = 0.0  # p_t+2 fires one step late instead (t = c - 1): early, not on time
    probs[c - 1, 1] = 0.9
    assert figures.anticipated(probs, c, k, 0.5) == (True, False)
    probs[:, 2] = 0.0  # p_t+3 never fires
    assert figures.anticipated(probs, c, k, 0.5) == (False, False)


def test_figure_helpers_on_synthetic_predictions(synth: list[Path]) -> None:
    preds = load_predictions(synth)
    shares = figures.anticipation_shares(preds)
    assert len(shares) == 2
    for per in shares.values():
        assert len(per) == len(CONFIGS) * 6
        for share, n in per.values():
            assert n > 0 and 0.0 <= share <= 1.0
    panels = figures.collision_panels(preds)
    assert [("missing" in p) for p in panels] == [False, False]
    assert panels[0]["title"].startswith("ConvLSTM-SA-D") and panels[1]["title"].startswith(
        "ConvGRU-F"
    )
    assert len(figures.spike_panels(preds, "ConvLSTM-SA-D")) == 6
    # the best config's threshold is a proper operating point for the spikes
    thr = preds.val_threshold("ConvLSTM-SA-D", "ddm")
    val = preds.get("ConvLSTM-SA-D", "bar1_cw", "val")
    assert thr == metrics.best_threshold(val["label"], val["prob"])[0]


def test_figures_main_draws_every_figure_from_real_models(tmp_path: Path) -> None:
    preds, models = evaluated_workspace(tmp_path)
    out = tmp_path / "figures"
    args = argparse.Namespace(
        params=json.dumps({"saliency_config": "ConvLSTM-SA-D", "saliency_horizon": 2}),
        predictions=[str(p) for p in preds],
        models=[str(m) for m in models],
        data=str(tmp_path / "data" / "bar1_cw" / "test.npz"),
        out_dir=str(out),
        threads=1,
    )
    assert figures.main(args) == 0
    for name in figures.FIGURES:
        png = out / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (out / f"{name}.png.prov.json").is_file()
    args.out_dir = str(tmp_path / "again")
    assert figures.main(args) == 0
    for name in figures.FIGURES:  # same inputs, same bytes
        assert sha256(out / f"{name}.png") == sha256(tmp_path / "again" / f"{name}.png")


def test_saliency_is_the_gradient_of_the_chosen_predictor(tmp_path: Path) -> None:
    import torch

    from dpm.pam.inference import load_model, saliency

    data = write_episodes(tmp_path / "e.npz")
    write_model(tmp_path / "m.safetensors", "ConvGRU-SA-D", data)
    model, header = load_model(tmp_path / "m.safetensors")
    s1 = saliency(model, header, data, 1, 5)
    assert s1.shape == (4, 16, 16) and (s1 >= 0).all() and s1.max() > 0
    s3 = saliency(model, header, data, 1, 5, horizon=3)
    assert not np.allclose(s1, s3)  # another predictor, another gradient
    # a float32 finite difference on one pixel of the last frame matches the gradient
    from dpm.pam.data import Samples

    smp = Samples(data, None, "D", 3, 4, header["normalisation"])
    frames, sa, _ = smp.batch(np.flatnonzero((smp.episode == 1) & (smp.t == 5)))
    x, sat = torch.from_numpy(frames), torch.from_numpy(sa)
    eps, (r, c) = 3e-3, np.unravel_index(np.argmax(s3[-1]), s3[-1].shape)
    hi, lo = x.clone(), x.clone()
    hi[0, -1, 0, r, c] += eps
    lo[0, -1, 0, r, c] -= eps
    with torch.no_grad():
        fd = (torch.sigmoid(model(hi, sat)[0, 2]) - torch.sigmoid(model(lo, sat)[0, 2])) / (2 * eps)
    assert abs(float(fd)) == pytest.approx(float(s3[-1, r, c]), rel=2e-2)
