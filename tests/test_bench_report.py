"""The MCC comparison's paired statistics (bench/report.py), which the issue-6 MCC goal rests on."""

from __future__ import annotations

import json
import math

import pytest

from bench import report
from bench.run import main as bench_main


def _runs(variant: str, scores: dict[int, float]) -> list[dict]:
    return [{"variant": variant, "seed": s, "mcc": v} for s, v in scores.items()]


def test_paired_differences_over_the_common_seeds() -> None:
    """Per-seed differences against the reference of the same seed, only seeds both ran; the
    mean, standard error, t interval (df = n - 1), median and the within / worse / better
    counts at 0.02; a rerun of a (variant, seed) replaces the earlier one."""
    ref = _runs(report.BASELINE, {0: 0.50, 1: 0.40, 2: 0.30, 3: 0.60, 9: 0.1})
    fast = _runs("fast", {0: 0.51, 1: 0.35, 2: 0.33, 3: 0.70, 4: 0.9})
    rerun = _runs("fast", {0: 0.49})
    (p,) = report.paired(ref + fast + rerun)
    d = [-0.01, -0.05, 0.03, 0.10]  # seeds 0-3; 4 and 9 have no partner
    mean = sum(d) / 4
    se = math.sqrt(sum((x - mean) ** 2 for x in d) / 3) / 2
    assert p["variant"] == "fast" and p["seeds"] == [0, 1, 2, 3]
    assert p["mean_diff"] == pytest.approx(mean) and p["se"] == pytest.approx(se)
    lo, hi = p["ci95"]
    assert (lo, hi) == (pytest.approx(mean - 3.182 * se), pytest.approx(mean + 3.182 * se))
    assert p["median_diff"] == pytest.approx((-0.01 + 0.03) / 2)
    assert (p["within"], p["worse"], p["better"]) == (1, 1, 2)
    assert p["mean_baseline"] == pytest.approx(0.45) and p["mean_variant"] == pytest.approx(0.4675)


def test_mcc_from_merges_saved_runs_and_refuses_others(tmp_path, capsys, monkeypatch) -> None:
    """`python -m bench.run --mcc-from` merges comparisons run apart (the reference once, the
    fast path in pieces) into one paired table; a file of other data: one line, exit 2."""
    ref = {"config": "C", "data": "/d", "runs": _runs(report.BASELINE, {0: 0.5, 1: 0.4})}
    fast = {"config": "C", "data": "/d", "runs": _runs("fast", {0: 0.52, 1: 0.37})}
    other = {"config": "C", "data": "/elsewhere", "runs": []}
    paths = []
    for name, res in (("ref", ref), ("fast", fast), ("other", other)):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(res))
    results = tmp_path / "results"
    monkeypatch.setattr("bench.run.RESULTS", results)  # keep the repo's bench/results untouched
    assert bench_main(["--mcc-from", str(paths[0]), str(paths[1])]) == 0
    out = capsys.readouterr().out
    assert "| fast | 2 | 0.445 | 0.450 | -0.005 |" in out
    merged = json.loads((results / "train_mcc_merged.json").read_text())
    assert len(merged["runs"]) == 4
    with pytest.raises(SystemExit) as exit_:
        bench_main(["--mcc-from", str(paths[0]), str(paths[2])])
    assert exit_.value.code == 2 and "other.json" in capsys.readouterr().err
