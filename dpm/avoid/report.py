"""What the closed loop achieved: tau chosen on validation, the controllers' table, the figure.

`dpm avoid-tau`: from the validation runs, each learned controller's tau or lambda, ssm's
distance and (cost-aware rule) the oracle's lambda (the most contacts avoided at a task cost
<= avoid.max_cost; where no setting is that cheap, the cheapest) and the
random controller's rate (the one whose cost matches the plan-conditioned controller's at its
tau, interpolated between the swept rates) -> choice.json.

`dpm avoid-report`: every run against `none` on the same episodes (paired):
- contacts: contact onsets (a step with contact after one without), per minute of episode;
- avoided: 1 - contacts / contacts of `none`, pooled over the episodes;
- task cost: 1 - task progress / progress of `none` (progress: the task clock at the end; a
  hold or retract stops it, a reverse turns it back);
- maneuvers: the share of steps off the task; peak and summed contact force (N);
- 95 % intervals: whole episodes resampled, the same draws for every controller of a scenario,
  so a difference between two controllers has its own (paired) interval: `vs_plan` is the plan
  controller's avoided share minus this one's; `of_oracle` this one's avoided share as a share
  of the oracle's (the ceiling: docs/architecture.md, Ceilings and floors), `cost_vs_oracle`
  its task cost minus the oracle's.
Tables: avoid.csv (test; one row per controller and scenario), avoid_sweep.csv (validation, one
row per setting); figure avoid_tradeoff.png (contacts avoided against task cost, validation).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dpm.avoid.choice import load_choice
from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import check_shapes, load_npz, save_csv, save_figure, save_json
from dpm.metrics import resample_weights

RUN_SHAPES: dict[str, tuple[int | str, ...]] = {
    "contact": ("S", "E", "T"),
    "contact_force": ("S", "E", "T"),
    "maneuver": ("S", "E", "T"),
    "final_phase": ("S", "E"),
    "setting": ("S",),
}
MINUTES_PER_STEP = 0.2 / 60.0  # 5 Hz


SWEEP_COLUMNS = ("controller", "setting", "avoided", "cost")


def load_sweep(path: str) -> Any:
    """avoid_sweep.csv of dpm avoid-tau, its columns checked."""
    import pandas as pd

    try:
        sweep = pd.read_csv(path)
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable CSV ({exc})") from None
    missing = [c for c in SWEEP_COLUMNS if c not in sweep.columns]
    if missing:
        raise InputError(f"{path}: not an avoid_sweep.csv (columns {missing} missing)")
    if sweep[["avoided", "cost"]].isna().to_numpy().any():
        raise InputError(f"{path}: a row without its avoided share or cost (a cut file?)")
    return sweep


def load_run(path: str) -> dict[str, np.ndarray]:
    run = load_npz(path, RUN_SHAPES)
    check_shapes(run, RUN_SHAPES, path)
    return run


def episode_measures(run: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Per setting and episode [S, E]: contacts (onsets), steps, task progress, maneuver share,
    maneuver starts, peak and summed force."""
    c = run["contact"].astype(bool)
    onsets = c & ~np.concatenate([np.zeros_like(c[..., :1]), c[..., :-1]], axis=-1)
    off = run["maneuver"] != 0
    starts = off & ~np.concatenate([np.zeros_like(off[..., :1]), off[..., :-1]], axis=-1)
    steps = c.shape[-1]
    return {
        "contacts": onsets.sum(-1).astype(np.float64),
        "minutes": np.full(c.shape[:2], steps * MINUTES_PER_STEP),
        "progress": run["final_phase"].astype(np.float64),
        "maneuver_steps": off.sum(-1).astype(np.float64),
        "starts": starts.sum(-1).astype(np.float64),
        "task_steps": (~off).sum(-1).astype(np.float64),
        "steps": np.full(c.shape[:2], float(steps)),
        "peak_force": run["contact_force"].max(-1).astype(np.float64),
        "force": run["contact_force"].sum(-1).astype(np.float64),
    }


