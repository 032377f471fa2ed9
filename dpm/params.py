"""What a rule passes a stage: exactly the config keys the stage declares (dpm/stages.py).

`stage_params(config, stage)` is what the bar experiment's rules pass; the HRI rules run the
shared stages with the keys of `hri.label` / `hri.pam` set in place of their sections'
(`hri=True`), the closed loop's with its varied policy, its plan role and each controller's own
keys (avoid_stage_params), the learning curve's with its points' epochs (curve_stage_params).
`dpm audit` checks every sidecar against the same functions.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

from dpm.scenarios import catalogue
from dpm.stages import STAGES


def stage_params(
    config: Mapping[str, Any], stage: str, scenario: str | None = None, hri: bool = False
) -> dict[str, Any]:
    """The part of `config` that `stage` reads: its section's keys in STAGES[stage].reads that
    the config sets (an optional key left out stays out; `("*",)`: the whole section), plus the
    scenario definitions it reads (`scenario`: the one it runs). `hri`: a shared stage as the HRI
    rules run it, with the keys `hri.label` / `hri.pam` set in place of its section's."""
    spec = STAGES[stage]
    if spec.section is None:
        return {}
    section = config[spec.section]
    if spec.reads == ("*",):
        out = dict(section)
    else:
        out = {k: section[k] for k in spec.reads if k in section}
    if hri and spec.section != "hri":
        out.update(config.get("hri", {}).get(spec.section, {}))
    if spec.scenarios == "one":
        if scenario not in config["scenarios"]:
            raise KeyError(f"{stage} runs one scenario: '{scenario}' is not in config scenarios")
        out["scenario"] = {"slug": scenario, **config["scenarios"][scenario]}
    elif spec.scenarios == "all":
        out["scenarios"] = catalogue(config["scenarios"])
    for dotted in spec.borrows:
        section_name, key = dotted.split(".")
        out[dotted] = config[section_name][key]
    return out


AVOID_ROLES = ("vision", "sa", "plan")  # the closed loop's PAMs (dpm/avoid/controllers.py)
# What each controller's `dpm avoid` run reads beyond the episodes' keys (steps, episodes,
# test_scenarios, the scenario, simulate.bar_speed): a key reruns only the controllers it steers.
AVOID_READS: dict[str, tuple[str, ...]] = {
    "none": (),
    "reactive": ("fixed", "label.mc_passes", "label.quantile", "label.score"),
    "random": ("random_rates", "candidates"),
    "ssm": ("ssm_distances", "horizon", "candidates"),
    "vision": ("taus", "horizon", "fixed", "stream"),
    "sa": ("taus", "horizon", "candidates", "rule", "lambdas", "stream"),
    "plan": ("taus", "horizon", "candidates", "rule", "lambdas", "stream"),
    "oracle": ("horizon", "candidates", "rule", "lambdas"),
}
# (avoid.study, the minimum episodes, is checked where the workflow is planned, dpm.workflow:
# no run's output depends on it, so no run reads it)
AVOID_EPISODES = (
    "steps",
    "episodes",
    "test_scenarios",
    "scenario",
    "simulate.bar_speed",
    "test_seed",
)


ROUND = re.compile(r"^(plan)-r([1-9]\d*)$")  # a DAgger-style round's plan model: plan-r{r}
BRANCH_LOOP_KEYS = ("horizon", "rule", "stream")  # what branching under the controller adds


def round_base(name: str) -> str:
    """A round's plan model or run (plan-r{r}) -> its role, plan; other names unchanged."""
    match = ROUND.match(name)
    return match[1] if match else name


def avoid_stage_params(
    config: Mapping[str, Any], stage: str, scenario: str | None = None, role: str | None = None
) -> dict[str, Any]:
    """What a closed-loop rule (avoid.smk) passes where it differs from the bar experiment's:
    simulate under the varied policy with `avoid.maneuvers`; train_pam of a role (vision, sa,
    plan, or a round's plan-r{r}) with that role's overlay `avoid.pam.<role>` (the plan model's
    plan_steps); `avoid` (role: the controller) only the keys that controller reads
    (AVOID_READS); avoid_branch of the varied policy without the controller's keys, and of a
    DAgger-style round (role `dagger`) with them and `avoid.dagger`'s episodes and rate as its
    branches. Other stages: stage_params."""
    params = stage_params(config, stage, scenario)
    avoid = config["avoid"]
    role = round_base(role) if role is not None else None
    if stage == "avoid_branch":
        if role == "dagger":
            d = avoid["dagger"]
            params["branches"] = {"episodes": d["episodes"], "rate": d["rate"]}
        else:
            params = {k: v for k, v in params.items() if k not in BRANCH_LOOP_KEYS}
    elif stage == "avoid" and role is not None:
        keep = {*AVOID_EPISODES, *AVOID_READS[role]}
        params = {k: v for k, v in params.items() if k in keep}
    elif stage == "simulate":
        params.update(policy="varied", maneuvers=avoid["maneuvers"], episodes=avoid["data"])
        # the scenario's own episode counts are the bar experiment's: the closed loop's rule;
        # its varied episodes have every split wherever the bar experiment tests only
        # (a training scenario of avoid.train_scenarios that the bar PAMs do not train on)
        definition = {k: v for k, v in params["scenario"].items() if k != "episodes"}
        params["scenario"] = {**definition, "train": True}
    elif stage == "train_pam" and role is not None:
        params.update(avoid.get("pam", {}).get(role, {}))
    return params


CURVE_POINT = re.compile(r"^n(\d+)_s(\d+)$")  # a learning-curve point's name: n{subjects}_s{steps}


def curve_epochs(curve: Mapping[str, Any], n: int, s: int, window: int, horizons: int) -> int:
    """Epochs that show a learning-curve model (n subjects of s steps) about `hri.curve.samples`
    training samples, within [1, max_epochs] (dpm/hri/curve.py)."""
    per_epoch = n * max(s - window - horizons, 1)
    return int(min(curve["max_epochs"], max(1, -(-curve["samples"] // per_epoch))))


def curve_stage_params(
    config: Mapping[str, Any], stage: str, point: tuple[int, int] | None = None
) -> dict[str, Any]:
    """What a learning-curve rule (hri_curve.smk) passes where it differs from the HRI rules':
    simulate_hri with the curve's extra subjects counted and its session length; train_pam
    with the epochs of `point` (n subjects, s steps). Other stages: stage_params(hri=True)."""
    hri, curve = config["hri"], config["hri"]["curve"]
    params = stage_params(config, stage, hri=stage != "simulate_hri")
    if stage == "simulate_hri":
        extra = max(0, max(curve["subjects"]) - hri["folds"]["train"])
        params.update(subjects=hri["subjects"] + extra, steps=curve["steps"])
    elif stage == "train_pam" and point is not None:
        params["epochs"] = curve_epochs(curve, *point, params["window"], params["horizons"])
    return params
