"""`dpm avoid`: closed-loop episodes of one controller on one scenario split (thesis ch. 5).

    dpm avoid --params P --seed S --controller plan --scenario bar1_cw --split val \\
        --model results/avoid/models/plan.safetensors --out results/avoid/runs/plan/bar1_cw/val.npz

On the validation split a learned controller runs once per tau of `avoid.taus` (with
`avoid.rule: cost_aware`, per lambda of `avoid.lambdas`; the oracle too), random once per rate
of `avoid.random_rates`, ssm once per distance of `avoid.ssm_distances`; on a test split once,
at the setting `dpm avoid-tau` chose on validation (--choice). Test episodes' bars are drawn
from derive_seed(seed, "avoid", scenario, "test", e), or, where `avoid.test_seed` is set (a
study's sealed episodes), from derive_seed(seed, "avoid", "study", test_seed, scenario, e).
The file holds every setting's episodes: arrays [S, E, T, ...] with `setting` [S] (tau, lambda,
rate or distance; NaN for controllers without one) and `candidates` [C] (the names the risk
columns and `chosen` refer to, plans.catalogue). Decision latency is printed to the
log, not stored: timings differ from run to run and artifacts do not.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np

from dpm.avoid.choice import load_choice
from dpm.avoid.controllers import (
    CONTROLLERS,
    LEARNED,
    Oracle,
    Random,
    Reactive,
    Rule,
    Task,
    check_lambda,
    check_tau,
    learned,
    load_stream,
)
from dpm.avoid.episode import World, run
from dpm.avoid.plans import catalogue
from dpm.avoid.ssm import SSM, check_distance, check_offers
from dpm.avoid.study import (
    check_study,
    episode_seed,
    rule_of,
    stream_of,
    swept,
    test_episodes,
)
from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import save_npz
from dpm.provenance import Stage

CHECKS = {"taus": check_tau, "lambdas": check_lambda, "ssm_distances": check_distance}


def settings(controller: str, split: str, params: dict[str, Any], choice: dict | None) -> list:
    """The taus or lambdas (learned, oracle), rates (random), distances (ssm) or [NaN] this
    run sweeps."""
    key = swept(controller, params)
    if key is None:
        return [float("nan")]
    if split != "val":
        if choice is None or controller not in choice:
            raise InputError(
                f"--choice: a {split} run of '{controller}' needs its validation choice"
            )
        return [float(choice[controller])]
    if key not in params:
        raise InputError(f"config key 'avoid.{key}': the '{controller}' controller sweeps it")
    check = CHECKS.get(key, float)
    return [check(v) for v in params[key]]


def controller_for(
    name: str, setting: float, params: dict[str, Any], args: argparse.Namespace, stream: Any
) -> Any:
    if name == "none":
        return Task()
    rule = None
    if rule_of(params) == "cost_aware" and name in ("oracle", "sa", "plan"):
        rule = Rule("cost_aware", setting, params["steps"])
    if name == "oracle":
        return Oracle(params["horizon"], rule)
    if name == "ssm":
        check_offers(catalogue(params.get("candidates", {})))
        return SSM(setting, params["horizon"])
    if name == "random":
        return Random(setting, derive_seed(args.seed, "avoid", "random", args.scenario, args.split))
    if name == "reactive":
        return Reactive(params["fixed"], 1, load_detector(args, params), args.seed)
    horizon, fixed = params["horizon"], params.get("fixed")
    return learned(name, stream, setting, horizon, fixed, rule_of(params), params["steps"])


def load_detector(args: argparse.Namespace, params: dict[str, Any]) -> tuple:
    """The DDM as `dpm label` uses it: model, normalisation, threshold, MC passes, score."""
    from dpm.ddm.model import load_ddm
    from dpm.label.score import score_bound, score_thesis
    from dpm.label.stage import load_thresholds

    if args.ddm is None or args.thresholds is None:
        raise InputError("--ddm / --thresholds: the 'reactive' controller needs the DDM")
    missing = [k for k in ("mc_passes", "quantile", "score") if f"label.{k}" not in params]
    if missing:
        raise InputError(f"--params: the 'reactive' controller needs label.{missing[0]}")
    label = {k: params[f"label.{k}"] for k in ("mc_passes", "quantile", "score")}
    thresholds = load_thresholds(args.thresholds, label)
    model, norm, _ = load_ddm(args.ddm)
    score = score_bound if label["score"] == "bound" else score_thesis
    return model, norm, thresholds[label["score"]], label["mc_passes"], score


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "avoid")
    check_study(params)
    if args.controller not in CONTROLLERS:
        raise InputError(
            f"--controller: '{args.controller}' is not one of {', '.join(CONTROLLERS)}"
        )
    if args.controller in (*LEARNED, "reactive"):  # torch only where a network runs
        import torch

        torch.set_num_threads(getattr(args, "threads", 1))
    definition = params["scenario"]
    n_episodes = episodes_of(params, args.scenario, args.split)
    choice = load_choice(args.choice) if getattr(args, "choice", None) else None
    values = settings(args.controller, args.split, params, choice)
    stream = None
    if args.controller in LEARNED:
        mode = stream_of(params)
        stream = load_stream(args.model, args.controller, args.controller == "plan", mode)
    resolution = stream.header["config"]["resolution"] if stream is not None else None
    speeds = [b.get("speed", params["simulate.bar_speed"]) for b in definition["bars"]]
    horizon = params.get("horizon", 0)  # what each controller reads: dpm.params.AVOID_READS
    length = max(stream.plan_steps if stream is not None else 1, horizon + 1)
    inputs = [p for p in (args.model, args.ddm, args.thresholds, args.choice) if p]
    with Stage("avoid", params, inputs=inputs, outputs=[args.out], seeds={"seed": args.seed}):
        world = World(definition, resolution)
        runs, latency = [], []
        try:
            for value in values:
                ctrl = controller_for(args.controller, value, params, args, stream)
                eps = []
                for e in range(n_episodes):
                    seed = episode_seed(args.seed, params, args.scenario, args.split, e)
                    ep, lat = run(
                        world,
                        ctrl,
                        e,
                        params["steps"],
                        speeds,
                        seed,
                        params.get("candidates", {}),
                        length,
                    )
                    eps.append(ep)
                    latency += lat
                runs.append({k: np.stack([ep[k] for ep in eps]) for k in eps[0]})
        finally:
            world.close()
        arrays = {k: np.stack([r[k] for r in runs]) for k in runs[0]}
        arrays.update(
            setting=np.asarray(values, np.float64),
            candidates=np.array(catalogue(params.get("candidates", {}))),
            controller=np.array(args.controller),
            scenario=np.array(args.scenario),
            split=np.array(args.split),
        )
        save_npz(args.out, arrays)
    ms = 1000 * np.asarray(latency)
    print(
        f"avoid {args.controller} {args.scenario}/{args.split}: {len(values)} setting(s) x "
        f"{n_episodes} episodes; decision latency median {np.median(ms):.2f} ms, "
        f"95th percentile {np.percentile(ms, 95):.2f} ms",
        file=sys.stderr,
    )
    return 0


def episodes_of(params: dict[str, Any], scenario: str, split: str) -> int:
    if split == "val":
        return int(params["episodes"]["val"])
    if split != "test" or scenario not in params["test_scenarios"]:
        raise InputError(
            f"--scenario/--split: {scenario}/{split} is not a closed-loop split (avoid.episodes:"
            f" val, or test of {', '.join(params['test_scenarios'])})"
        )
    return test_episodes(params["episodes"], scenario)
