"""Stage simulate (§4.1, Fig. 4.1 / 4.4): episodes of the periodic policy while bars hit the arm.

`dpm simulate --scenario S --split X --out results/data/S/X.npz`: states, actions, depth and
grayscale frames of the fixed camera, and the simulator's contact truth (docs/architecture.md).
"""

from __future__ import annotations

import argparse

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import save_figure, save_npz
from dpm.provenance import Stage
from dpm.scenarios import splits
from dpm.simulate.episode import simulate
from dpm.simulate.policy import nominal_rollout, policy_actions

__all__ = ["main", "nominal_rollout", "policy_actions", "simulate"]


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "simulate")
    definition = params["scenario"]
    if args.scenario != definition["slug"]:
        raise InputError(
            f"--scenario: '{args.scenario}', but --params defines scenario '{definition['slug']}'"
        )
    known = splits({args.scenario: definition}, args.scenario)
    if args.split not in known:
        raise InputError(
            f"--split: '{args.split}' is not a split of '{args.scenario}' (one of {known})"
        )
    outputs = [args.out] + ([args.figure] if getattr(args, "figure", None) else [])
    with Stage("simulate", params, inputs=[], outputs=outputs, seeds={"seed": args.seed}):
        arrays = simulate(params, args.scenario, args.split, args.seed)
        save_npz(args.out, arrays)
        if len(outputs) > 1:
            from dpm.simulate.figure import scene_figure

            save_figure(args.figure, scene_figure(arrays, definition["name"]))
    return 0
