"""Does a closed-loop PAM rank the candidate plans? Held-out counterfactual branches, offline.

    python -m bench.avoid_ranking --model results/avoid/models/plan.safetensors \\
        --branches B.npz --labels L.npz [--horizon 6] [--taus 0.5 0.7 0.9]

B: a branch file of `dpm avoid-branch` with a seed the model was not trained on (every candidate
rolled out at random steps: dpm/avoid/branches.py), L: its `dpm label` labels. For every branch
point the model scores each candidate as the controller would (risk = max p over the first h
horizons) and the rollout says what happened (contact within h + 1 steps: the oracle's truth).
Per tau, the decision rule of dpm.avoid.controllers.choose is applied at each point and counted:
maneuvers taken where the task was safe (false alarms), where no candidate escapes
(unavoidable), where one does (escapable, and whether the one taken did), and escapable points
left alone. Points are random steps, not the closed loop's own: a proxy that needs no closed
loop run. Results: stdout and bench/results/avoid_ranking.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from bench.run import machine
from dpm.io import load_npz
from dpm.pam.branches import BranchSamples, branch_shapes
from dpm.pam.inference import load_model, plan_steps
from dpm.simulate.maneuvers import CODES

OUT = Path(__file__).parent / "results" / "avoid_ranking.json"
ORDER = ("task", "hold", "reverse", "retract")  # dpm.avoid.plans.KINDS: the rule's order


def risks(model_path: str, branches: str, labels: str, horizon: int) -> dict[str, np.ndarray]:
    model, header = load_model(model_path)
    data = load_npz(branches, branch_shapes(header["modality"]))
    label = load_npz(labels, {"label": ("N", "T")})["label"].astype(bool)
    j, k = int(header["window"]), int(header["horizons"])
    m = plan_steps(header)
    samples = BranchSamples(data, label, header["modality"], j, k, header["normalisation"], m)
    use_sa = header["conditioning"] == "SA"
    out = []
    with torch.inference_mode():
        for start in range(0, len(samples), 256):
            frames, sa, _ = samples.batch(np.arange(start, min(start + 256, len(samples))))
            logits = model(torch.from_numpy(frames), torch.from_numpy(sa) if use_sa else None)
            out.append(torch.sigmoid(logits.float()).numpy())
    p = np.concatenate(out)
    return {
        "risk": p[:, :horizon].max(axis=1),
        "truth": data["contact"][:, j : j + horizon + 1].any(axis=1),
        "kind": data["kind"],
        "point": data["point"],
    }


def decide(r: dict[str, np.ndarray], tau: float) -> dict[str, int]:
    rank = {CODES[kind]: i for i, kind in enumerate(ORDER)}
    if not set(np.unique(r["kind"]).tolist()) <= set(rank):
        raise SystemExit(
            "bench.avoid_ranking: branches of the cheap escapes (wait / scale / lift): the rule"
            " orders candidates by their computed cost, which a branch file does not store"
        )
    counts = dict.fromkeys(("false_alarm", "unavoidable", "escapable", "escaped", "missed"), 0)
    for point in np.unique(r["point"]):
        sel = sorted(np.flatnonzero(r["point"] == point), key=lambda i: rank[int(r["kind"][i])])
        task = sel[0]
        safe = [i for i in sel if r["risk"][i] <= tau]  # choose(): the first at most tau
        taken = safe[0] if safe else task
        escapable = bool(r["truth"][task]) and not r["truth"][sel].all()
        if taken == task:
            counts["missed"] += escapable
        elif not r["truth"][task]:
            counts["false_alarm"] += 1
        elif not escapable:
            counts["unavoidable"] += 1
        else:
            counts["escapable"] += 1
            counts["escaped"] += not bool(r["truth"][taken])
    counts["points"] = int(len(np.unique(r["point"])))
    return counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", required=True)
    ap.add_argument("--branches", required=True)
    ap.add_argument("--labels", required=True)
    ap.add_argument("--horizon", type=int, default=6)
    ap.add_argument("--taus", type=float, nargs="+", default=[0.5, 0.7, 0.85, 0.9])
    args = ap.parse_args()
    r = risks(args.model, args.branches, args.labels, args.horizon)
    rows = {f"{tau:g}": decide(r, tau) for tau in args.taus}
    for tau, c in rows.items():
        print(f"tau {tau}: {c}")
    OUT.parent.mkdir(exist_ok=True)
    record = {"machine": machine(), "args": vars(args), "per_tau": rows}
    OUT.write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
