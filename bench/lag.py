"""When a model fires relative to the perturbations: MCC of its predictions against the labels
shifted in time (docs/results.md, "Generalization: side or direction?").

For every window (episode e, step t) and predictor p_t+h the model's call (prob >= the
configuration's validation threshold, generalization.csv's `threshold`) is compared with the
DDM label at t + h + lag. lag 0 is the table's MCC; a peak at lag < 0 means the model fires
after the perturbations (it reacts to what follows a contact), at lag > 0 before its target.

    python -m bench.lag results/predictions/ConvGRU-SA-F --scenarios bar1_cw bar1_ccw
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from dpm import metrics
from dpm.io import load_npz


def label_series(run: dict[str, np.ndarray]) -> np.ndarray:
    """[E, T] label of every step some window targets (-1 where none does)."""
    ep, t, label = run["episode"], run["t"], run["label"]
    k = label.shape[1]
    out = -np.ones((int(ep.max()) + 1, int(t.max()) + k + 1), np.int8)
    for h in range(k):
        out[ep, t + h + 1] = label[:, h]
    return out


def lag_mcc(run: dict[str, np.ndarray], threshold: float, lag: int) -> float:
    """MCC of every call p_t+h against the label at t + h + 1 + lag (where that step has one)."""
    series = label_series(run)
    ep, t = run["episode"], run["t"]
    k = run["prob"].shape[1]
    calls, truth = [], []
    for h in range(k):
        when = t + h + 1 + lag
        inside = (when >= 0) & (when < series.shape[1])
        y = series[ep[inside], when[inside]]
        known = y >= 0
        calls.append(run["prob"][inside, h][known])
        truth.append(y[known].astype(bool))
    return metrics.confusion(np.concatenate(truth), np.concatenate(calls), threshold).mcc


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("predictions", help="results/predictions/{config}")
    parser.add_argument("--scenarios", nargs="+", required=True)
    parser.add_argument("--table", default="results/tables/generalization.csv")
    parser.add_argument("--lags", type=int, nargs=2, default=(-6, 6))
    args = parser.parse_args()
    folder = Path(args.predictions)
    table = pd.read_csv(args.table)
    threshold = float(table.loc[table["config"] == folder.name, "threshold"].iloc[0])
    lags = list(range(args.lags[0], args.lags[1] + 1))
    print(f"{folder.name}, threshold {threshold!r}")
    print("| scenario | " + " | ".join(f"lag {x:+d}" for x in lags) + " | peak |")
    print("|---|" + "---|" * (len(lags) + 1))
    for scenario in args.scenarios:
        run = load_npz(folder / scenario / "test.npz")
        mcc = [lag_mcc(run, threshold, x) for x in lags]
        cells = " | ".join(f"{m:.3f}" for m in mcc)
        print(f"| {scenario} | {cells} | {lags[int(np.argmax(mcc))]:+d} |")


if __name__ == "__main__":
    main()
