"""The closed loop's ceiling for a candidate set: the oracle against the uncontrolled arm.

    python -m bench.avoid_ceiling --candidates '{"hold": 1, "retract": 2, "reverse": 3}' \\
        [--scenario bar1_cw] [--split val] [--episodes 8] [--horizon 6] [--lam L]

The oracle (MuJoCo rollouts of every candidate offered; the first-safe rule, the cheapest safe
candidate, or with --lam the cost-aware rule at that lambda) and `none` on the closed loop's
episodes of config.yaml's seed (the development episodes, derive_seed(seed, "avoid", scenario,
split, e)), without the workflow: per episode the contact onsets and the task clock at the end,
then the avoided share, the task cost and the candidates the oracle took (control steps). What
`configs/avoid_ceiling.yaml` measures for one set, here for any subset (docs/results.md, The
closed loop: cheap escapes).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter

import numpy as np

from dpm.avoid.controllers import Oracle, Rule, Task
from dpm.avoid.episode import World, run
from dpm.avoid.plans import catalogue
from dpm.config import derive_seed, load_config


def onsets(contact: np.ndarray) -> int:
    return int((contact & ~np.r_[False, contact[:-1]]).sum())


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--candidates", required=True, help="avoid.candidates as JSON")
    p.add_argument("--scenario", default="bar1_cw")
    p.add_argument("--split", default="val", choices=["val", "test"])
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--horizon", type=int, default=6)
    p.add_argument("--lam", type=float, default=None, help="the cost-aware rule's lambda")
    args = p.parse_args()
    config = load_config(["config.yaml"])
    spec = json.loads(args.candidates)
    names = catalogue(spec)
    definition = config["scenarios"][args.scenario]
    speeds = [b.get("speed", config["simulate"]["bar_speed"]) for b in definition["bars"]]
    steps, seed = config["avoid"]["steps"], config["seed"]
    rule = Rule("cost_aware", args.lam, steps) if args.lam is not None else None
    world = World(definition, None)
    out: dict[str, dict] = {}
    try:
        for name, ctrl in (("none", Task()), ("oracle", Oracle(args.horizon, rule))):
            t0, contacts, phases, taken = time.perf_counter(), [], [], Counter()
            for e in range(args.episodes):
                s = derive_seed(seed, "avoid", args.scenario, args.split, e)
                ep, _ = run(world, ctrl, e, steps, speeds, s, spec, args.horizon + 1)
                contacts.append(onsets(ep["contact"]))
                phases.append(float(ep["final_phase"]))
                taken.update(names[i] for i in ep["chosen"])
            out[name] = {"contacts": contacts, "phases": phases, "taken": dict(taken)}
            print(f"{name}: onsets {contacts}, clock {phases}, {time.perf_counter() - t0:.0f} s")
    finally:
        world.close()
    none, oracle = out["none"], out["oracle"]
    avoided = 1 - sum(oracle["contacts"]) / max(sum(none["contacts"]), 1)
    cost = 1 - sum(oracle["phases"]) / sum(none["phases"])
    print(
        f"oracle, {args.scenario} {args.split}, {args.episodes} episodes, h {args.horizon}, "
        f"{f'lambda {args.lam:g}' if args.lam is not None else 'first-safe'}: "
        f"{sum(none['contacts'])} contacts without control, avoided {100 * avoided:.1f} %, "
        f"task cost {100 * cost:.2f} %; steps by candidate {oracle['taken']}"
    )


if __name__ == "__main__":
    main()
