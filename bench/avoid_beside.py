"""Another learned controller beside a finished study's plan controller, on its sealed episodes:
the thesis' PAM of the next action (`sa`) or the vision-only one (`vision`).

    python -m bench.avoid_beside results-avoid-study --role sa \\
        --plan results-avoid-study/avoid/dagger/window/r2 [--tests bar1_cw bar2_cw_cw ...]

From the study's stages' own commands (bench.replay): the role's PAM trained as the plan model
was (the same data, branches, seed and pam keys, without the plan's `plan_steps`; the vision
role's name from `--name`), its validation runs (`--controller ROLE`, `avoid.stream: window`),
`dpm avoid-tau` over the study's validation runs with `--plan`'s plan run and this one, its
test runs on `--tests`, and `dpm avoid-report` on those scenarios' test runs, `--plan`'s plan
runs among them (default: the study's own). Under `{results}/avoid/beside/{role}/`. Results:
bench/results/avoid_beside_{role}.json (the role's and the plan's rows) and stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.replay import argv_of, replaced, run
from bench.run import machine

OUT = Path(__file__).parent / "results"


def main() -> None:
    import pandas as pd

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a finished closed-loop study's results folder")
    parser.add_argument("--role", choices=["sa", "vision"], default="sa")
    parser.add_argument("--name", default=None, help="the PAM (default: the plan model's)")
    parser.add_argument("--plan", default=None, help="a replayed folder with the plan's runs")
    parser.add_argument("--scenario", default="bar1_cw")
    parser.add_argument("--tests", nargs="*", default=None)
    args = parser.parse_args()
    res, role = Path(args.results), args.role
    plan_dir = Path(args.plan) if args.plan else res / "avoid"
    base = res / "avoid" / "beside" / role
    tests = args.tests or [args.scenario]
    model, new_model = res / "avoid/models/plan.safetensors", base / f"models/{role}.safetensors"
    new_model.parent.mkdir(parents=True, exist_ok=True)
    train = replaced(argv_of(model), {str(model): str(new_model)},
                     {"--name": args.name} if args.name else None)  # fmt: skip
    i = train.index("--params") + 1
    train[i] = json.dumps({k: v for k, v in json.loads(train[i]).items() if k != "plan_steps"})
    run(train, new_model)

    def runs(folder: Path, controller: str, s: str, split: str) -> Path:
        return folder / f"runs/{controller}/{s}/{split}.npz"

    def mine(s: str, split: str, extra: dict[str, str]) -> Path:
        out = runs(base, role, s, split)
        out.parent.mkdir(parents=True, exist_ok=True)
        argv = replaced(argv_of(runs(res / "avoid", "plan", s, split)), extra,
                        {"--controller": role, "--model": str(new_model), "--out": str(out)},
                        params={"stream": "window"})  # fmt: skip
        run(argv, out)
        return out

    val = mine(args.scenario, "val", {})
    choice, sweep = base / "choice.json", base / "tables/avoid_sweep.csv"
    sweep.parent.mkdir(parents=True, exist_ok=True)
    tau = argv_of(res / "avoid/choice.json")
    plan_val = str(runs(res / "avoid", "plan", args.scenario, "val"))
    tau = replaced(tau, {plan_val: str(runs(plan_dir, "plan", args.scenario, "val"))},
                   {"--out": str(choice), "--sweep": str(sweep)})  # fmt: skip
    tau.insert(tau.index("--out"), str(val))
    run(tau)
    study_choice = str(res / "avoid/choice.json")
    test_runs = [mine(s, "test", {study_choice: str(choice)}) for s in tests]
    report = argv_of(res / "tables/avoid.csv")
    start, end = report.index("--runs") + 1, report.index("--sweep")
    picked = [r for r in report[start:end] if any(f"/{s}/" in r for s in tests)]
    picked = [str(plan_dir / Path(r).relative_to(res / "avoid")) if "/runs/plan/" in r else r
              for r in picked]  # fmt: skip
    report[start:end] = picked + [str(t) for t in test_runs]
    table = base / "tables/avoid.csv"
    figure = base / "tables/avoid_tradeoff.png"
    flags = {"--table": str(table), "--choice": str(choice), "--sweep": str(sweep),
             "--figure": str(figure)}  # fmt: skip
    report = replaced(report, {}, flags)
    run(report)
    frame = pd.read_csv(table)
    keep = ["controller", "scenario", "setting", "avoided", "avoided_lo", "avoided_hi",
            "task_cost", "of_oracle", "of_oracle_lo", "of_oracle_hi", "vs_plan", "vs_plan_lo",
            "vs_plan_hi"]  # fmt: skip
    rows = frame[frame["controller"].isin([role, "plan"])][keep].to_dict("records")
    result = {
        "machine": machine(),
        "command": f"python -m bench.avoid_beside {args.results} --role {role}"
        + (f" --plan {args.plan}" if args.plan else "")
        + (" --tests " + " ".join(tests) if args.tests else ""),
        "choice": json.loads(choice.read_text()),
        "rows": rows,
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"avoid_beside_{role}.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
