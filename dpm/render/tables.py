"""`dpm tables`: the thesis' Tables 4.1-4.6 as CSV, from the stored predictions.

test.csv        Table 4.2: bar1_cw test, DDM labels; one row per config, then the baselines
                (SA-only: the trained model without frames; persistence)
train.csv       Table 4.1: likewise on bar1_cw train
test_protocols.csv  every config x labels {ddm, contact} x threshold chosen on {val, set}
horizons.csv    Table 4.3: the best config (by validation MCC), rows p_t+1 .. p_t+k and Overall
generalization.csv  Tables 4.4-4.6: config x every scenario's test split, both protocols, and
                    whether the scenario trained the models (seen_in_training)
lead_times.csv  Fig. 4.11's events as a table: how far ahead each predictor fired per onset

Headline columns (precision, recall, MCC) use the threshold chosen on bar1_cw val (the honest
protocol); `*_set` the one chosen on the set itself (the thesis'). Every rate has `_lo` / `_hi`,
its 95 % episode-bootstrap interval at that threshold. Thresholds are written as the float's
repr, so applying a table's threshold to its predictions gives its counts exactly.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from dpm.config import parse_params
from dpm.io import save_csv
from dpm.provenance import Stage
from dpm.render.lead import DEFAULT_QUIET, DEFAULT_TOLERANCE, lead_table
from dpm.scoring import (
    LABELS,
    PROTOCOLS,
    Predictions,
    bootstrap_from,
    load_predictions,
    ordered,
    ranking,
)

TABLES = ("test", "train", "test_protocols", "horizons", "generalization", "lead_times")


def ci(name: str) -> list[str]:
    return [name, f"{name}_lo", f"{name}_hi"]


RATE_COLUMNS = [*ci("precision"), *ci("recall"), *ci("MCC")]
MAIN_COLUMNS = [
    "config",
    "true+",
    "pred+",
    *RATE_COLUMNS,
    "threshold",
    *ci("MCC_onset"),
    *ci("MCC_set"),
    "threshold_set",
    "val_MCC",
    "AUC",
]
THRESHOLDS = ("threshold", "threshold_set")


def _set_columns(row: dict[str, float], names: list[str]) -> dict[str, float]:
    """The `set` protocol's values of `names`, renamed with a `_set` suffix."""
    out = {}
    for name in names:
        base, _, bound = name.partition("_") if name.endswith(("_lo", "_hi")) else (name, "", "")
        out[f"{base}_set{'_' + bound if bound else ''}"] = row[name]
    return out


def config_table(preds: Predictions, split: str) -> pd.DataFrame:
    """Tables 4.1 / 4.2: one row per config in selection order (validation MCC, descending;
    ties by name), then the baselines (SA-only, persistence); headline at the val threshold,
    the thesis' beside it."""
    rows = []
    for config in ordered(preds):
        val = preds.row(config, preds.train, split, "ddm", "val")
        own = preds.row(config, preds.train, split, "ddm", "set")
        rows.append(
            {
                "config": config,
                **val,
                **_set_columns(own, [*ci("MCC"), "threshold"]),
                "val_MCC": preds.val_mcc(config),
            }
        )
    return pd.DataFrame(rows)[MAIN_COLUMNS]


def protocols_table(preds: Predictions) -> pd.DataFrame:
    """bar1_cw test under every labels x threshold protocol (beyond the thesis)."""
    rows = []
    for config in ordered(preds):
        for labels in LABELS:
            for protocol in PROTOCOLS:
                row = preds.row(config, preds.train, "test", labels, protocol)
                rows.append({"config": config, "labels": labels, "threshold_from": protocol, **row})
    cols = ["config", "labels", "threshold_from", "true+", "pred+", "positives", "n"]
    extra = [*ci("MCC_onset"), "onset_windows", "threshold", "AUC"]
    return pd.DataFrame(rows)[cols + RATE_COLUMNS + extra]


