"""`dpm avoid-models`: the closed loop's PAMs scored as the bar tables score a model (§4.1.2),
on the varied episodes they act on, beside the constant-policy models of the same configuration.

Each model's threshold is the MCC-optimal one on the varied validation episodes (DDM labels),
applied to the varied test episodes: MCC with its 95 % interval (whole episodes resampled), AUC;
the thesis' protocol (threshold chosen on the test set itself) beside it. Rows: the roles vision,
sa, plan (trained on varied episodes) and `constant/<configuration>` (the bar experiment's
model, trained on the periodic task alone).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import load_npz, save_csv
from dpm.metrics import best_threshold, group_counts, intervals, resample_weights, summary
from dpm.provenance import Stage

PRED_SHAPES: dict[str, tuple[int | str, ...]] = {
    "prob": ("N", "K"),
    "label": ("N", "K"),
    "episode": ("N",),
}


def _pairs(paths: list[str]) -> dict[str, dict[str, str]]:
    """{model: {split: path}} from .../predictions/<model...>/<scenario>/<split>.npz."""
    out: dict[str, dict[str, str]] = {}
    for path in paths:
        parts = Path(path).parts
        i = parts.index("predictions")
        model = "/".join(parts[i + 1 : -2])
        out.setdefault(model, {})[Path(path).stem] = path
    for model, splits in out.items():
        if set(splits) != {"val", "test"}:
            raise InputError(
                f"--predictions: {model} needs a val and a test file, has {sorted(splits)}"
            )
    return out


def row(model: str, val: dict, test: dict, bootstrap: dict, seed: int) -> dict[str, Any]:
    threshold, _ = best_threshold(val["label"].astype(bool), val["prob"])
    y, p = test["label"].astype(bool), test["prob"]
    at_val = summary(y, p, threshold)
    episodes = np.unique(test["episode"], return_inverse=True)[1]
    counts = group_counts(y, p, threshold, episodes, int(episodes.max()) + 1)
    w = resample_weights(
        len(counts), bootstrap["samples"], derive_seed(seed, "bootstrap", "avoid", model)
    )
    lo, hi = intervals(counts, w, bootstrap["level"])["MCC"]
    constant = model.startswith("constant/")
    return {
        "model": model,
        "configuration": str(test["config"]) if "config" in test else model,
        "trained_on": "constant" if constant else "varied",
        "plan_steps": int(test["plan_steps"]) if "plan_steps" in test else 1,  # the model's m
        "MCC_test": at_val["MCC"],
        "MCC_test_lo": lo,
        "MCC_test_hi": hi,
        "AUC_test": at_val["AUC"],
        "threshold_val": threshold,
        "MCC_test_set_threshold": summary(y, p)["MCC"],
    }


def main(args: argparse.Namespace) -> int:
    import pandas as pd

    params = parse_params(args.params, "avoid_models")
    rows = []
    for model, splits in _pairs(args.predictions).items():
        val, test = (load_npz(splits[s], PRED_SHAPES) for s in ("val", "test"))
        rows.append(row(model, val, test, params["bootstrap"], args.seed))
    with Stage(
        "avoid_models",
        params,
        inputs=args.predictions,
        outputs=[args.table],
        seeds={"seed": args.seed},
    ):
        save_csv(args.table, pd.DataFrame(rows))
    return 0
