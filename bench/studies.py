"""Two training studies behind docs/performance.md; minutes each, never in the tests.

    python -m bench.studies sequence DIR   # why sequence mode loses MCC
    python -m bench.studies epochs DIR     # what a shorter quick profile would cost

DIR is a project that ran the quick profile's bar1_cw data and labels (e.g. a `make run` clone).
Both train with `dpm.pam.train.train` on that data (same seeds as `dpm train-pam`) and score on
bar1_cw test like bench.train.mcc; results go to bench/results/study_<name>.json and stdout.

`sequence` scores every model on j+1-frame windows from a zero state, the way window models are
scored (model selection too), so that only the training protocol differs: L = j+1 = 10 is
window mode exactly (chunks of one scored step), L = 12 scores three consecutive steps a chunk.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import dpm.pam.inference as inference
from bench import train

FAST = {"implementation": "fast", "precision": "bf16"}
STUDIES: dict[str, dict[str, dict[str, Any]]] = {
    "sequence": {
        "window": {**FAST, "mode": "window"},
        "sequence L=10": {**FAST, "mode": "sequence", "sequence_length": 10},
        "sequence L=12": {**FAST, "mode": "sequence", "sequence_length": 12},
        "sequence L=20": {**FAST, "mode": "sequence", "sequence_length": 20},
        # 32 chunks (96 scored steps) a gradient step instead of 11: a third of the steps
        "sequence L=12, 32 chunks a step": {
            **FAST,
            "mode": "sequence",
            "sequence_length": 12,
            "batch_size": 96,
        },
        "sequence L=12, 32 chunks a step, 3x epochs": {
            **FAST,
            "mode": "sequence",
            "sequence_length": 12,
            "batch_size": 96,
            "epochs_factor": 3,
        },
    },
    "epochs": {
        "6 epochs (quick profile)": {**FAST, "mode": "window"},
        "4 epochs": {**FAST, "mode": "window", "epochs": 4},
        "4 epochs, lr 2e-3": {**FAST, "mode": "window", "epochs": 4, "lr": 0.002},
    },
}
CONFIGS = {"sequence": ("ConvLSTM-SA-D",), "epochs": ("ConvLSTM-SA-D", "ConvGRU-SA-F")}
SEEDS = {"sequence": (0,), "epochs": (0, 1)}


def _window_scoring() -> None:
    """Score (and select) every model on windows, whatever mode trained it."""
    window = inference._window_logits
    inference._logits = lambda model, header, samples, bs: window(model, header, samples, bs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", choices=sorted(STUDIES))
    ap.add_argument("project", type=Path)
    args = ap.parse_args()
    if args.study == "sequence":
        _window_scoring()
    train.VARIANTS.update(STUDIES[args.study])
    runs: list[dict[str, Any]] = []
    for name in CONFIGS[args.study]:
        res = train.mcc(args.project.resolve(), name, SEEDS[args.study], tuple(STUDIES[args.study]))
        runs += [{"config": name, **r} for r in res["runs"]]
    out = Path(__file__).parent / "results" / f"study_{args.study}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"study": args.study, "runs": runs}, indent=1))
    keys = ("config", "variant", "seed", "best_epoch", "train_cpu_s", "mcc", "mcc_val_threshold")
    for r in runs:
        print({k: round(r[k], 3) if isinstance(r[k], float) else r[k] for k in keys})


if __name__ == "__main__":
    main()
