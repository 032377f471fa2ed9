"""`dpm label-report`: the labels against the simulator's contact truth (table) and Fig. 3.4.

Matching with a tolerance of `label.tolerance` steps (1: "within +-1 step"), the same rule both
ways, per episode:
- precision = (labels with a contact within +-tol steps) / (labels),
- recall    = (contact steps with a label within +-tol steps) / (contact steps),
- F1 = 2PR / (P + R).
Only steps 0..T-2 count: the last step has no successor state, so it has no score (its label is
False by construction) and its contact flag could never be detected. An undefined ratio (no
labels, or no contacts) is NaN, written as an empty CSV cell.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import load_npz, save_csv, save_figure
from dpm.label.score import VARIANTS
from dpm.provenance import Stage
from dpm.scenarios import names as scenario_names
from dpm.scenarios import primary

SPLIT_ORDER = {"train": 0, "val": 1, "test": 2}
FLOOR = 1e-3  # where the figure draws a score of 0 (log axis)


def dilate(x: np.ndarray, tol: int) -> np.ndarray:
    """x[e, t'] for any |t' - t| <= tol, within each episode (axis 1)."""
    out = x.copy()
    for k in range(1, tol + 1):
        out[:, k:] |= x[:, :-k]
        out[:, :-k] |= x[:, k:]
    return out


def match_counts(label: np.ndarray, contact: np.ndarray, tol: int) -> dict[str, int]:
    """Counts for tolerant precision/recall over [E, T] bools (steps 0..T-2 only)."""
    lab, con = label[:, :-1].astype(bool), contact[:, :-1].astype(bool)
    return {
        "labels": int(lab.sum()),
        "labels_matched": int((lab & dilate(con, tol)).sum()),
        "contacts": int(con.sum()),
        "contacts_matched": int((con & dilate(lab, tol)).sum()),
    }


def prf(counts: dict[str, int]) -> dict[str, float]:
    p = counts["labels_matched"] / counts["labels"] if counts["labels"] else float("nan")
    r = counts["contacts_matched"] / counts["contacts"] if counts["contacts"] else float("nan")
    f1 = 2 * p * r / (p + r) if (p + r) > 0 else (0.0 if p == 0 or r == 0 else float("nan"))
    return {"precision": p, "recall": r, "F1": f1}


def scenario_split(labels: dict[str, np.ndarray], path: str) -> tuple[str, str]:
    if "scenario" in labels and "split" in labels:
        return str(labels["scenario"]), str(labels["split"])
    return Path(path).parent.name, Path(path).stem


def table(pairs: list[dict[str, Any]], params: dict[str, Any]) -> pd.DataFrame:
    rows = []
    for item in pairs:
        for variant in VARIANTS:
            c = match_counts(
                item["labels"][f"label_{variant}"], item["contact"], params.get("tolerance", 1)
            )
            rows.append(
                {
                    "score": variant,
                    "scenario": item["scenario"],
                    "split": item["split"],
                    **prf(c),
                    "default": variant == params["score"],
                    **c,
                    "threshold": float(item["labels"][f"threshold_{variant}"]),
                }
            )
    titles = scenario_names(params["scenarios"])
    order = list(titles)
    frame = pd.DataFrame(rows)
    frame["_s"] = frame.scenario.map(lambda s: order.index(s) if s in order else len(order))
    frame["_p"] = frame.split.map(lambda s: SPLIT_ORDER.get(s, 3))
    frame["_v"] = frame.score.map(VARIANTS.index)
    frame = frame.sort_values(["_s", "_p", "_v"], kind="stable")
    # the thesis' scenario names, as every other table has them ("1-Bar Clockwise")
    frame["scenario"] = frame.scenario.map(lambda s: titles.get(s, s))
    return frame.drop(columns=["_s", "_p", "_v"]).reset_index(drop=True)


def pick_episode(pairs: list[dict[str, Any]], train: str) -> tuple[dict[str, Any], int]:
    """`train`'s test split if present (else the first split); its episode with the most
    contact."""
    chosen = next((p for p in pairs if (p["scenario"], p["split"]) == (train, "test")), pairs[0])
    ep = int(np.argmax(chosen["contact"].sum(axis=1)))
    return chosen, ep


def figure(pairs: list[dict[str, Any]], params: dict[str, Any]) -> Any:
    """Fig. 3.4 analogue: both scores of one episode over time, contact truth shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator

    item, ep = pick_episode(pairs, primary(params["scenarios"]))
    n_t = item["contact"].shape[1]
    t = np.arange(n_t - 1)  # the last step has no score
    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    names = {
        "thesis": r"thesis: $A=\|\exp(\delta - 2\,\mathrm{Var})\|$",
        "bound": r"bound: $A=\|\exp(\max(|\delta| - 2\sigma, 0)) - 1\|$",
    }
    contact = item["contact"][ep, :-1].astype(bool)
    for ax, variant in zip(axes, VARIANTS, strict=True):
        # the bound score is exactly 0 inside the 2-sigma bound: drawn at the floor FLOOR
        score = np.clip(item["labels"][f"score_{variant}"][ep, :-1], FLOOR, 1e300)
        thr = float(item["labels"][f"threshold_{variant}"])
        for k in np.flatnonzero(contact):
            ax.axvspan(k - 0.5, k + 0.5, color="0.8", lw=0)
        ax.plot(t, score, color="C0" if variant == "thesis" else "C3", lw=1.2)
        ax.axhline(thr, color="k", ls="--", lw=0.8, label="threshold (babbling)")
        lab = item["labels"][f"label_{variant}"][ep, :-1].astype(bool)
        ax.plot(t[lab], score[lab], "v", ms=4, color="k", label="label")
        ax.set_yscale("log")
        ax.yaxis.set_major_locator(LogLocator(numticks=6))
        default = " (default)" if variant == params["score"] else ""
        ax.set_ylabel("A")
        ax.set_title(names[variant] + default, fontsize=9, loc="left")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel(
        f"step t (5 Hz); grey: simulator contact during t -> t+1; A = 0 drawn at {FLOOR:g}"
    )
    title = scenario_names(params["scenarios"]).get(item["scenario"], item["scenario"])
    fig.suptitle(
        f"Perturbation score, {title} {item['split']}, episode {ep}",
        fontsize=10,
    )
    fig.tight_layout()
    return fig


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "label_report")
    if len(args.data) != len(args.labels):
        raise InputError(f"--data has {len(args.data)} files but --labels {len(args.labels)}")
    pairs = []
    for data_path, label_path in zip(args.data, args.labels, strict=True):
        data = load_npz(data_path, {"contact": ("E", "T")})
        labels = load_npz(
            label_path,
            {f"label_{v}": ("E", "T") for v in VARIANTS}
            | {f"score_{v}": ("E", "T") for v in VARIANTS},
        )
        if labels["label_thesis"].shape != data["contact"].shape:
            raise InputError(
                f"{label_path}: labels {labels['label_thesis'].shape} do not match "
                f"{data_path}'s contact {data['contact'].shape}"
            )
        scenario, split = scenario_split(labels, label_path)
        pairs.append(
            {
                "scenario": scenario,
                "split": split,
                "labels": labels,
                "contact": data["contact"].astype(bool),
            }
        )
    with Stage(
        "label_report", params, inputs=[*args.data, *args.labels], outputs=[args.table, args.figure]
    ):
        frame = table(pairs, params)
        save_csv(args.table, frame)
        save_figure(args.figure, figure(pairs, params))
    print(
        frame[["score", "scenario", "split", "precision", "recall", "F1", "default"]].to_string(
            index=False
        )
    )
    return 0
