"""`dpm label-threshold` and `dpm label`: the perturbation threshold from nominal data, then
MC-dropout perturbation scores and self-supervised labels of one split (§3.1).

Step t of an episode compares the DDM's prediction from (s_t, a_t) with the measured s_t+1
(Eq. 3.3); both score variants of Eq. 3.4 are computed. The binary label is "score above a
threshold fixed from nominal data only": the `label.quantile` quantile of the same score on the
held-out babbling triplets (obstacle-free, so perturbation-free by construction). That
threshold depends on the DDM and the babbling only, so `dpm label-threshold` computes it once
(results/labels/thresholds.json) for every split's `dpm label`, which then need not repeat its
4000 x T MC passes. The simulator's contact truth is never read here.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dpm.config import derive_seed, parse_params
from dpm.ddm.model import DDM, Normalisation, load_ddm
from dpm.ddm.train import BABBLE_SHAPES
from dpm.errors import InputError
from dpm.io import load_json, load_npz, save_json, save_npz
from dpm.label.score import VARIANTS, nominal_threshold, prediction_error, scores
from dpm.provenance import Stage

DATA_SHAPES: dict[str, tuple[int | str, ...]] = {"states": ("E", "T", 28), "actions": ("E", "T", 7)}


def babble_thresholds(
    model: DDM,
    norm: Normalisation,
    babble: dict[str, np.ndarray],
    params: dict[str, Any],
    mc_seed: int,
) -> dict[str, float]:
    """Per variant: the `quantile` of the score on held-out babbling (nominal data only);
    mc_seed seeds the MC passes (`dpm label-threshold`: derive_seed(seed, "label", "babble_val")).
    """
    val = babble["val"].astype(bool)
    delta, var, _ = prediction_error(
        model,
        norm,
        babble["states"][val],
        babble["actions"][val],
        babble["next_states"][val],
        params["mc_passes"],
        mc_seed,
    )
    return {v: nominal_threshold(s, params["quantile"]) for v, s in scores(delta, var).items()}


def label_episodes(
    model: DDM,
    norm: Normalisation,
    states: np.ndarray,
    actions: np.ndarray,
    thresholds: dict[str, float],
    params: dict[str, Any],
    seed: int,
) -> dict[str, np.ndarray]:
    """Scores, labels and moments for [E, T] episodes; the last step (no successor) gets 0/False."""
    n_ep, n_t, dim = states.shape
    s = states[:, :-1].reshape(-1, dim)
    a = actions[:, :-1].reshape(-1, actions.shape[-1])
    s1 = states[:, 1:].reshape(-1, dim)
    delta, var, mean = prediction_error(model, norm, s, a, s1, params["mc_passes"], seed)
    out: dict[str, np.ndarray] = {}

    def grid(x: np.ndarray, fill: float | bool = 0.0) -> np.ndarray:
        full = np.full((n_ep, n_t, *x.shape[1:]), fill, dtype=x.dtype)
        full[:, :-1] = x.reshape(n_ep, n_t - 1, *x.shape[1:])
        return full

    for variant, score in scores(delta, var).items():
        out[f"score_{variant}"] = grid(score)
        out[f"label_{variant}"] = grid(score > thresholds[variant], False)
    out["score"] = out[f"score_{params['score']}"]
    out["label"] = out[f"label_{params['score']}"]
    # Moments in state units (predicted s_t+1 and its variance), for plots and the audit; the
    # scores themselves live in standardised units (score.py).
    y_mean = norm.y_mean.astype(np.float64)
    y_std = norm.y_std.astype(np.float64)
    out["mean"] = grid((s + y_mean + y_std * mean).astype(np.float32))
    out["var"] = grid((var * y_std**2).astype(np.float32))
    out["delta"] = grid(delta.astype(np.float32))
    return out


# What a thresholds file must agree on with the `dpm label` run that uses it.
THRESHOLD_PARAMS = ("quantile", "mc_passes")


def threshold_main(args: argparse.Namespace) -> int:
    """`dpm label-threshold`: per score variant, the nominal threshold -> thresholds.json."""
    params = parse_params(args.params, "label_threshold")
    torch.set_num_threads(getattr(args, "threads", 1))
    model, norm, _ = load_ddm(args.ddm)
    babble = load_npz(args.babble, BABBLE_SHAPES)
    mc = derive_seed(args.seed, "label", "babble_val")
    with Stage(
        "label_threshold",
        params,
        inputs=[args.ddm, args.babble],
        outputs=[args.out],
        seeds={"seed": args.seed, "mc": mc},
    ):
        thresholds = babble_thresholds(model, norm, babble, params, mc)
        save_json(
            args.out,
            {
                "thresholds": thresholds,
                **{k: params[k] for k in THRESHOLD_PARAMS},
                "n_babble_val": int(babble["val"].astype(bool).sum()),
            },
        )
    print(f"label-threshold: {thresholds} (quantile {params['quantile']} of held-out babbling)")
    return 0


def load_thresholds(path: str, params: dict[str, Any]) -> dict[str, float]:
    """The per-variant thresholds of `dpm label-threshold`, checked against this run's params."""
    obj = load_json(path)
    got = obj.get("thresholds") if isinstance(obj, dict) else None
    if not isinstance(got, dict) or any(
        not isinstance(got.get(v), (int, float)) or not np.isfinite(got[v]) for v in VARIANTS
    ):
        raise InputError(f"{path}: needs 'thresholds' with a finite number for {list(VARIANTS)}")
    for key in THRESHOLD_PARAMS:
        if obj.get(key) != params[key]:
            raise InputError(
                f"{path}: made with label.{key} = {obj.get(key)}, this run has {params[key]}"
            )
    return {v: float(got[v]) for v in VARIANTS}


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "label")
    torch.set_num_threads(getattr(args, "threads", 1))
    thresholds = load_thresholds(args.thresholds, params)
    model, norm, _ = load_ddm(args.ddm)
    data = load_npz(args.data, DATA_SHAPES)
    scenario = str(data["scenario"]) if "scenario" in data else Path(args.data).parent.name
    split = Path(args.data).stem
    seed = derive_seed(args.seed, "label", scenario, split)
    with Stage(
        "label",
        params,
        inputs=[args.ddm, args.thresholds, args.data],
        outputs=[args.out],
        seeds={"seed": args.seed, "mc": seed},
    ):
        out = label_episodes(model, norm, data["states"], data["actions"], thresholds, params, seed)
        for v in VARIANTS:
            out[f"threshold_{v}"] = np.float64(thresholds[v])
        out["threshold"] = np.float64(thresholds[params["score"]])
        out["score_variant"] = np.array(params["score"])
        out["scenario"] = np.array(scenario)
        out["split"] = np.array(split)
        save_npz(args.out, out)
    rate = {v: float(out[f"label_{v}"].mean()) for v in VARIANTS}
    print(f"label {scenario}/{split}: thresholds {thresholds}, positive rate {rate}")
    return 0
