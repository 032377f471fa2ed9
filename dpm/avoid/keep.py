"""`dpm avoid-keep`: which DAgger-style round of the plan model the test runs use.

Round 0 is the plan model of the varied episodes and branches (`avoid/models/plan`), round r
the one retrained with the branches of rounds 1..r (`avoid.dagger`; docs/experiments.md,
Branches from the controller's own states). Each round's plan controller ran the validation
episodes and `dpm avoid-tau` chose its tau (its choice and sweep). The rounds are walked in
order and round r is kept where its plan controller avoids more validation contacts, at its
chosen tau, than the last round kept (DAgger keeps a learner only where it improves; a round
whose training failed is passed over). The kept round's model, choice and sweep are written for
the test runs and the report (copies: the test rules read one fixed path), and one row per round
to avoid_rounds.csv.
"""

from __future__ import annotations

import argparse
import shutil
import sys

from dpm.avoid.choice import load_choice
from dpm.avoid.report import load_sweep
from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import atomic_path, save_csv, save_json
from dpm.provenance import Stage


def plan_row(sweep_path: str, choice: dict) -> tuple[float, float]:
    """The plan controller's validation (avoided, cost) at its chosen tau."""
    sweep = load_sweep(sweep_path)
    if "plan" not in choice:
        raise InputError(f"{sweep_path}: its choice has no 'plan' setting")
    plan = sweep[sweep["controller"] == "plan"]
    rows = plan[(plan["setting"] - choice["plan"]).abs() < 1e-9]
    if rows.empty:
        raise InputError(f"{sweep_path}: no plan row at the chosen setting {choice['plan']}")
    return float(rows["avoided"].iloc[0]), float(rows["cost"].iloc[0])


def main(args: argparse.Namespace) -> int:
    import pandas as pd

    params = parse_params(args.params, "avoid_keep")
    n = len(args.models)
    if not (len(args.choices) == len(args.sweeps) == n):
        raise InputError("--models, --choices, --sweeps: one file each a round (round 0 first)")
    from dpm.pam.inference import load_model

    for path in args.models:  # each round's model is a PAM file (InputError naming it)
        load_model(path)
    rows, kept = [], 0
    for r, (choice_path, sweep_path) in enumerate(zip(args.choices, args.sweeps, strict=True)):
        choice = load_choice(choice_path)
        avoided, cost = plan_row(sweep_path, choice)
        rows.append({"round": r, "tau": float(choice["plan"]), "avoided_val": avoided,
                     "cost_val": cost, "kept": False})  # fmt: skip
        if r > 0 and avoided > rows[kept]["avoided_val"]:
            kept = r
    rows[kept]["kept"] = True
    inputs = [*args.models, *args.choices, *args.sweeps]
    outputs = [args.model_out, args.choice_out, args.sweep_out, args.table]
    with Stage("avoid_keep", params, inputs=inputs, outputs=outputs):
        with atomic_path(args.model_out) as tmp:
            shutil.copyfile(args.models[kept], tmp)
        with atomic_path(args.sweep_out) as tmp:
            shutil.copyfile(args.sweeps[kept], tmp)
        save_json(args.choice_out, {**load_choice(args.choices[kept]), "plan_round": kept})
        save_csv(args.table, pd.DataFrame(rows))
    print(f"avoid-keep: round {kept} of {n - 1} kept", file=sys.stderr)
    return 0
