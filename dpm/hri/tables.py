"""`dpm hri-tables`: the thesis' HRI tables (§4.2.3-4.2.4) as CSV.

hri_train.csv       Table 4.7: every config on the train subjects (DDM labels, threshold on the set)
hri_test.csv        Table 4.8: on the test subjects; *_val columns apply the validation threshold;
                    beside the models the ideal observer's rows (`ceiling`, `ceiling-body`,
                    `ceiling-SA`: dpm hri-ceiling, scored the same way) and every row's MCC as a
                    share of `ceiling`'s (`ceiling_share`, `ceiling_share_val`); with the floor
                    (`SA-only`, hri.baselines) every row's MCC minus the floor's, paired
                    (`vs_SA`, `vs_SA_val`, each with its interval)
hri_horizons_D.csv  Table 4.9: the best depth config (by validation MCC), p_t+1 .. p_t+k, Overall
hri_horizons_F.csv  Table 4.10: likewise for grayscale frames
hri_subjects.csv    per test subject and modality: MCC, Fig. 4.11's share, feint false alarms
hri_labels.csv      the DDM labels against the simulator's contact truth, per split and subject
hri_heldout.csv     beyond the thesis: held-out kinds of people, depth against grayscale
hri_feints.csv      beyond the thesis: per horizon, test feints alarmed and touches anticipated

Every precision, recall and MCC carries its 95 % bootstrap interval (`_lo`, `_hi`; resampled
interactions, dpm/hri/scores.py); thresholds are written as the float's repr.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.hri.folds import read_folds
from dpm.hri.scores import HELDOUT, HRI, anticipation, feint_alarms, load, touches_ahead
from dpm.io import save_csv
from dpm.label.report import match_counts, prf
from dpm.label.score import VARIANTS
from dpm.provenance import Stage
from dpm.scoring import bootstrap_from

TABLES = (
    "train", "test", "horizons_D", "horizons_F", "subjects", "labels", "heldout", "feints"
)  # fmt: skip
COLUMNS = ["config", "true+", "pred+", "precision", "recall", "MCC", "threshold", "AUC"]
RATES = ("precision", "recall", "MCC")
TOLERANCE = 1  # steps: a label within +-1 step of a contact counts (as label.tolerance)
CEILING = "ceiling"  # the ideal observer with every privileged feature (dpm/hri/ceiling.py)
FLOOR = "SA-only"  # the PAM without frames (hri.baselines): what vision must beat
NEAR = 3  # p_t+1 .. p_t+3: the near horizons, where a feint has already left its touch's plan


def ci(name: str) -> list[str]:
    return [name, f"{name}_lo", f"{name}_hi"]


def suffixed(name: str, suffix: str) -> str:
    """MCC -> MCC_val, MCC_lo -> MCC_val_lo."""
    base, _, bound = name.partition("_") if name.endswith(("_lo", "_hi")) else (name, "", "")
    return f"{base}_{suffix}{'_' + bound if bound else ''}"


def with_suffix(row: dict[str, float], names: list[str], suffix: str) -> dict[str, float]:
    return {suffixed(name, suffix): row[name] for name in names}


RATE_CI = [c for r in RATES for c in ci(r)]
VAL_COLUMNS = [suffixed(c, "val") for c in [*RATE_CI, "threshold"]]


def config_table(hri: HRI, split: str) -> pd.DataFrame:
    """Tables 4.7 / 4.8: one row per config, by MCC (descending; ties by name); every rate with
    its 95 % interval; on the test subjects also the validation threshold's rates (*_val)."""
    rows = []
    for c in hri.configs:
        row = {"config": c, **hri.row(c, split)}
        if split == "test":
            row.update(with_suffix(hri.row(c, split, "val"), [*RATE_CI, "threshold"], "val"))
        rows.append(row)
    cis = [c for c in RATE_CI if c not in COLUMNS]
    cols = COLUMNS + cis + (VAL_COLUMNS if split == "test" else []) + ["positives", "n"]
    frame = pd.DataFrame(rows)[cols]
    shares = [("MCC", "ceiling_share")] + ([("MCC_val", "ceiling_share_val")] * (split == "test"))
    for mcc, share in shares:
        frame[share] = of_ceiling(frame, mcc)
    if split == "test" and FLOOR in hri.configs:
        frame = frame.join(pd.DataFrame([over_floor(hri, c) for c in frame["config"]], frame.index))
    return frame.sort_values(["MCC", "config"], ascending=[False, True], kind="stable")