def paired(m: dict[str, np.ndarray], base: dict[str, np.ndarray], w: np.ndarray) -> dict:
    """Avoided share and task cost of one setting ([E] measures) against `none` ([E]),
    point values and their bootstrap replicates (w [B, E] episode weights)."""
    ones = np.ones((1, w.shape[1]))
    out = {}
    for weights, tag in ((ones, "value"), (w, "boot")):
        base_c = weights @ base["contacts"]
        out[f"avoided_{tag}"] = 1.0 - (weights @ m["contacts"]) / np.where(
            base_c > 0, base_c, np.nan
        )
        out[f"cost_{tag}"] = 1.0 - (weights @ m["progress"]) / (weights @ base["progress"])
    return {k: (v[0] if k.endswith("value") else v) for k, v in out.items()}


def _interval(boot: np.ndarray, level: float) -> tuple[float, float]:
    boot = boot[np.isfinite(boot)]
    if not len(boot):
        return float("nan"), float("nan")
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def _ratio(a: float, b: float) -> float:
    return float(a / b) if np.isfinite(a) and np.isfinite(b) and b != 0 else float("nan")


def choose_tau(sweep: list[dict[str, float]], max_cost: float) -> float:
    """The setting with the most avoided at cost <= max_cost (ties: the cheaper), else the
    cheapest setting."""
    ok = [r for r in sweep if r["cost"] <= max_cost and np.isfinite(r["avoided"])]
    if ok:
        return max(ok, key=lambda r: (r["avoided"], -r["cost"]))["setting"]
    return min(sweep, key=lambda r: r["cost"])["setting"]


def matched_rate(sweep: list[dict[str, float]], cost: float) -> float:
    """The random rate whose cost is `cost`: linear between the swept rates (cost rises with
    the rate), clamped to the sweep's ends."""
    rows = sorted(sweep, key=lambda r: r["setting"])
    costs = np.maximum.accumulate([r["cost"] for r in rows])  # monotone for np.interp
    return float(np.interp(cost, costs, [r["setting"] for r in rows]))


def sweep_rows(runs: dict[str, dict], base: dict[str, np.ndarray]) -> list[dict[str, Any]]:
    """Validation rows: per controller and setting, avoided and cost (point values)."""
    ones = np.ones((1, base["contacts"].shape[-1]))
    rows = []
    for name, run in runs.items():
        m = episode_measures(run)
        for s, setting in enumerate(run["setting"]):
            one = {k: v[s] for k, v in m.items()}
            p = paired(one, {k: v[0] for k, v in base.items()}, ones)
            rows.append(
                {
                    "controller": name,
                    "scenario": str(run["scenario"]) if "scenario" in run else "",
                    "setting": float(setting),
                    "avoided": float(p["avoided_value"]),
                    "cost": float(p["cost_value"]),
                    "maneuvers": float(one["maneuver_steps"].sum() / one["steps"].sum()),
                }
            )
    return rows


def _runs(paths: list[str]) -> dict[str, dict[str, np.ndarray]]:
    out = {}
    for path in paths:
        run = load_run(path)
        out[str(run["controller"]) if "controller" in run else Path(path).parts[-3]] = run
    if "none" not in out:
        raise InputError(
            "--runs: the 'none' controller's run is needed (every share is paired with it)"
        )
    return out


def tau_main(args: argparse.Namespace) -> int:
    from dpm.provenance import Stage

    params = parse_params(args.params, "avoid_tau")
    runs = _runs(args.runs)
    base = episode_measures(runs["none"])
    rows = sweep_rows(runs, base)
    choice: dict[str, Any] = {}
    for name in ("vision", "sa", "plan", "ssm", "oracle"):
        mine = [r for r in rows if r["controller"] == name and np.isfinite(r["setting"])]
        if mine:
            choice[name] = choose_tau(mine, params["max_cost"])
    if "random" in runs:
        learned = [n for n in ("plan", "sa", "vision") if n in choice]
        ref = learned[0] if learned else next(iter(choice), None)
        mine = [r for r in rows if r["controller"] == "random"]
        target = (
            params["max_cost"]
            if ref is None
            else next(
                r["cost"] for r in rows if r["controller"] == ref and r["setting"] == choice[ref]
            )
        )
        choice["random"] = matched_rate(mine, target)
        choice["random_matches"] = ref
    with Stage("avoid_tau", params, inputs=args.runs, outputs=[args.out, args.sweep]):
        save_json(args.out, {**choice, "max_cost": params["max_cost"]})
        import pandas as pd

        save_csv(args.sweep, pd.DataFrame(rows))
    print(f"avoid-tau: {choice}")
    return 0


