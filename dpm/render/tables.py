"""`dpm tables`: the thesis' Tables 4.1-4.6 as CSV, from the stored predictions.

test.csv        Table 4.2: bar1_cw test, DDM labels, threshold chosen on the set; one row per config
train.csv       Table 4.1: likewise on bar1_cw train
test_protocols.csv  every config x labels {ddm, contact} x threshold chosen on {set, val}
horizons.csv    Table 4.3: the best config (by test.csv), rows p_t+1 .. p_t+k and Overall
generalization.csv  Tables 4.4-4.6: config x the six scenarios' test splits, both protocols
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from dpm import metrics
from dpm.config import parse_params
from dpm.io import save_csv
from dpm.provenance import Stage
from dpm.render.common import (
    LABELS,
    PROTOCOLS,
    Predictions,
    load_predictions,
    ranking,
    target,
)
from dpm.scenarios import SCENARIOS, TRAIN_SCENARIO

TABLES = ("test", "train", "test_protocols", "horizons", "generalization")
MAIN_COLUMNS = ["config", "true+", "pred+", "precision", "recall", "MCC", "threshold", "AUC"]


def config_table(preds: Predictions, split: str) -> pd.DataFrame:
    """Tables 4.1 / 4.2: one row per config, sorted by MCC (descending; ties by name)."""
    rows = [{"config": c, **preds.row(c, TRAIN_SCENARIO, split)} for c in preds.configs]
    frame = pd.DataFrame(rows)[MAIN_COLUMNS]
    return frame.sort_values(["MCC", "config"], ascending=[False, True], kind="stable")


def protocols_table(preds: Predictions) -> pd.DataFrame:
    """bar1_cw test under every labels x threshold protocol (beyond the thesis)."""
    rows = []
    for config in preds.configs:
        for labels in LABELS:
            for protocol in PROTOCOLS:
                row = preds.row(config, TRAIN_SCENARIO, "test", labels, protocol)
                rows.append({"config": config, "labels": labels, "threshold_from": protocol, **row})
    cols = ["config", "labels", "threshold_from", "true+", "pred+", "positives", "n"]
    return pd.DataFrame(rows)[cols + MAIN_COLUMNS[3:]]


def horizons_table(preds: Predictions, config: str) -> pd.DataFrame:
    """Table 4.3 for one config on bar1_cw test (DDM labels).

    Every p_t+h row applies the pooled ("Overall") MCC-optimal threshold, so the rows describe
    one operating point and their counts add up to the pooled counts; the Overall row's true+
    and pred+ are those pooled counts divided by k, as in the thesis (Table 4.3's Overall 311 is
    Table 4.2's 3114 / 10). `MCC_own` is each predictor at its own MCC-optimal threshold.
    """
    run = preds.get(config, TRAIN_SCENARIO, "test")
    y, prob = target(run, "ddm"), run["prob"]
    k = prob.shape[1]
    overall = metrics.summary(y, prob)
    rows = []
    for h in range(k):
        row = metrics.summary(y[:, h], prob[:, h], overall["threshold"])
        own = metrics.best_threshold(y[:, h], prob[:, h])
        rows.append({"horizon": f"p_t+{h + 1}", **row, "MCC_own": own[1].mcc})
    rows.append(
        {
            "horizon": "Overall",
            **overall,
            "true+": overall["true+"] / k,
            "pred+": overall["pred+"] / k,
            "MCC_own": overall["MCC"],
        }
    )
    cols = ["horizon", "true+", "pred+", "precision", "recall", "MCC", "AUC", "threshold"]
    frame = pd.DataFrame(rows)[[*cols, "MCC_own"]]
    for col in ("true+", "pred+"):  # whole counts stay integers; only Overall is a mean
        frame[col] = pd.Series(
            [int(v) if float(v).is_integer() else v for v in frame[col]], dtype=object
        )
    return frame


def generalization_table(preds: Predictions) -> pd.DataFrame:
    """Tables 4.4-4.6: each config on each scenario's test split, DDM labels.

    precision/recall/MCC: threshold chosen on that test set (the thesis' protocol);
    *_val: the config's bar1_cw-val threshold applied (no tuning on the new scenario).
    """
    rows = []
    for config in preds.configs:
        for slug, name in SCENARIOS.items():
            if not preds.has(config, slug, "test"):
                continue
            s = preds.row(config, slug, "test", "ddm", "set")
            v = preds.row(config, slug, "test", "ddm", "val")
            rows.append(
                {
                    "config": config,
                    "scenario": name,
                    "precision": s["precision"],
                    "recall": s["recall"],
                    "MCC": s["MCC"],
                    "precision_val": v["precision"],
                    "recall_val": v["recall"],
                    "MCC_val": v["MCC"],
                    "positives": s["positives"],
                    "n": s["n"],
                }
            )
    return pd.DataFrame(rows)


def build_tables(preds: Predictions) -> dict[str, pd.DataFrame]:
    best = ranking(preds)[0][0]
    return {
        "test": config_table(preds, "test"),
        "train": config_table(preds, "train"),
        "test_protocols": protocols_table(preds),
        "horizons": horizons_table(preds, best),
        "generalization": generalization_table(preds),
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "evaluate")
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"{name}.csv" for name in TABLES]
    preds = load_predictions(args.predictions)
    with Stage("render", params, inputs=args.predictions, outputs=outputs):
        tables = build_tables(preds)
        for name, path in zip(TABLES, outputs, strict=True):
            save_csv(path, tables[name])
    return 0
