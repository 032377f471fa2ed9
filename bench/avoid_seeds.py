"""Training seeds of the closed loop's plan model: the same study, the plan model retrained with
other seeds, its tau chosen again on validation, scored on the same sealed test episodes.

    python -m bench.avoid_seeds results-avoid-study [--seeds 1 2] [--scenario bar1_cw]

From a finished closed-loop run (`results-avoid-study`: configs/avoid_study.yaml), each stage's
own command is read back from its provenance sidecar (`argv`) and run again with one change:
train-pam's `--seed` (the training seed: initialisation and batch order), and the paths of what
follows from it, under `{results}/avoid/seeds/s{seed}/`. The episodes (the closed-loop runs'
own `--seed`), the data, the branches and every other controller's runs are the study's. Per
seed: the validation runs of the plan controller, `dpm avoid-tau` over the study's validation
runs with this seed's plan run, the test runs on `--scenario`, and `dpm avoid-report` on that
scenario's test runs. The study's own plan model is seed 0 (its table, that scenario's rows).
Results: bench/results/avoid_seeds.json (each seed's plan row and the spread) and stdout.
"""

from __future__ import annotations

import argparse
import json
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from bench.run import machine

OUT = Path(__file__).parent / "results" / "avoid_seeds.json"
KEEP = ("avoided", "avoided_lo", "avoided_hi", "task_cost", "of_oracle", "of_oracle_lo",
        "of_oracle_hi", "cost_vs_oracle", "setting")  # fmt: skip


def argv_of(artifact: Path) -> list[str]:
    """The command that wrote `artifact`, from its sidecar."""
    return list(json.loads(Path(f"{artifact}.prov.json").read_text())["argv"])


def replaced(
    argv: list[str], paths: dict[str, str], flags: dict[str, str] | None = None
) -> list[str]:
    """argv with every token equal to a key of `paths` swapped, and the value after each flag
    of `flags` set."""
    out = [paths.get(a, a) for a in argv]
    for flag, value in (flags or {}).items():
        out[out.index(flag) + 1] = value
    return out


def run(argv: list[str], out: Path | None = None) -> None:
    """Run a stage's command, unless its output `out` is already there (a resumed bench)."""
    if out is None or not out.exists():
        subprocess.run(argv, check=True)


def one_seed(res: Path, seed: int, scenario: str) -> Path:
    """Retrain, reselect and retest the plan controller with training seed `seed`; its table."""
    base = res / "avoid" / "seeds" / f"s{seed}"
    for sub in ("models", f"runs/plan/{scenario}", "tables"):
        (base / sub).mkdir(parents=True, exist_ok=True)
    model, new_model = res / "avoid/models/plan.safetensors", base / "models/plan.safetensors"
    # the runs keep the layout avoid-report reads (runs/{controller}/{scenario}/{split}.npz)
    val, test = (res / f"avoid/runs/plan/{scenario}/{split}.npz" for split in ("val", "test"))
    new_val, new_test = (base / f"runs/plan/{scenario}/{split}.npz" for split in ("val", "test"))
    choice, new_choice = res / "avoid/choice.json", base / "choice.json"
    sweep, new_sweep = res / "tables/avoid_sweep.csv", base / "tables/avoid_sweep.csv"
    table = res / "tables/avoid.csv"
    paths = {str(model): str(new_model), str(val): str(new_val), str(test): str(new_test),
             str(choice): str(new_choice), str(sweep): str(new_sweep)}  # fmt: skip
    run(replaced(argv_of(model), paths, {"--seed": str(seed)}), new_model)
    run(replaced(argv_of(val), paths), new_val)
    run(replaced(argv_of(choice), paths), new_choice)
    run(replaced(argv_of(test), paths), new_test)
    report = replaced(argv_of(table), paths)
    start, end = report.index("--runs") + 1, report.index("--sweep")
    runs = [r for r in report[start:end] if f"/{scenario}/" in r or r == str(new_test)]
    new_table = base / "tables/avoid.csv"
    report[start:end] = runs
    figure = base / "tables/avoid_tradeoff.png"
    report = replaced(report, {}, {"--table": str(new_table), "--figure": str(figure)})
    run(report)
    return new_table


def plan_row(table: Path) -> dict[str, Any]:
    """The first plan row of an avoid.csv (the table lists avoid.scenario first)."""
    frame = pd.read_csv(table)
    row = frame[frame["controller"] == "plan"].iloc[0]
    return {k: float(row[k]) for k in KEEP}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a finished closed-loop results folder")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scenario", default="bar1_cw", help="the test scenario scored")
    args = parser.parse_args()
    res = Path(args.results)
    rows = {0: plan_row(res / "tables/avoid.csv")}  # its first plan row: avoid.scenario's
    for seed in args.seeds:
        rows[seed] = plan_row(one_seed(res, seed, args.scenario))
        print(json.dumps({"seed": seed, **rows[seed]}))
    spread = {
        k: {"mean": float(np.mean([r[k] for r in rows.values()])),
            "min": float(min(r[k] for r in rows.values())),
            "max": float(max(r[k] for r in rows.values()))}
        for k in ("avoided", "task_cost", "of_oracle")
    }  # fmt: skip
    result = {
        "machine": machine(),
        "command": f"python -m bench.avoid_seeds {args.results} --seeds "
        + " ".join(map(str, args.seeds)) + f" --scenario {args.scenario}",
        "seeds": {str(k): v for k, v in rows.items()},
        "spread": spread,
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(spread, indent=2))


if __name__ == "__main__":
    main()
