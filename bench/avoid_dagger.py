"""DAgger-style rounds of the closed loop's plan model: branch from the plan controller's own
closed-loop states, retrain on all the branches so far, choose tau again on validation; a round
is kept only if its validation result improves on the last one kept.

    python -m bench.avoid_dagger results-avoid-study [--rounds 2] [--stream window]
        [--tests bar1_cw bar2_cw_cw ...]   # the test scenarios each round runs (default bar1_cw)

From a finished closed-loop study (configs/avoid_study.yaml), by replaying its stages' own
commands (bench.replay). Round r, under `{results}/avoid/dagger/{stream}/r{r}/`:
1. `dpm avoid-branch --model M --choice C`: the study's branching command (avoid.branches'
   episodes and rate) with the arm run by the plan controller of the last kept round (round 0:
   the study's model and choice; `--stream window`, the bench.avoid_stream loop's choice) —
   its own bars (dpm/avoid/branches.py);
2. `dpm label` on them (the study's DDM and thresholds);
3. `dpm train-pam`: the study's plan-model command with the round's branches added to
   `--train-branches` beside the varied ones and every earlier round's;
4. the plan controller's validation runs, `dpm avoid-tau`, its test run and `dpm avoid-report`
   (bench.replay.retest).
Validation result: the plan controller's most contacts avoided at <= avoid.max_cost (its row in
the round's avoid_sweep.csv at the chosen tau). The test is run for every round and reported;
only validation decides what is kept.

Results: bench/results/avoid_dagger_{stream}.json and stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from bench.replay import argv_of, plan_row, replaced, retest, run, validation
from bench.run import machine

OUT = Path(__file__).parent / "results"


def one_round(
    res: Path, base: Path, model: Path, choice: Path, earlier: list[tuple[str, str]],
    stream: dict[str, Any] | None, scenario: str, tests: list[str] | None = None,
) -> tuple[Path, Path, tuple[str, str]]:  # fmt: skip
    """Branch under (model, choice), label, retrain with `earlier` branch files and the new
    one, retest; returns the round's model, its folder's choice and its (branches, labels)."""
    base.mkdir(parents=True, exist_ok=True)
    data = res / f"avoid/data/{scenario}/branches.npz"
    labels = res / f"avoid/labels/{scenario}/branches.npz"
    new_data, new_labels = base / "branches.npz", base / "branch_labels.npz"
    val = argv_of(res / f"avoid/runs/plan/{scenario}/val.npz")
    horizon = json.loads(val[val.index("--params") + 1])["horizon"]  # the controller's h
    branch = replaced(argv_of(data), {str(data): str(new_data)}, params={"horizon": horizon,
                      **(stream or {})})  # fmt: skip
    run([*branch, "--model", str(model), "--choice", str(choice)], new_data)
    run(replaced(argv_of(labels), {str(data): str(new_data), str(labels): str(new_labels)}),
        new_labels)  # fmt: skip
    plan = res / "avoid/models/plan.safetensors"
    new_model = base / "plan.safetensors"
    train = replaced(argv_of(plan), {str(plan): str(new_model)})
    pairs = [*earlier, (str(new_data), str(new_labels))]
    i = train.index("--train-branches") + 2  # after the varied branches
    train[i:i] = [b for b, _ in pairs]
    j = train.index("--train-branch-labels") + 2
    train[j:j] = [lab for _, lab in pairs]
    run(train, new_model)
    retest(res, base, scenario, model=new_model, params=stream, tests=tests)
    return new_model, base / "choice.json", (str(new_data), str(new_labels))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a finished closed-loop study's results folder")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--stream", choices=["carried", "window"], default="carried")
    parser.add_argument("--scenario", default="bar1_cw")
    parser.add_argument("--tests", nargs="*", default=None, help="test scenarios of each round")
    args = parser.parse_args()
    res = Path(args.results)
    stream = {"stream": "window"} if args.stream == "window" else None
    # round 0: the study's plan model, at the choice of its own runs (carried) or of the
    # bench.avoid_stream loop's (window)
    start = res if args.stream == "carried" else res / "avoid/stream/window"
    model = res / "avoid/models/plan.safetensors"
    choice = res / "avoid/choice.json" if start == res else start / "choice.json"
    sweep = start / "tables/avoid_sweep.csv"
    kept = {"round": 0, "validation": validation(choice, sweep),
            "test": plan_row(start / "tables/avoid.csv")}  # fmt: skip
    rounds = [kept]
    earlier: list[tuple[str, str]] = []
    for r in range(1, args.rounds + 1):
        base = res / "avoid" / "dagger" / args.stream / f"r{r}"
        new_model, new_choice, pair = one_round(
            res, base, model, choice, earlier, stream, args.scenario, args.tests
        )
        row = {"round": r,
               "validation": validation(new_choice, base / "tables/avoid_sweep.csv"),
               "test": plan_row(base / "tables/avoid.csv")}  # fmt: skip
        row["kept"] = row["validation"]["avoided"] > kept["validation"]["avoided"]
        rounds.append(row)
        print(json.dumps(row))
        if not row["kept"]:
            break  # DAgger goes on from the kept model only; a round that does not help ends it
        kept, model, choice = row, new_model, new_choice
        earlier.append(pair)
    result = {
        "machine": machine(),
        "command": f"python -m bench.avoid_dagger {args.results} --rounds {args.rounds} "
        f"--stream {args.stream}" + (" --tests " + " ".join(args.tests) if args.tests else ""),
        "rounds": rounds,
        "kept": kept["round"],
    }
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"avoid_dagger_{args.stream}.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
