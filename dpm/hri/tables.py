"""`dpm hri-tables`: the thesis' HRI tables (§4.2.3-4.2.4) as CSV.

hri_train.csv       Table 4.7: every config on the train subjects (DDM labels, threshold on the set)
hri_test.csv        Table 4.8: on the test subjects; *_val columns apply the validation threshold
hri_horizons_D.csv  Table 4.9: the best depth config (by validation MCC), p_t+1 .. p_t+k, Overall
hri_horizons_F.csv  Table 4.10: likewise for grayscale frames
hri_subjects.csv    per test subject and modality: MCC, Fig. 4.11's share, feint false alarms
hri_labels.csv      the DDM labels against the simulator's contact truth, per split and subject
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from dpm import metrics
from dpm.config import parse_params
from dpm.errors import InputError
from dpm.hri.folds import read_folds
from dpm.hri.scores import HRI, anticipation, load
from dpm.io import save_csv
from dpm.label.report import match_counts, prf
from dpm.label.score import VARIANTS
from dpm.provenance import Stage

TABLES = ("train", "test", "horizons_D", "horizons_F", "subjects", "labels")
COLUMNS = ["config", "true+", "pred+", "precision", "recall", "MCC", "threshold", "AUC"]
TOLERANCE = 1  # steps: a label within +-1 step of a contact counts (as label.tolerance)


def config_table(hri: HRI, split: str) -> pd.DataFrame:
    """Tables 4.7 / 4.8: one row per config, by MCC (descending; ties by name)."""
    rows = []
    for c in hri.configs:
        row = {"config": c, **hri.row(c, split)}
        if split == "test":
            val = hri.row(c, split, "val")
            row.update({f"{k}_val": val[k] for k in ("precision", "recall", "MCC", "threshold")})
        rows.append(row)
    extra = [f"{k}_val" for k in ("precision", "recall", "MCC", "threshold")]
    frame = pd.DataFrame(rows)[COLUMNS + (extra if split == "test" else []) + ["positives", "n"]]
    return frame.sort_values(["MCC", "config"], ascending=[False, True], kind="stable")


def horizons_table(hri: HRI, config: str | None) -> pd.DataFrame:
    """Tables 4.9 / 4.10 on the test subjects: each horizon at the pooled MCC-optimal threshold
    (the Overall row's counts are the pooled counts / k, as Table 4.9's Overall), MCC_own at the
    horizon's own optimum, MCC_val at the validation threshold. Empty without such a config."""
    cols = ["config", "horizon", "true+", "pred+", "precision", "recall", "MCC", "AUC"]
    cols += ["threshold", "MCC_own", "MCC_val"]
    if config is None:
        return pd.DataFrame(columns=cols)
    run = hri.run(config, "test")
    y, prob = run["label"].astype(bool), run["prob"]
    k = prob.shape[1]
    overall = metrics.summary(y, prob)
    val_thr = hri.threshold(config)
    rows = []
    for h in range(k):
        row = metrics.summary(y[:, h], prob[:, h], overall["threshold"])
        row["MCC_own"] = metrics.best_threshold(y[:, h], prob[:, h])[1].mcc
        row["MCC_val"] = metrics.confusion(y[:, h], prob[:, h], val_thr).mcc
        rows.append({"config": config, "horizon": f"p_t+{h + 1}", **row})
    mean = {"true+": overall["true+"] / k, "pred+": overall["pred+"] / k}
    val = metrics.confusion(y, prob, val_thr).mcc
    rows.append(
        {"config": config, "horizon": "Overall", **overall, **mean, "MCC_own": overall["MCC"],
         "MCC_val": val}
    )  # fmt: skip
    return pd.DataFrame(rows)[cols]


def subjects_table(hri: HRI) -> pd.DataFrame:
    """Per test subject x modality (its best config by validation MCC): MCC on the subject
    (threshold on the test set, and the validation one), Fig. 4.11's all-ahead share and the
    feints' false-alarm rate at the validation threshold, and the DDM labels' F1."""
    data, labels = hri.data["test"], hri.labels["test"]
    rows = []
    for e, subject in enumerate(data["subject"].astype(str)):
        counts = match_counts(labels["label"][e : e + 1], data["contact"][e : e + 1], TOLERANCE)
        f1 = prf(counts)["F1"]
        for modality in ("D", "F", "DF"):
            config = hri.best(modality)
            if config is None:
                continue
            run = hri.run(config, "test")
            mine = run["episode"] == e
            y, prob = run["label"][mine].astype(bool), run["prob"][mine]
            set_thr = metrics.best_threshold(run["label"].astype(bool), run["prob"])[0]
            val_thr = hri.threshold(config)
            share = anticipation(hri, config, "test", e, val_thr)
            rows.append(
                {
                    "subject": subject,
                    "modality": modality,
                    "config": config,
                    "MCC": metrics.confusion(y, prob, set_thr).mcc,
                    "MCC_val": metrics.confusion(y, prob, val_thr).mcc,
                    **share,
                    "label_F1": f1,
                }
            )
    return pd.DataFrame(rows)


def labels_table(hri: HRI) -> pd.DataFrame:
    """DDM labels vs contact truth (±TOLERANCE steps; dpm/label/report.py's matching) per split
    and per test subject, for both score variants of Eq. 3.4."""
    rows = []
    for split in ("train", "val", "test"):
        data, labels = hri.data[split], hri.labels[split]
        groups = [(split, "all", slice(None))]
        if split == "test":
            groups += [(split, s, slice(e, e + 1)) for e, s in enumerate(data["subject"])]
        for sp, subject, sel in groups:
            for variant in VARIANTS:
                counts = match_counts(
                    labels[f"label_{variant}"][sel], data["contact"][sel], TOLERANCE
                )
                rows.append(
                    {"split": sp, "subject": str(subject), "score": variant, **prf(counts),
                     "labels": counts["labels"], "contacts": counts["contacts"]}
                )  # fmt: skip
    return pd.DataFrame(rows)


def build_tables(hri: HRI, folds: dict[str, list[str]]) -> dict[str, pd.DataFrame]:
    for split in ("train", "val", "test"):
        held = sorted(hri.data[split]["subject"].astype(str))
        if held != sorted(folds[split]):
            raise InputError(f"--data: the {split} file holds {held}, the folds say {folds[split]}")
    return {
        "train": config_table(hri, "train"),
        "test": config_table(hri, "test"),
        "horizons_D": horizons_table(hri, hri.best("D")),
        "horizons_F": horizons_table(hri, hri.best("F")),
        "subjects": subjects_table(hri),
        "labels": labels_table(hri),
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "hri_render")
    folds = read_folds(args.folds)
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"hri_{name}.csv" for name in TABLES]
    inputs = [args.folds, *args.data, *args.labels, *args.predictions]
    with Stage("hri_render", params, inputs=inputs, outputs=outputs):
        hri = load(args.data, args.labels, args.predictions)
        tables = build_tables(hri, folds)
        for name, path in zip(TABLES, outputs, strict=True):
            save_csv(path, tables[name])
    test = tables["test"]
    print(f"hri-tables: best test MCC {np.nanmax(test['MCC']):.3f} ({test.iloc[0]['config']})")
    return 0