def horizons_table(preds: Predictions, config: str) -> pd.DataFrame:
    """Table 4.3 for one config on bar1_cw test (DDM labels).

    Every p_t+h row applies the pooled val threshold (the headline protocol), so the rows
    describe one operating point and their counts add up to test.csv's; the Overall row's true+
    and pred+ are those pooled counts divided by k, as in the thesis (Table 4.3's Overall 311 is
    Table 4.2's 3114 / 10). `MCC_set`: at the pooled threshold chosen on this set (the thesis'
    protocol); `MCC_own`: each predictor at its own MCC-optimal threshold on this set.
    """
    k = preds.get(config, preds.train, "test")["prob"].shape[1]
    overall = preds.row(config, preds.train, "test", "ddm", "val")
    pooled_set = preds.row(config, preds.train, "test", "ddm", "set")
    rows = []
    for h in range(k):
        row = preds.row(config, preds.train, "test", "ddm", "val", horizon=h)
        at_set = preds.row(
            config, preds.train, "test", horizon=h, threshold=pooled_set["threshold"]
        )
        own = preds.row(config, preds.train, "test", "ddm", "set", horizon=h)
        rows.append(
            {"horizon": f"p_t+{h + 1}", **row, "MCC_set": at_set["MCC"], "MCC_own": own["MCC"]}
        )
    rows.append(
        {
            "horizon": "Overall",
            **overall,
            "true+": overall["true+"] / k,
            "pred+": overall["pred+"] / k,
            "MCC_set": pooled_set["MCC"],
            "MCC_own": pooled_set["MCC"],
        }
    )
    cols = ["horizon", "true+", "pred+", *RATE_COLUMNS, *ci("MCC_onset"), "AUC", "threshold"]
    frame = pd.DataFrame(rows)[[*cols, "MCC_set", "MCC_own"]]
    for col in ("true+", "pred+"):  # whole counts stay integers; only Overall is a mean
        frame[col] = pd.Series(
            [int(v) if float(v).is_integer() else v for v in frame[col]], dtype=object
        )
    frame.insert(0, "config", config)
    return frame


def generalization_table(preds: Predictions) -> pd.DataFrame:
    """Tables 4.4-4.6: each config (and baseline) on each scenario's test split, DDM labels.

    precision/recall/MCC: the config's bar1_cw-val threshold applied unchanged (no tuning on
    the new scenario); *_set: threshold chosen on that test set (the thesis' protocol).
    `seen_in_training`: the scenario has `train: true`, so its train split trained the model
    (its test split is still unseen episodes); False marks a left-out scenario.
    """
    rows = []
    for config in ordered(preds):
        for slug, name in preds.names.items():
            if not preds.has(config, slug, "test"):
                continue
            v = preds.row(config, slug, "test", "ddm", "val")
            s = preds.row(config, slug, "test", "ddm", "set")
            names = [*ci("precision"), *ci("recall"), *ci("MCC"), "threshold"]
            rows.append(
                {
                    "config": config,
                    "scenario": name,
                    "seen_in_training": bool(preds.scenarios[slug]["train"]),
                    **{c: v[c] for c in [*RATE_COLUMNS, "threshold", *ci("MCC_onset")]},
                    **_set_columns(s, names),
                    "positives": v["positives"],
                    "n": v["n"],
                }
            )
    return pd.DataFrame(rows)


def exact_thresholds(frame: pd.DataFrame) -> pd.DataFrame:
    """Threshold columns as the float's repr (round-trips exactly; '%.4f' would not)."""
    frame = frame.copy()
    for col in THRESHOLDS:
        if col in frame:
            frame[col] = [repr(float(v)) for v in frame[col]]
    return frame


def build_tables(
    preds: Predictions, lead_quiet: int = DEFAULT_QUIET, lead_tolerance: int = DEFAULT_TOLERANCE
) -> dict[str, pd.DataFrame]:
    best = ranking(preds)[0][0]
    tables = {
        "test": config_table(preds, "test"),
        "train": config_table(preds, "train"),
        "test_protocols": protocols_table(preds),
        "horizons": horizons_table(preds, best),
        "generalization": generalization_table(preds),
        "lead_times": lead_table(preds, lead_quiet, lead_tolerance),
    }
    return {name: exact_thresholds(frame) for name, frame in tables.items()}


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "tables")
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"{name}.csv" for name in TABLES]
    preds = load_predictions(
        args.predictions, params["scenarios"], bootstrap_from(params, args.seed)
    )
    seeds = {"seed": args.seed}
    with Stage("tables", params, inputs=args.predictions, outputs=outputs, seeds=seeds):
        quiet = params.get("lead_quiet", DEFAULT_QUIET)
        tables = build_tables(preds, quiet, params.get("lead_tolerance", DEFAULT_TOLERANCE))
        for name, path in zip(TABLES, outputs, strict=True):
            save_csv(path, tables[name])
    return 0
