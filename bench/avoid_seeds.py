"""Training seeds of the closed loop's plan model: the same study, the plan model retrained with
other seeds, its tau chosen again on validation, scored on the same sealed test episodes.

    python -m bench.avoid_seeds results-avoid-study [--seeds 1 2] [--scenario bar1_cw]
        [--stream window]   # the runs on fresh windows (seed 0: bench.avoid_stream's loop)
        [--dagger R]        # trained with bench.avoid_dagger's rounds 1..R added (seed 0: its r{R})

From a finished closed-loop run (`results-avoid-study`: configs/avoid_study.yaml), each stage's
own command is read back from its provenance sidecar (`argv`) and run again with one change:
train-pam's `--seed` (the training seed: initialisation and batch order), and the paths of what
follows from it, under `{results}/avoid/seeds/s{seed}/`. The episodes (the closed-loop runs'
own `--seed`), the data, the branches and every other controller's runs are the study's. Per
seed: the validation runs of the plan controller, `dpm avoid-tau` over the study's validation
runs with this seed's plan run, the test runs on `--scenario`, and `dpm avoid-report` on that
scenario's test runs. The study's own plan model is seed 0 (its table, that scenario's rows).
With `--stream window` the seeds' models are the carried bench's (the same training command)
and only their runs are new (`avoid/seeds/window/s{seed}/`); with `--dagger R` they are trained
again with the rounds' branches (`avoid/seeds/{stream}-dagger{R}/s{seed}/`). Each seed's
validation row (the chosen tau's contacts avoided and cost) is kept beside its test row.
Results: bench/results/avoid_seeds.json (`avoid_seeds_{stream}[_dagger{R}].json` with the
flags; each seed's plan rows and the spread) and stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bench.replay import argv_of, plan_row, replaced, retest, run, validation
from bench.run import machine

OUT = Path(__file__).parent / "results" / "avoid_seeds.json"


def one_seed(
    res: Path, seed: int, scenario: str, stream: str = "carried", dagger: int = 0
) -> tuple[Path, Path]:
    """Retrain (or reuse the carried bench's model of the same command), reselect and retest
    the plan controller with training seed `seed`; its folder's table and choice."""
    model = res / "avoid/models/plan.safetensors"
    tag = stream + (f"-dagger{dagger}" if dagger else "")
    base = res / "avoid" / "seeds" / (f"s{seed}" if tag == "carried" else f"{tag}/s{seed}")
    trained = res / "avoid" / "seeds" / (f"s{seed}" if not dagger else f"{tag}/s{seed}")
    new_model = trained / "models/plan.safetensors"
    new_model.parent.mkdir(parents=True, exist_ok=True)
    train = replaced(argv_of(model), {str(model): str(new_model)}, {"--seed": str(seed)})
    for r in range(1, dagger + 1):  # bench.avoid_dagger's rounds: their branches added
        folder = res / "avoid" / "dagger" / stream / f"r{r}"
        i = train.index("--train-branches") + 1 + r
        train.insert(i, str(folder / "branches.npz"))
        j = train.index("--train-branch-labels") + 1 + r
        train.insert(j, str(folder / "branch_labels.npz"))
    run(train, new_model)
    params = {"stream": stream} if stream != "carried" else None
    return retest(res, base, scenario, model=new_model, params=params), base / "choice.json"


def seed0(res: Path, stream: str, dagger: int) -> Path:
    """The folder of the seed-0 plan model's runs: the study's, bench.avoid_stream's loop
    (window) or bench.avoid_dagger's round."""
    if dagger:
        return res / "avoid" / "dagger" / stream / f"r{dagger}"
    return res if stream == "carried" else res / "avoid" / "stream" / "window"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a finished closed-loop results folder")
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--scenario", default="bar1_cw", help="the test scenario scored")
    parser.add_argument("--stream", choices=["carried", "window"], default="carried")
    parser.add_argument("--dagger", type=int, default=0, help="bench.avoid_dagger's rounds added")
    args = parser.parse_args()
    res = Path(args.results)
    zero = seed0(res, args.stream, args.dagger)
    choice0 = res / "avoid/choice.json" if zero == res else zero / "choice.json"
    rows = {0: plan_row(zero / "tables/avoid.csv")}  # its first plan row: avoid.scenario's
    rows[0]["validation"] = validation(choice0, zero / "tables/avoid_sweep.csv")
    for seed in args.seeds:
        table, choice = one_seed(res, seed, args.scenario, args.stream, args.dagger)
        rows[seed] = plan_row(table)
        rows[seed]["validation"] = validation(choice, choice.parent / "tables/avoid_sweep.csv")
        print(json.dumps({"seed": seed, **rows[seed]}))
    spread = {
        k: {"mean": float(np.mean([r[k] for r in rows.values()])),
            "min": float(min(r[k] for r in rows.values())),
            "max": float(max(r[k] for r in rows.values()))}
        for k in ("avoided", "task_cost", "of_oracle")
    }  # fmt: skip
    val = [r["validation"]["avoided"] for r in rows.values()]
    spread["validation_avoided"] = {"mean": float(np.mean(val)), "min": min(val), "max": max(val)}
    flags = f" --stream {args.stream}" if args.stream != "carried" else ""
    flags += f" --dagger {args.dagger}" if args.dagger else ""
    result = {
        "machine": machine(),
        "command": f"python -m bench.avoid_seeds {args.results} --seeds "
        + " ".join(map(str, args.seeds)) + f" --scenario {args.scenario}" + flags,
        "seeds": {str(k): v for k, v in rows.items()},
        "spread": spread,
    }
    out = OUT if not flags else OUT.with_name(
        f"avoid_seeds_{args.stream}" + (f"_dagger{args.dagger}" if args.dagger else "") + ".json"
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(spread, indent=2))


if __name__ == "__main__":
    main()