def over_floor(hri: HRI, config: str) -> dict[str, float]:
    """The row's test MCC minus the floor's (FLOOR, the PAM without frames) under each protocol,
    with the paired 95 % interval of the difference (scores.HRI.paired): `vs_SA` at each
    model's own test threshold, `vs_SA_val` at each one's validation threshold."""
    out = {}
    for protocol, name in (("set", "vs_SA"), ("val", "vs_SA_val")):
        p = hri.paired(config, FLOOR, "test", protocol)
        out.update({name: p["diff"], f"{name}_lo": p["lo"], f"{name}_hi": p["hi"]})
    return out


def of_ceiling(frame: pd.DataFrame, mcc: str) -> pd.Series:
    """Each row's MCC as a share of the ideal observer's (row CEILING, dpm hri-ceiling) under the
    same protocol; NaN without that row or where the ceiling's MCC is not positive."""
    ref = frame.loc[frame["config"] == CEILING, mcc]
    top = float(ref.iloc[0]) if len(ref) else float("nan")
    return frame[mcc] / top if top > 0 else pd.Series(np.nan, index=frame.index)


def horizons_table(hri: HRI, config: str | None) -> pd.DataFrame:
    """Tables 4.9 / 4.10 on the test subjects: each horizon at the pooled MCC-optimal threshold
    (the Overall row's counts are the pooled counts / k, as Table 4.9's Overall), MCC_own at the
    horizon's own optimum, MCC_val at the validation threshold; each with its interval. Empty
    without such a config."""
    cols = ["config", "horizon", "true+", "pred+", *RATE_CI, "AUC", "threshold"]
    cols += [*ci("MCC_own"), *ci("MCC_val")]
    if config is None:
        return pd.DataFrame(columns=cols)
    k = hri.run(config, "test")["prob"].shape[1]
    overall = hri.row(config, "test")
    mcc = ci("MCC")
    rows = []
    for h in [*range(k), None]:
        row = hri.row(config, "test", threshold=overall["threshold"], horizon=h)
        own = hri.row(config, "test", horizon=h)
        val = hri.row(config, "test", "val", horizon=h)
        name = "Overall" if h is None else f"p_t+{h + 1}"
        if h is None:
            row.update({"true+": overall["true+"] / k, "pred+": overall["pred+"] / k})
        rows.append({"config": config, "horizon": name, **row, **with_suffix(own, mcc, "own"),
                     **with_suffix(val, mcc, "val")})  # fmt: skip
    return pd.DataFrame(rows)[cols]


def subject_rows(hri: HRI, split: str) -> list[dict]:
    """Per subject of a split x modality (its best config by validation MCC): rates on the
    subject at the validation threshold (*_val) and at the threshold chosen on the whole split
    (MCC), each with its interval over the subject's interactions; Fig. 4.11's all-ahead share
    and the feints' false-alarm rate at the validation threshold; the DDM labels' F1."""
    data, labels = hri.data[split], hri.labels[split]
    rows = []
    for e, subject in enumerate(data["subject"].astype(str)):
        counts = match_counts(labels["label"][e : e + 1], data["contact"][e : e + 1], TOLERANCE)
        f1 = prf(counts)["F1"]
        for modality in ("D", "F", "DF"):
            config = hri.best(modality)
            if config is None:
                continue
            set_thr = hri.row(config, split)["threshold"]
            mine = hri.row(config, split, threshold=set_thr, episode=e)
            val = hri.row(config, split, "val", episode=e)
            share = anticipation(hri, config, split, e, val["threshold"])
            rows.append(
                {"subject": subject, "modality": modality, "config": config,
                 **{c: mine[c] for c in ci("MCC")}, **with_suffix(val, RATE_CI, "val"),
                 "threshold_val": val["threshold"], **share, "label_F1": f1}
            )  # fmt: skip
    return rows


def subjects_table(hri: HRI) -> pd.DataFrame:
    """Per test subject (Fig. 4.11, MCC, feint false alarms)."""
    return pd.DataFrame(subject_rows(hri, "test"))