def table_rows(
    runs: dict[str, dict], scenario: str, name: str, bootstrap: dict, seed: int
) -> list[dict[str, Any]]:
    """avoid.csv's rows of one scenario (test runs, one setting each)."""
    base = {k: v[0] for k, v in episode_measures(runs["none"]).items()}
    n = len(base["contacts"])
    w = resample_weights(n, bootstrap["samples"], derive_seed(seed, "bootstrap", "avoid", scenario))
    level = bootstrap["level"]
    plan = (
        paired({k: v[0] for k, v in episode_measures(runs["plan"]).items()}, base, w)
        if "plan" in runs
        else None
    )
    oracle = (
        paired({k: v[0] for k, v in episode_measures(runs["oracle"]).items()}, base, w)
        if "oracle" in runs
        else None
    )
    rows = []
    for ctrl, run in runs.items():
        m = {k: v[0] for k, v in episode_measures(run).items()}
        p = paired(m, base, w)
        row = {
            "controller": ctrl,
            "scenario": name,
            "setting": float(run["setting"][0]),
            "episodes": n,
            "contacts": int(m["contacts"].sum()),
            "contacts_per_min": float(m["contacts"].sum() / m["minutes"].sum()),
            "avoided": p["avoided_value"],
            "avoided_lo": _interval(p["avoided_boot"], level)[0],
            "avoided_hi": _interval(p["avoided_boot"], level)[1],
            "task_cost": p["cost_value"],
            "task_cost_lo": _interval(p["cost_boot"], level)[0],
            "task_cost_hi": _interval(p["cost_boot"], level)[1],
            "maneuvers": float(m["maneuver_steps"].sum() / m["steps"].sum()),
            "peak_force": float(m["peak_force"].max()),
            "summed_force": float(m["force"].sum()),
        }
        if oracle is not None:  # the ceiling: a share of what it avoids, the cost above its
            with np.errstate(divide="ignore", invalid="ignore"):
                share = p["avoided_boot"] / oracle["avoided_boot"]
            row["of_oracle"] = _ratio(p["avoided_value"], oracle["avoided_value"])
            row["of_oracle_lo"], row["of_oracle_hi"] = _interval(share, level)
            row["cost_vs_oracle"] = p["cost_value"] - oracle["cost_value"]
            over = p["cost_boot"] - oracle["cost_boot"]
            row["cost_vs_oracle_lo"], row["cost_vs_oracle_hi"] = _interval(over, level)
        if plan is not None:
            diff = plan["avoided_boot"] - p["avoided_boot"]
            row["vs_plan"] = plan["avoided_value"] - p["avoided_value"]
            row["vs_plan_lo"], row["vs_plan_hi"] = _interval(diff, level)
        rows.append(row)
    return rows


def report_main(args: argparse.Namespace) -> int:
    import pandas as pd

    from dpm.provenance import Stage

    params = parse_params(args.params, "avoid_report")
    names = {slug: d["name"] for slug, d in params["scenarios"].items()}
    by_scenario: dict[str, list[str]] = {}
    for path in args.runs:
        by_scenario.setdefault(Path(path).parts[-2], []).append(path)
    rows = []
    for scenario, paths in by_scenario.items():
        rows += table_rows(
            _runs(paths), scenario, names.get(scenario, scenario), params["bootstrap"], args.seed
        )
    sweep = load_sweep(args.sweep)
    controllers = {Path(p).parts[-3] for p in args.runs}
    if lacking := sorted(controllers - set(sweep["controller"])):
        raise InputError(f"{args.sweep}: no validation rows of {lacking} (a cut file?)")
    choice = load_choice(args.choice)
    with Stage(
        "avoid_report",
        params,
        inputs=[*args.runs, args.sweep, args.choice],
        outputs=[args.table, args.figure],
        seeds={"seed": args.seed},
    ):
        save_csv(args.table, pd.DataFrame(rows))  # the same rows the figure's test points take
        from dpm.avoid.figure import tradeoff

        table = pd.DataFrame(rows)
        # the validation scenario's test runs (avoid.scenario: the sweep's own)
        main = str(sweep["scenario"].iloc[0]) if "scenario" in sweep else next(iter(by_scenario))
        name = names.get(main, main)
        test = table[table["scenario"] == name] if "scenario" in table else None
        save_figure(args.figure, tradeoff(sweep, choice, params["max_cost"], test, name))
    return 0
