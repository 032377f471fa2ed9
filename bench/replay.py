"""Replaying a finished closed-loop study with one thing changed (the benches on its plan
model: training seeds, the stream, DAgger rounds).

Each stage's own command is read back from its provenance sidecar (`argv`) and run again with
the change: other paths under a folder of the bench's, a flag's value, keys added to
`--params`. The episodes (the closed-loop runs' own `--seed`), the data and every other
controller's runs stay the study's.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pandas as pd

KEEP = ("avoided", "avoided_lo", "avoided_hi", "task_cost", "of_oracle", "of_oracle_lo",
        "of_oracle_hi", "cost_vs_oracle", "setting")  # fmt: skip


def argv_of(artifact: Path) -> list[str]:
    """The command that wrote `artifact`, from its sidecar."""
    return list(json.loads(Path(f"{artifact}.prov.json").read_text())["argv"])


def replaced(
    argv: list[str],
    paths: dict[str, str],
    flags: dict[str, str] | None = None,
    params: dict[str, Any] | None = None,
) -> list[str]:
    """argv with every token equal to a key of `paths` swapped, the value after each flag of
    `flags` set, and `params` merged into the JSON after --params."""
    out = [paths.get(a, a) for a in argv]
    for flag, value in (flags or {}).items():
        out[out.index(flag) + 1] = value
    if params:
        i = out.index("--params") + 1
        out[i] = json.dumps({**json.loads(out[i]), **params}, sort_keys=True)
    return out


def run(argv: list[str], out: Path | None = None) -> None:
    """Run a stage's command, unless its output `out` is already there (a resumed bench)."""
    if out is None or not out.exists():
        subprocess.run(argv, check=True)


def retest(
    res: Path,
    base: Path,
    scenario: str,
    model: Path | None = None,
    params: dict[str, Any] | None = None,
    tests: list[str] | None = None,
) -> Path:
    """The plan controller run again under `base` — with `model` (default: the study's) and
    `params` added to its runs' --params —: its validation runs on `scenario`, `dpm avoid-tau`
    over the study's validation runs with this plan run, its test runs on each of `tests`
    (default: `scenario`), and `dpm avoid-report` on those scenarios' test runs; returns the
    table."""
    tests = tests or [scenario]
    for sub in (*(f"runs/plan/{s}" for s in tests), f"runs/plan/{scenario}", "tables"):
        (base / sub).mkdir(parents=True, exist_ok=True)

    def runs(s: str, split: str) -> tuple[Path, Path]:
        # the runs keep the layout avoid-report reads (runs/{controller}/{scenario}/{split}.npz)
        tail = f"runs/plan/{s}/{split}.npz"
        return res / "avoid" / tail, base / tail

    choice, new_choice = res / "avoid/choice.json", base / "choice.json"
    sweep, new_sweep = res / "tables/avoid_sweep.csv", base / "tables/avoid_sweep.csv"
    paths = {str(choice): str(new_choice), str(sweep): str(new_sweep)}
    paths.update({str(a): str(b) for a, b in (runs(s, "test") for s in tests)})
    paths.update([tuple(map(str, runs(scenario, "val")))])
    if model is not None:
        paths[str(res / "avoid/models/plan.safetensors")] = str(model)
    val, new_val = runs(scenario, "val")
    run(replaced(argv_of(val), paths, params=params), new_val)
    run(replaced(argv_of(choice), paths), new_choice)
    for s in tests:
        test, new_test = runs(s, "test")
        run(replaced(argv_of(test), paths, params=params), new_test)
    report = replaced(argv_of(res / "tables/avoid.csv"), paths)
    start, end = report.index("--runs") + 1, report.index("--sweep")
    report[start:end] = [r for r in report[start:end] if any(f"/{s}/" in r for s in tests)]
    table = base / "tables/avoid.csv"
    figure = base / "tables/avoid_tradeoff.png"
    run(replaced(report, {}, {"--table": str(table), "--figure": str(figure)}))
    return table


def plan_rows(table: Path) -> dict[str, dict[str, Any]]:
    """Every scenario's plan row of an avoid.csv."""
    frame = pd.read_csv(table)
    rows = frame[frame["controller"] == "plan"]
    return {str(r["scenario"]): {k: float(r[k]) for k in KEEP} for _, r in rows.iterrows()}


def plan_row(table: Path) -> dict[str, Any]:
    """The first plan row of an avoid.csv (the table lists avoid.scenario first)."""
    frame = pd.read_csv(table)
    row = frame[frame["controller"] == "plan"].iloc[0]
    return {k: float(row[k]) for k in KEEP}


def validation(choice_file: Path, sweep_file: Path) -> dict[str, float]:
    """The plan controller's validation row at the tau chosen."""
    choice = json.loads(choice_file.read_text())
    sweep = pd.read_csv(sweep_file)
    plan = sweep[sweep["controller"] == "plan"]
    row = plan[(plan["setting"] - choice["plan"]).abs() < 1e-9]
    return {"tau": float(choice["plan"]), "avoided": float(row["avoided"].iloc[0]),
            "cost": float(row["cost"].iloc[0])}  # fmt: skip
