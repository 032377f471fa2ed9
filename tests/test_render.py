"""dpm tables / figures: protocols on hand-made cases, table shapes and columns, determinism."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from render_synth import (
    SCENARIOS,
    evaluated_workspace,
    write_episodes,
    write_model,
    write_predictions,
)

from dpm import metrics
from dpm.errors import InputError
from dpm.io import sha256
from dpm.render import figures, lead, tables
from dpm.scoring import (
    Bootstrap,
    Predictions,
    load_predictions,
    onsets,
    prob_grid,
    ranking,
    timeline,
)

CONFIGS = {"ConvLSTM-SA-D": 0.6, "ConvGRU-F": 1.5, "ConvLSTM-D": 1.0}
PARAMS = json.dumps(
    {"saliency_config": "ConvLSTM-SA-D", "batch_size": 8, "scenarios": SCENARIOS}
)


@pytest.fixture(scope="module")
def synth(tmp_path_factory) -> list[Path]:
    return write_predictions(tmp_path_factory.mktemp("pred"), CONFIGS, k=4, window=3)


def _run(
    prob: list[float], label: list[int], episode: list[int] | None = None
) -> dict[str, np.ndarray]:
    p = np.asarray(prob, np.float32)[:, None]
    y = np.asarray(label, np.uint8)[:, None]
    recent = np.zeros((len(p), 2), np.uint8)
    return {
        "prob": p,
        "label": y,
        "contact": 1 - y,
        "label_recent": recent,
        "contact_recent": recent,
        "episode": np.zeros(len(p)) if episode is None else np.asarray(episode),
        "t": np.arange(len(p)),
    }


def test_val_threshold_is_chosen_on_val_and_applied_to_test() -> None:
    # val: the best split is at 0.6 (scores >= 0.6 are exactly the positives)
    val = _run([0.9, 0.6, 0.5, 0.2], [1, 1, 0, 0])
    # test: its own best threshold is 0.4, but the val protocol must use 0.6
    test = _run([0.7, 0.55, 0.4, 0.3, 0.1], [1, 1, 1, 0, 0])
    preds = Predictions(
        runs={("M-D", "bar1_cw", "val"): val, ("M-D", "bar1_cw", "test"): test}, scenarios=SCENARIOS
    )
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
    preds = load_predictions(synth, SCENARIOS)
    out = tables.build_tables(preds)
    models = len(CONFIGS)
    for name in ("test", "train"):
        df = out[name]
        assert list(df.columns) == tables.MAIN_COLUMNS
        assert list(df["config"]) == [c for c, _ in ranking(preds)] + ["persistence"]
        assert df["val_MCC"].iloc[:models].is_monotonic_decreasing  # selection order
        for col in ("precision", "recall", "MCC", "MCC_onset", "MCC_set"):
            assert (df[f"{col}_lo"] <= df[col] + 1e-12).all(), col
            assert (df[col] <= df[f"{col}_hi"] + 1e-12).all(), col
        assert (df["MCC_hi"] > df["MCC_lo"]).iloc[:models].all()  # two episodes: a real spread
    assert out["test"]["config"].iloc[0] == "ConvLSTM-SA-D"  # the least noisy config wins
    prot = out["test_protocols"]
    assert len(prot) == (len(CONFIGS) + 1) * 4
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
    assert len(gen) == (len(CONFIGS) + 1) * 6 and gen["scenario"].nunique() == 6
    assert {"config", "scenario", *tables.RATE_COLUMNS, "MCC_set", "MCC_onset"} <= set(gen.columns)
    assert (gen["MCC_set"] >= gen["MCC"] - 1e-12).all()
    assert "1-Bar Anti-Clockwise" in set(gen["scenario"])
    trained = {n for n, t in zip(gen["scenario"], gen["seen_in_training"], strict=True) if t}
    assert trained == {"1-Bar Clockwise"}  # config.yaml trains on bar1_cw alone


def test_horizons_rows_add_up_to_the_pooled_counts(synth: list[Path]) -> None:
    preds = load_predictions(synth, SCENARIOS)
    hz = tables.horizons_table(preds, "ConvLSTM-SA-D")
    k = 4
    assert list(hz["horizon"]) == [f"p_t+{h}" for h in range(1, k + 1)] + ["Overall"]
    assert list(hz.columns[:4]) == ["config", "horizon", "true+", "pred+"]
    assert {*tables.RATE_COLUMNS, "MCC_onset", "AUC", "MCC_set", "MCC_own"} <= set(hz.columns)
    pooled = preds.row("ConvLSTM-SA-D", "bar1_cw", "test")  # the val protocol: the headline
    rows, overall = hz.iloc[:k], hz.iloc[k]
    assert rows["true+"].sum() == pooled["true+"] and rows["pred+"].sum() == pooled["pred+"]
    assert overall["true+"] == pooled["true+"] / k and overall["MCC"] == pooled["MCC"]
    assert (rows["threshold"] == pooled["threshold"]).all()
    assert (rows["MCC_own"] >= rows["MCC"] - 1e-12).all()
    assert (rows["MCC_own"] >= rows["MCC_set"] - 1e-12).all()
    # synthetic noise grows with the horizon: p_t+1 beats p_t+k, as Table 4.3
    assert rows["AUC"].iloc[0] > rows["AUC"].iloc[-1]


def test_tables_main_writes_every_table_with_sidecars_deterministically(
    synth: list[Path], tmp_path: Path
) -> None:
    hashes = []
    for rep in range(2):
        out = tmp_path / f"t{rep}"
        args = argparse.Namespace(
            params=PARAMS, seed=0, predictions=[str(p) for p in synth], out_dir=str(out)
        )
        assert tables.main(args) == 0
        for name in tables.TABLES:
            assert (out / f"{name}.csv").is_file()
            assert (out / f"{name}.csv.prov.json").is_file()
        hashes.append([sha256(out / f"{n}.csv") for n in tables.TABLES])
        assert len(pd.read_csv(out / "test.csv")) == len(CONFIGS) + 1  # and persistence
    assert hashes[0] == hashes[1]


def test_missing_validation_predictions_is_a_clear_input_error(synth: list[Path]) -> None:
    no_val = [p for p in synth if not (p.parent.name == "bar1_cw" and p.stem == "val")]
    with pytest.raises(InputError, match="split val"):
        tables.build_tables(load_predictions(no_val, SCENARIOS))
    with pytest.raises(InputError, match="not a split of the config.s scenarios"):
        load_predictions([synth[0].parent.parent / "bar9" / "test.npz"], SCENARIOS)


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


def _fired(k: int, steps: int, at: list[tuple[int, int]]) -> np.ndarray:
    fired = np.zeros((1, steps, k), bool)
    for t, h in at:
        fired[0, t, h - 1] = True
    return fired


def test_lead_times_by_hand_penalise_false_alarms() -> None:
    k, quiet, c, steps = 3, 3, 10, 16
    contact = np.zeros((1, steps), np.int8)
    contact[0, c : c + 2] = 1
    contact[0, :2] = -1  # unknown steps before the first sample
    perfect = lead.events(_fired(k, steps, [(c - h, h) for h in (1, 2, 3)]), contact, 2, quiet)
    assert len(perfect) == 1 and perfect[0].onset == c
    assert perfect[0].lead.tolist() == [1, 2, 3] and not perfect[0].quiet_fired.any()
    assert perfect[0].early.all()
    # p_t+2 fires one step late, p_t+3 never: leads 1, 1, 0 (missed)
    late = lead.events(_fired(k, steps, [(c - 1, 1), (c - 1, 2)]), contact, 2, quiet)
    assert late[0].lead.tolist() == [1, 1, 0] and late[0].early.tolist() == [True, True, False]
    # one step early (target c-1) is within the tolerance: lead h + 1, no alarm
    early = lead.events(_fired(k, steps, [(c - 3, 2)]), contact, 2, quiet)
    assert early[0].lead.tolist() == [0, 3, 0] and not early[0].quiet_fired.any()
    # two steps early (target c-2, contact-free): a false alarm, whatever follows
    alarm = lead.events(_fired(k, steps, [(c - 4, 2), (c - 2, 2)]), contact, 2, quiet)
    assert alarm[0].quiet_fired.tolist() == [False, True, False]
    # always firing: a false alarm for every p_t+h, though the thesis' reading passes it
    always = lead.events(np.ones((1, steps, k), bool), contact, 2, quiet)
    assert always[0].quiet_fired.all() and always[0].early.all()
    # a target before the quiet window is not this onset's business
    before = lead.events(_fired(k, steps, [(c - quiet - 2, 1), (c - 1, 1)]), contact, 2, quiet)
    assert not before[0].quiet_fired.any() and before[0].lead.tolist() == [1, 0, 0]
    # an onset without quiet contact-free steps (or predictions t >= c-k-quiet) is skipped
    assert lead.events(_fired(k, steps, []), contact, c - k - quiet + 1, quiet) == []
    contact[0, c - quiet] = 1
    assert lead.events(_fired(k, steps, []), contact, 2, quiet) == []
    with pytest.raises(InputError, match="lead_quiet"):
        lead.events(_fired(k, steps, []), contact, 2, quiet=1, tol=1)


def test_lead_table_always_fires_fails_and_the_thesis_reading_passes_it(synth: list[Path]) -> None:
    preds = load_predictions(synth, SCENARIOS)
    table = lead.lead_table(preds, quiet=2)
    k = 4
    assert set(table["config"]) == set(CONFIGS) | {"persistence", lead.ALWAYS}
    assert table.groupby(["config", "scenario"]).size().eq(k + 1).all()
    always = table[table["config"] == lead.ALWAYS]
    assert (always["onsets"] > 0).all()
    assert (always["anticipated_share"] == 0).all() and (always["fired_share"] == 1).all()
    assert (always["false_alarm"] == always["onsets"]).all()
    best = table[(table["config"] == "ConvLSTM-SA-D") & (table["horizon"] != "all")]
    assert best["anticipated_share"].mean() > 0.5  # the least noisy config anticipates
    counts = best[[f"lead_{s}" for s in range(1, k + 2)]].sum(axis=1)  # leads 1..k + tol
    assert (counts == best["anticipated"]).all()
    parts = table["anticipated"] + table["missed"] + table["false_alarm"]
    assert (parts == table["onsets"]).all()


def test_figure_helpers_on_synthetic_predictions(synth: list[Path]) -> None:
    preds = load_predictions(synth, SCENARIOS)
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
        params=json.dumps(
            {"saliency_config": "ConvLSTM-SA-D", "saliency_horizon": 2, "scenarios": SCENARIOS}
        ),
        predictions=[str(p) for p in preds],
        models=[str(m) for m in models],
        data=str(tmp_path / "data" / "bar1_cw" / "test.npz"),
        out_dir=str(out),
        threads=1,
        seed=0,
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


def test_the_best_configuration_is_chosen_on_validation() -> None:
    # A is perfect on test and poor on val; B the other way round: B is "the best"
    good, bad = [0.9, 0.8, 0.2, 0.1], [0.2, 0.9, 0.8, 0.1]
    labels = [1, 1, 0, 0]
    runs = {
        ("A-D", "bar1_cw", "val"): _run(bad, labels),
        ("A-D", "bar1_cw", "test"): _run(good, labels),
        ("B-D", "bar1_cw", "val"): _run(good, labels),
        ("B-D", "bar1_cw", "test"): _run(bad, labels),
    }
    preds = Predictions(runs=runs, configs=["A-D", "B-D"], scenarios=SCENARIOS)
    assert [c for c, _ in ranking(preds)] == ["B-D", "A-D"]
    table = tables.config_table(preds, "test")
    assert list(table["config"]) == ["B-D", "A-D", "persistence"]
    a = table.set_index("config").loc["A-D"]
    assert a["MCC_set"] == 1.0 and a["MCC"] < 1.0  # the thesis' protocol stays beside it


def test_persistence_and_onset_windows_by_hand() -> None:
    # one episode, k = 2; label[t-1], label[t] in label_recent
    run = {
        "prob": np.array([[0.9, 0.9], [0.1, 0.9], [0.8, 0.1], [0.1, 0.1]], np.float32),
        "label": np.array([[1, 1], [1, 1], [1, 0], [0, 0]], np.uint8),
        "label_recent": np.array([[0, 0], [0, 1], [1, 1], [1, 1]], np.uint8),
        "episode": np.zeros(4, np.int64),
        "t": np.arange(3, 7),
    }
    run["contact"], run["contact_recent"] = run["label"], run["label_recent"]
    runs = {("M-D", "bar1_cw", "test"): run}
    preds = Predictions(runs=runs, configs=["M-D"], scenarios=SCENARIOS)
    score = preds.scores("persistence", run, "ddm")
    assert score.tolist() == [[0, 0], [0, 0], [1, 1], [1, 1]]  # label[t-1] at every horizon
    row = preds.row("persistence", "bar1_cw", "test", threshold=0.5)
    assert (row["true+"], row["pred+"]) == (1, 4)
    # only sample 0 has no perturbation at t-1 and t: its targets [1, 1], the model's [.9, .9]
    model = preds.row("M-D", "bar1_cw", "test", threshold=0.5)
    assert model["onset_windows"] == 1
    assert row["MCC_onset"] == 0.0 and model["MCC_onset"] == 0.0  # one class only: undefined


def test_table_thresholds_reproduce_their_counts_exactly(synth: list[Path], tmp_path: Path) -> None:
    args = argparse.Namespace(
        params=PARAMS, seed=0, predictions=[str(p) for p in synth], out_dir=str(tmp_path)
    )
    assert tables.main(args) == 0
    preds = load_predictions(synth, SCENARIOS)
    checked = 0
    for name, split in (("test", "test"), ("train", "train")):
        frame = pd.read_csv(tmp_path / f"{name}.csv")
        for _, row in frame.iterrows():
            run = preds.get(row["config"], "bar1_cw", split)
            score = preds.scores(row["config"], run, "ddm")
            for col, tp_col in (("threshold", "true+"), ("threshold_set", None)):
                c = metrics.confusion(run["label"], score, float(row[col]))
                if tp_col:
                    assert (c.true_pos, c.pred_pos) == (row["true+"], row["pred+"])
                assert c.mcc == pytest.approx(row["MCC" if tp_col else "MCC_set"], abs=5e-5)
                checked += 1
    assert checked == 2 * 2 * (len(CONFIGS) + 1)
    # written as the float's repr, not '%.4f'; persistence's rule needs no threshold: 1
    written = pd.read_csv(tmp_path / "test.csv", dtype=str).set_index("config")["threshold"]
    assert all(len(v.split(".")[-1]) > 4 for v in written[list(CONFIGS)])
    assert written["persistence"] == "1.0"


def test_intervals_are_paired_and_seeded(tmp_path: Path) -> None:
    files = write_predictions(tmp_path, CONFIGS, k=4, window=3, n_ep=5)
    a = load_predictions(files, SCENARIOS, Bootstrap(samples=200, seed=1))
    b = load_predictions(files, SCENARIOS, Bootstrap(samples=200, seed=1))
    c = load_predictions(files, SCENARIOS, Bootstrap(samples=200, seed=2))
    ra, rb, rc = (p.row("ConvGRU-F", "bar1_cw", "test") for p in (a, b, c))
    assert (ra["MCC_lo"], ra["MCC_hi"]) == (rb["MCC_lo"], rb["MCC_hi"])
    assert (ra["MCC_lo"], ra["MCC_hi"]) != (rc["MCC_lo"], rc["MCC_hi"])
    assert ra["MCC"] == rc["MCC"]  # the point estimate does not depend on the resampling
    # paired: every config on one set sees the same episode draws
    assert np.array_equal(a.weights("bar1_cw", "test", 5), a._weights[("bar1_cw", "test")])
    assert not np.array_equal(a.weights("bar1_cw", "test", 5), a.weights("bar1_ccw", "test", 5))


def test_results_page_is_rendered_from_checked_tables(synth: list[Path], tmp_path: Path) -> None:
    from dpm.render import markdown

    out = tmp_path / "tables"
    args = argparse.Namespace(
        params=PARAMS, seed=0, predictions=[str(p) for p in synth], out_dir=str(out)
    )
    assert tables.main(args) == 0
    root = Path(__file__).resolve().parents[1] / "workflow" / "report"
    names = ["test", "horizons", "lead_times"]
    page_args = argparse.Namespace(
        params=PARAMS,
        tables=[str(out / f"{n}.csv") for n in names],
        captions=[str(root / f"{n}.rst") for n in names],
        run_config=json.dumps({"seed": 0, "threads": 1, "results": "results-x"}),
        out=str(tmp_path / "results.md"),
        beside=[str(out / f"{n}.md") for n in names],
        threads=1,
    )
    assert markdown.main(page_args) == 0
    beside = (out / "horizons.md").read_text()  # the caption beside its CSV, and whose run
    assert beside.startswith("# horizons.csv\n\nAnalogue of the thesis' Table 4.3")
    assert "the `tables` stage" in beside and "`results-x/`" in beside
    page = (tmp_path / "results.md").read_text()
    row = pd.read_csv(out / "test.csv", dtype=str).iloc[0]
    assert f"{row['MCC']} [{row['MCC_lo']}, {row['MCC_hi']}]" in page  # the CSV's own text
    lead_part = page.split("## lead_times.csv")[1]
    assert "| all |" in lead_part and "| p_t+1 |" not in lead_part  # only its `all` rows
    assert "seed: 0" in page and (tmp_path / "results.md.prov.json").is_file()
    # a table edited after the fact no longer matches its sidecar: refused, nothing written
    (out / "test.csv").write_text((out / "test.csv").read_text().replace(row["MCC"], "0.9999"))
    page_args.out = str(tmp_path / "again.md")
    with pytest.raises(InputError, match="differ from what its sidecar"):
        markdown.main(page_args)
    assert not (tmp_path / "again.md").exists()
