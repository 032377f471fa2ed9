"""seeds.csv (dpm/render/seeds.py) on hand-made predictions: per-seed headline MCCs, their mean
and interval, and paired differences that say which are resolved."""

from __future__ import annotations

import json

import numpy as np
import pytest
from render_synth import SCENARIOS

from dpm.errors import InputError
from dpm.render.seeds import replicate_of, seeds_table
from dpm.scoring import Bootstrap, Predictions

EPISODES, STEPS = 6, 40


def _run(rng: np.random.Generator, noise: float) -> dict[str, np.ndarray]:
    """One split: labels in bursts, prob = label + noise (larger noise: a worse model)."""
    label = np.zeros((EPISODES, STEPS), np.uint8)
    for e in range(EPISODES):
        for start in rng.choice(STEPS - 5, 3, replace=False):
            label[e, start : start + 4] = 1
    y = label.reshape(-1, 1)
    prob = np.clip(y + rng.normal(0, noise, y.shape), 0, 1).astype(np.float32)
    return {
        "prob": prob,
        "label": y,
        "contact": y,
        "label_recent": np.zeros((len(y), 2), np.uint8),
        "contact_recent": np.zeros((len(y), 2), np.uint8),
        "episode": np.repeat(np.arange(EPISODES), STEPS),
        "t": np.tile(np.arange(STEPS), EPISODES),
    }


def _seed(seed: int, noise: dict[str, float]) -> Predictions:
    preds = Predictions(bootstrap=Bootstrap(samples=300, seed=0), scenarios=SCENARIOS)
    for config, sigma in noise.items():
        for split in ("val", "test"):
            rng = np.random.default_rng([seed, len(config), split == "test"])
            preds.runs[(config, "bar1_cw", split)] = _run(rng, sigma)
        preds.configs.append(config)
    return preds


def test_seeds_table_means_intervals_and_paired_differences() -> None:
    noise = {"ConvLSTM-SA-D": 0.3, "ConvGRU-SA-D": 0.3, "ConvLSTM-D": 0.9}
    by_seed = {s: _seed(s, noise) for s in (0, 1, 2)}
    table = seeds_table(by_seed, Bootstrap(samples=300, seed=0))
    rows = table[table["kind"] == "config"].set_index("config")
    assert set(rows.index[:3]) == set(noise) and rows.index[-1] == "persistence"
    assert rows.index[2] == "ConvLSTM-D"  # ranked by validation MCC: the noisiest last
    for config, row in rows.iterrows():
        per_seed = [float(v) for v in row["MCC_per_seed"].split(";")]
        assert len(per_seed) == row["seeds"] == 3
        assert row["MCC"] == pytest.approx(np.mean(per_seed), abs=1e-4), config
        assert row["MCC_lo"] <= row["MCC"] + 1e-9 <= row["MCC_hi"] + 2e-9
        first = by_seed[0].row(config, "bar1_cw", "test")["MCC"]  # seed 0: test.csv's MCC
        assert per_seed[0] == pytest.approx(first, abs=1e-4)
    diff = table[table["kind"] == "difference"].set_index(["config", "versus"])
    assert len(diff) == 6  # every pair once
    clear = diff.loc[(rows.index[0], "ConvLSTM-D")]  # noise 0.3 against 0.9: resolved
    assert clear["MCC_lo"] > 0 and clear["resolved"] is True
    close = diff.loc[(rows.index[0], rows.index[1])]  # the same noise: not resolved
    assert close["MCC_lo"] < 0 < close["MCC_hi"] and close["resolved"] is False
    assert rows.loc["persistence", "MCC_sd"] == 0.0  # no model: the same for every seed


def test_replicate_of_reads_the_seed_folder() -> None:
    assert replicate_of("results/predictions/ConvGRU-F/bar1_cw/test.npz", [3, 5]) == 3
    assert replicate_of("results/predictions/seed5/ConvGRU-F/bar1_cw/test.npz", [3, 5]) == 5
    with pytest.raises(InputError, match="seed 7"):
        replicate_of("results/predictions/seed7/ConvGRU-F/bar1_cw/test.npz", [3, 5])


def test_a_replicate_models_seed_is_accepted_for_training_only() -> None:
    from dpm.recover import seed_match

    config = {"seed": 0, "pam": {"seeds": [0, 1, 2]}}
    assert seed_match({"stage": "train_pam", "seeds": {"seed": 2}}, config)
    assert not seed_match({"stage": "train_pam", "seeds": {"seed": 3}}, config)
    assert not seed_match({"stage": "label", "seeds": {"seed": 2}}, config)
    assert seed_match({"stage": "label", "seeds": {"seed": 0}}, config)


def test_seeds_table_cli_refuses_bad_input_in_one_line(tmp_path, capsys) -> None:
    from dpm.cli import main

    params = json.dumps({"scenarios": SCENARIOS})
    base = ["seeds-table", "--params", params, "--seed", "0", "--out", str(tmp_path / "s.csv")]
    pred = str(tmp_path / "seed9" / "ConvGRU-F" / "bar1_cw" / "test.npz")
    for extra, says in (
        (["--seeds", "0", "0", "--predictions", pred], "repeats a seed"),
        (["--seeds", "0", "1", "--predictions", pred], "seed 9 is not one of"),
    ):
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and says in err[0], err
    assert not (tmp_path / "s.csv").exists()
