"""The HRI labels' F1 against the simulator's contact truth, on the train and validation subjects
only, for candidate `hri` settings and label quantiles (how docs/results.md chose hri.timing,
hri.people.push_depth and hri.label.quantile; the test subjects are never simulated here).

Each candidate is an `hri` overlay in JSON on config.yaml (plus `--configfile`s); the subjects are
simulated without frames, labelled with the workflow's DDM (`results/models/ddm.safetensors`)
at the thresholds that `dpm label-threshold` computes from `results/data/babble.npz` for each
quantile, and scored as hri_labels.csv scores them (dpm/label/report.py, +-1 step). Needs a
finished babble and train_ddm in the current folder.

    python -m bench.hri_labels '{}' '{"timing": {"hold_s": [0.1, 0.2]}}' --quantiles 0.995 0.98
"""

from __future__ import annotations

import argparse
import copy
import json

import numpy as np

from dpm.config import derive_seed, load_config, merge
from dpm.ddm.model import load_ddm
from dpm.ddm.train import BABBLE_SHAPES
from dpm.hri.episode import simulate_subject
from dpm.hri.folds import assign
from dpm.io import load_npz
from dpm.label.report import match_counts, prf
from dpm.label.stage import babble_thresholds, label_episodes

COUNTS = ("labels", "labels_matched", "contacts", "contacts_matched")


def runs_of(contact: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each run of contact steps."""
    edges = np.flatnonzero(np.diff(np.r_[0, contact.astype(int), 0]))
    return list(zip(edges[::2], edges[1::2], strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("overlays", nargs="+", help="hri overlays, JSON")
    ap.add_argument("--quantiles", nargs="+", type=float, default=[0.995])
    ap.add_argument("--configfile", nargs="*", default=[])
    args = ap.parse_args()
    config = load_config(args.configfile)
    assert config is not None, "run in the project folder (config.yaml)"
    lab, seed = config["label"], config["seed"]
    model, norm, _ = load_ddm("results/models/ddm.safetensors")
    babble = load_npz("results/data/babble.npz", BABBLE_SHAPES)
    mc = derive_seed(seed, "label", "babble_val")
    thresholds = {q: babble_thresholds(model, norm, babble, {**lab, "quantile": q}, mc)
                  for q in args.quantiles}  # fmt: skip
    head = ("overlay", "quantile", "subjects", "F1", "precision", "recall", "touches labelled",
            "peak force (N)")  # fmt: skip
    print("| " + " | ".join(head) + " |\n" + "|---" * len(head) + "|")
    for text in args.overlays:
        params = copy.deepcopy(config["hri"])
        merge(params, json.loads(text))
        folds = assign(params, seed)
        names = sorted(folds["train"] + folds["val"])
        sessions = [simulate_subject(params, seed, int(n[1:]) - 1, render=False) for n in names]
        for q in args.quantiles:
            total = dict.fromkeys(COUNTS, 0)
            hit = runs = 0
            for name, a in zip(names, sessions, strict=True):
                out = label_episodes(model, norm, a["states"], a["actions"], thresholds[q], lab,
                                     derive_seed(seed, "label", "hri", name))  # fmt: skip
                counts = match_counts(out["label"], a["contact"], 1)
                total = {k: total[k] + counts[k] for k in COUNTS}
                for s, e in runs_of(a["contact"][0]):
                    hit += bool(out["label"][0, max(s - 1, 0) : e + 1].any())
                    runs += 1
            r = prf(total)
            peaks = [float(a["contact_force"].max()) for a in sessions]
            print(f"| `{text}` | {q} | {' '.join(names)} | {r['F1']:.3f} | {r['precision']:.3f}"
                  f" | {r['recall']:.3f} | {hit}/{runs} | {min(peaks):.1f}-{max(peaks):.1f} |",
                  flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
