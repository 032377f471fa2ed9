"""DDM label F1 on `simulate.policy: varied` episodes, without the workflow (docs/results.md,
"Varied behaviour: the labels"): the episodes of configs/varied.yaml simulated physics only
(the labels read states and actions, no frames), labelled with the DDM and thresholds of a
finished quick run (`--results`, default results/: babble, DDM and thresholds do not depend on
the policy), scored as `dpm label-report` scores them.

    python -m bench.varied_labels --results results
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from dpm.config import derive_seed, load_config
from dpm.ddm.model import load_ddm
from dpm.io import load_json
from dpm.label.report import dilate, match_counts, prf
from dpm.label.stage import label_episodes
from dpm.params import stage_params
from dpm.scenarios import splits
from dpm.simulate import simulate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--results", default="results")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(["configs/varied.yaml"])
    assert cfg is not None
    lab, tol = stage_params(cfg, "label"), cfg["label"]["tolerance"]
    model, norm, _ = load_ddm(f"{args.results}/models/ddm.safetensors")
    thr = load_json(f"{args.results}/labels/thresholds.json")["thresholds"]
    total = dict.fromkeys(("labels", "labels_matched", "contacts", "contacts_matched"), 0)
    false, free = np.zeros(4), np.zeros(4)
    for sc in cfg["scenarios"]:
        for split in splits(cfg["scenarios"], sc):
            d = simulate(stage_params(cfg, "simulate", sc), sc, split, cfg["seed"], render=False)
            seed = derive_seed(cfg["seed"], "label", sc, split)
            out = label_episodes(model, norm, d["states"], d["actions"], thr, lab, seed)
            c = match_counts(out["label"], d["contact"], tol)
            total = {k: total[k] + c[k] for k in total}
            label, man = out["label"][:, :-1], d["maneuver"][:, :-1]
            away = ~dilate(d["contact"][:, :-1], tol)
            for k in range(4):
                false[k] += (label & away & (man == k)).sum()
                free[k] += (away & (man == k)).sum()
            share = np.bincount(d["maneuver"].ravel(), minlength=4) / d["maneuver"].size
            progress = d["task_phase"][:, -1].mean() / (d["task_phase"].shape[1] - 1)
            f = {k: round(v, 3) for k, v in prf(c).items()}
            print(sc, split, len(d["states"]), f, "task/hold/retract/reverse", np.round(share, 3),
                  "progress", round(float(progress), 2), flush=True)
    print("all", {k: round(v, 3) for k, v in prf(total).items()}, total)
    rate = np.round(false / free, 4)
    print("false labels per contact-free step, task/hold/retract/reverse", rate)


if __name__ == "__main__":
    main()
