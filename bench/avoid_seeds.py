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
from pathlib import Path

import numpy as np

from bench.replay import argv_of, plan_row, replaced, retest, run
from bench.run import machine

OUT = Path(__file__).parent / "results" / "avoid_seeds.json"


def one_seed(res: Path, seed: int, scenario: str) -> Path:
    """Retrain, reselect and retest the plan controller with training seed `seed`; its table."""
    base = res / "avoid" / "seeds" / f"s{seed}"
    (base / "models").mkdir(parents=True, exist_ok=True)
    model, new_model = res / "avoid/models/plan.safetensors", base / "models/plan.safetensors"
    paths = {str(model): str(new_model)}
    run(replaced(argv_of(model), paths, {"--seed": str(seed)}), new_model)
    return retest(res, base, scenario, model=new_model)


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
