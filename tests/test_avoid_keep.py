"""dpm avoid-keep: the DAgger-style round the test runs use is the last one whose validation
improved on the one kept before it; its model, choice and sweep are copied, bad input refused."""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd
import pytest

from tests.test_pam_plan import _model

PARAMS = json.dumps({"dagger": {"rounds": 3, "episodes": 2, "rate": 0.1}})


def _round(tmp_path, r: int, tau: float, avoided: float) -> tuple[str, str, str]:
    """Round r's model (distinct weights), choice and sweep (the plan row at its tau and one
    other setting that avoids more, which must not count)."""
    folder = tmp_path / f"r{r}"
    folder.mkdir()
    _model(folder, "ConvLSTM-SA-D", 2 + r)  # a real PAM file, its own plan_steps a round
    model = folder / f"ConvLSTM-SA-D-gru-{2 + r}.safetensors"
    choice = tmp_path / f"choice-r{r}.json"
    choice.write_text(json.dumps({"max_cost": 0.05, "plan": tau, "random": 0.01}))
    sweep = tmp_path / f"sweep-r{r}.csv"
    pd.DataFrame(
        {
            "controller": ["none", "plan", "plan"],
            "scenario": ["bar1_cw"] * 3,
            "setting": [float("nan"), tau, 0.1],
            "avoided": [0.0, avoided, 0.99],
            "cost": [0.0, 0.02, 0.4],
            "maneuvers": [0.0, 0.3, 0.6],
        }
    ).to_csv(sweep, index=False)
    return str(model), str(choice), str(sweep)


def _keep(tmp_path, rounds):
    files = [_round(tmp_path, r, *v) for r, v in enumerate(rounds)]
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "dpm", "avoid-keep", "--params", PARAMS,
           "--models", *(f[0] for f in files), "--choices", *(f[1] for f in files),
           "--sweeps", *(f[2] for f in files), "--model-out", str(out / "plan-kept.safetensors"),
           "--choice-out", str(out / "choice-kept.json"), "--sweep-out", str(out / "sweep.csv"),
           "--table", str(out / "avoid_rounds.csv")]  # fmt: skip
    return subprocess.run(cmd, capture_output=True, text=True), out, files


@pytest.mark.parametrize(
    "rounds, kept",
    [
        ([(0.8, 0.60), (0.5, 0.63), (0.8, 0.64)], 2),  # each round better: the last
        ([(0.8, 0.60), (0.9, 0.00), (0.8, 0.62)], 2),  # a failed round is passed over
        ([(0.8, 0.60), (0.5, 0.58), (0.8, 0.59)], 0),  # none beats round 0
        ([(0.8, 0.60), (0.5, 0.66), (0.8, 0.64)], 1),  # round 2 below round 1
    ],
)
def test_the_kept_round_is_the_last_improvement_on_validation(tmp_path, rounds, kept) -> None:
    proc, out, files = _keep(tmp_path, rounds)
    assert proc.returncode == 0, proc.stderr
    table = pd.read_csv(out / "avoid_rounds.csv")
    assert table["kept"].tolist() == [r == kept for r in range(len(rounds))]
    assert table["avoided_val"].tolist() == pytest.approx([v[1] for v in rounds])
    assert (out / "plan-kept.safetensors").read_bytes() == open(files[kept][0], "rb").read()
    choice = json.loads((out / "choice-kept.json").read_text())
    assert choice["plan"] == rounds[kept][0] and choice["plan_round"] == kept
    assert (out / "sweep.csv").read_text() == open(files[kept][2]).read()


def test_a_missing_round_file_or_unequal_lists_are_refused_in_one_line(tmp_path) -> None:
    files = [_round(tmp_path, r, 0.8, 0.5) for r in range(2)]
    out = tmp_path / "out"
    base = [sys.executable, "-m", "dpm", "avoid-keep", "--params", PARAMS,
            "--model-out", str(out / "m"), "--choice-out", str(out / "c"),
            "--sweep-out", str(out / "s"), "--table", str(out / "t.csv")]  # fmt: skip
    unequal = [*base, "--models", files[0][0], files[1][0], "--choices", files[0][1],
               "--sweeps", files[0][2], files[1][2]]  # fmt: skip
    proc = subprocess.run(unequal, capture_output=True, text=True)
    assert proc.returncode == 2 and "--choices" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()
    wrong_tau = json.dumps({"max_cost": 0.05, "plan": 0.3})
    open(files[1][1], "w").write(wrong_tau)  # no plan row at tau 0.3 in round 1's sweep
    bad = [*base, "--models", files[0][0], files[1][0], "--choices", files[0][1], files[1][1],
           "--sweeps", files[0][2], files[1][2]]  # fmt: skip
    proc = subprocess.run(bad, capture_output=True, text=True)
    assert proc.returncode == 2 and "sweep-r1.csv" in proc.stderr and not out.exists()


def test_a_round_model_that_is_no_pam_is_refused_naming_it(tmp_path) -> None:
    files = [_round(tmp_path, r, 0.8, 0.5 + r / 10) for r in range(2)]
    open(files[1][0], "wb").write(b"not a model")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "dpm", "avoid-keep", "--params", PARAMS,
         "--models", files[0][0], files[1][0], "--choices", files[0][1], files[1][1],
         "--sweeps", files[0][2], files[1][2], "--model-out", str(out / "m"),
         "--choice-out", str(out / "c"), "--sweep-out", str(out / "s"),
         "--table", str(out / "t.csv")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2 and "ConvLSTM-SA-D-gru-3.safetensors" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()