def heldout_table(hri: HRI) -> pd.DataFrame:
    """Beyond the thesis: each held-out kind of person (a subject drawn outside the training
    ranges) x modality, depth against grayscale, as subjects_table; then the test subjects
    pooled at the same validation threshold, the in-range reference."""
    rows = subject_rows(hri, HELDOUT)
    for modality in ("D", "F", "DF"):
        config = hri.best(modality)
        if config is not None:
            val = hri.row(config, "test", "val")
            rows.append(
                {"subject": "test subjects", "modality": modality, "config": config,
                 **with_suffix(val, RATE_CI, "val"), "threshold_val": val["threshold"]}
            )  # fmt: skip
    frame = pd.DataFrame(rows)
    return frame.sort_values(["modality"], kind="stable")


def feints_table(hri: HRI) -> pd.DataFrame:
    """Beyond the thesis: per modality (its best config by validation MCC) and horizon, at the
    validation threshold, the share of the test subjects' feints during whose reach p_t+h fired
    (scores.feint_alarms) and of their touches p_t+h saw coming (scores.touches_ahead); the
    row `p_t+1..p_t+3` counts a feint (a touch) when any (every) near predictor fired."""
    rows = []
    for modality in ("D", "F", "DF"):
        config = hri.best(modality)
        if config is None:
            continue
        threshold = hri.threshold(config)
        feints = np.array([f for _, f in feint_alarms(hri, config, "test", threshold)], bool)
        episodes = range(len(hri.data["test"]["subject"]))
        touches = np.concatenate(
            [touches_ahead(hri, config, "test", e, threshold) for e in episodes]
        )
        k = touches.shape[1]
        feints = feints.reshape(-1, k)
        columns = [(f"p_t+{h + 1}", feints[:, h], touches[:, h]) for h in range(k)]
        near = (feints[:, :NEAR].any(axis=1), touches[:, :NEAR].all(axis=1))
        for name, alarmed, ahead in [*columns, (f"p_t+1..p_t+{NEAR}", *near)]:
            rows.append(
                {"config": config, "modality": modality, "horizon": name,
                 "feints": len(alarmed), "feints_alarmed": _share(alarmed),
                 "touches": len(ahead), "touches_anticipated": _share(ahead),
                 "threshold_val": threshold}
            )  # fmt: skip
    cols = ["config", "modality", "horizon", "feints", "feints_alarmed", "touches"]
    return pd.DataFrame(rows, columns=[*cols, "touches_anticipated", "threshold_val"])


def _share(flags: np.ndarray) -> float:
    return float(flags.mean()) if len(flags) else float("nan")


def labels_table(hri: HRI) -> pd.DataFrame:
    """DDM labels vs contact truth (±TOLERANCE steps; dpm/label/report.py's matching) per split
    and per test subject, for both score variants of Eq. 3.4."""
    rows = []
    for split in ("train", "val", "test", HELDOUT):
        data, labels = hri.data[split], hri.labels[split]
        groups = [(split, "all", slice(None))]
        if split in ("test", HELDOUT):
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
    if HELDOUT not in hri.data:
        raise InputError(f"--data: no file for the HRI split '{HELDOUT}' (hri.heldout)")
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
        "heldout": heldout_table(hri),
        "feints": feints_table(hri),
    }


def exact_thresholds(frame: pd.DataFrame) -> pd.DataFrame:
    """Threshold columns as the float's repr (round-trips exactly; '%.4f' would not), as
    dpm/render/tables.py writes them."""
    frame = frame.copy()
    for col in [c for c in frame.columns if str(c).startswith("threshold")]:
        frame[col] = [repr(float(v)) for v in frame[col]]
    return frame


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "hri_tables")
    folds = read_folds(args.folds)
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"hri_{name}.csv" for name in TABLES]
    inputs = [args.folds, *args.data, *args.labels, *args.predictions]
    boot = bootstrap_from({"bootstrap": json.loads(args.bootstrap)}, args.seed)
    with Stage("hri_tables", params, inputs=inputs, outputs=outputs, seeds={"seed": args.seed}):
        hri = load(args.data, args.labels, args.predictions, boot)
        tables = build_tables(hri, folds)
        for name, path in zip(TABLES, outputs, strict=True):
            save_csv(path, exact_thresholds(tables[name]))
    test = tables["test"]
    print(f"hri-tables: best test MCC {np.nanmax(test['MCC']):.3f} ({test.iloc[0]['config']})")
    return 0
