"""Two plan controllers on the same sealed episodes: the paired difference of what they avoid.

    python -m bench.avoid_compare REPORT NONE PLAN OTHER [--label L]

NONE, PLAN, OTHER: closed-loop runs (`runs/{controller}/{scenario}/test.npz`) of the same
episodes (the same `dpm avoid --seed`, scenario and split): the uncontrolled arm, a plan
controller and another (the plan controller of another study configuration, say). REPORT: the
study's avoid.csv, whose sidecar gives the report's bootstrap and seed; the rows are dpm
avoid-report's own (dpm.avoid.report.table_rows, the same resampled episodes), so the `vs_plan`
interval on OTHER's row is the paired interval of PLAN's avoided share minus OTHER's. Results:
stdout and bench/results/avoid_compare[_L].json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bench.replay import argv_of
from bench.run import machine
from dpm.avoid.report import load_run, table_rows

OUT = Path(__file__).parent / "results"
KEYS = ("contacts", "avoided", "avoided_lo", "avoided_hi", "task_cost", "vs_plan", "vs_plan_lo",
        "vs_plan_hi")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("report", help="the study's avoid.csv (its sidecar: bootstrap, seed)")
    parser.add_argument("none", help="the uncontrolled arm's run")
    parser.add_argument("plan", help="the plan controller's run")
    parser.add_argument("other", help="the other controller's run, of the same episodes")
    parser.add_argument("--label", default="", help="the results file's suffix")
    args = parser.parse_args()
    runs = {"none": load_run(args.none), "plan": load_run(args.plan), "other": load_run(args.other)}
    episodes = {k: r["contact"].shape[1] for k, r in runs.items()}
    if len(set(episodes.values())) != 1:
        raise SystemExit(f"the runs have {episodes} episodes: not the same episodes")
    argv = argv_of(Path(args.report))
    bootstrap = json.loads(argv[argv.index("--params") + 1])["bootstrap"]
    scenario = Path(args.plan).parts[-2]
    rows = table_rows(runs, scenario, scenario, bootstrap, int(argv[argv.index("--seed") + 1]))
    result = {
        "machine": machine(),
        "command": "python -m bench.avoid_compare "
        + " ".join([args.report, args.none, args.plan, args.other])
        + (f" --label {args.label}" if args.label else ""),
        "rows": {r["controller"]: {k: r[k] for k in KEYS} for r in rows},
    }
    out = OUT / (f"avoid_compare_{args.label}.json" if args.label else "avoid_compare.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["rows"], indent=2))


if __name__ == "__main__":
    main()
