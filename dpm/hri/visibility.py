"""`dpm hri-visibility`: can the camera see the cue the thesis' PAMs used (§4.2.1: "the human
approaching and lifting his hand")? Computed from the simulator, not from the images.

Per subject session (results/hri/subjects/{name}.npz), over the frames 1 .. LEAD steps before
each contact onset (the frames the PAMs see when p_t+1 .. p_t+5 should fire): the palm's
projected diameter in pixels at hri.resolution (`palm_px`, dpm/hri/privileged.py) and the share
of those frames in which the palm is unoccluded (at least half of its mj_ray rays from the
camera reach it first: `palm_visible` >= 0.5; a palm outside the frame counts as hidden). The
goals (PALM_PX_GOAL pixels across, UNOCCLUDED_GOAL of the frames) are columns of the table, with
whether each subject meets them, so a camera or resolution that misses them shows it. The last
row pools every subject.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.hri.folds import HELDOUT, SPLITS, read_folds
from dpm.hri.privileged import PRIVILEGED
from dpm.io import load_npz, save_csv
from dpm.provenance import Stage

LEAD = 5  # steps before contact: frames t_c - 5 .. t_c - 1
PALM_PX_GOAL = 3.0  # pixels across
UNOCCLUDED_GOAL = 0.8  # share of those frames
VISIBLE = 0.5  # share of the palm's rays that reach it
SHAPES = {"contact": (1, "T"), "palm_px": (1, "T"), "palm_visible": (1, "T")}


def lead_frames(contact: np.ndarray) -> np.ndarray:
    """Steps 1 .. LEAD before each contact onset of a [T] contact series (unique, >= 0)."""
    c = np.asarray(contact, bool)
    onsets = np.flatnonzero(c & ~np.r_[False, c[:-1]])
    steps = (onsets[:, None] - np.arange(1, LEAD + 1)[None, :]).ravel()
    return np.unique(steps[steps >= 0])


def subject_row(name: str, split: str, arrays: dict[str, np.ndarray]) -> dict:
    contact = arrays["contact"][0]
    frames = lead_frames(contact)
    px = arrays["palm_px"][0][frames]
    seen = arrays["palm_visible"][0][frames] >= VISIBLE
    return summary(name, split, int((contact & ~np.r_[False, contact[:-1]]).sum()), px, seen)


def summary(name: str, split: str, touches: int, px: np.ndarray, seen: np.ndarray) -> dict:
    share = float(seen.mean()) if len(seen) else float("nan")
    median = float(np.median(px)) if len(px) else float("nan")
    return {
        "subject": name, "split": split, "touches": touches, "frames": len(px),
        "palm_px_median": median, "palm_px_min": float(px.min()) if len(px) else float("nan"),
        "unoccluded": share, "palm_px_goal": PALM_PX_GOAL, "unoccluded_goal": UNOCCLUDED_GOAL,
        "meets_px": bool(median >= PALM_PX_GOAL),
        "meets_unoccluded": bool(share >= UNOCCLUDED_GOAL),
        "meets": bool(median >= PALM_PX_GOAL and share >= UNOCCLUDED_GOAL),
    }  # fmt: skip


def visibility_table(
    files: list[str], folds: dict[str, list[str]], resolution: int
) -> pd.DataFrame:
    split_of = {s: sp for sp in SPLITS for s in folds[sp]}
    rows, pooled_px, pooled_seen, pooled_touches = [], [], [], 0
    for path in files:
        arrays = load_npz(path, {"contact": (1, "T")})
        missing = [k for k in PRIVILEGED if k not in arrays]
        if missing:
            raise InputError(
                f"{path}: no privileged state ({', '.join(missing)}): rerun dpm simulate-hri"
            )
        load_npz(path, SHAPES)
        frame = arrays.get("frame", arrays.get("depth"))
        if frame is not None and frame.shape[-1] != resolution:
            raise InputError(
                f"{path}: frames of {frame.shape[-1]} px, hri.resolution is {resolution}"
            )
        name = Path(path).stem
        row = subject_row(name, split_of.get(name, HELDOUT), arrays)
        rows.append(row)
        frames = lead_frames(arrays["contact"][0])
        pooled_px.append(arrays["palm_px"][0][frames])
        pooled_seen.append(arrays["palm_visible"][0][frames] >= VISIBLE)
        pooled_touches += row["touches"]
    rows.append(
        summary(
            "all", "all", pooled_touches, np.concatenate(pooled_px), np.concatenate(pooled_seen)
        )
    )
    return pd.DataFrame(rows)


def main(args: argparse.Namespace) -> int:
    """`dpm hri-visibility`: tables/hri_visibility.csv from the subject sessions."""
    params = parse_params(args.params, "hri_visibility")
    folds = read_folds(args.folds)
    with Stage("hri_visibility", params, inputs=[args.folds, *args.subjects], outputs=[args.out]):
        table = visibility_table(args.subjects, folds, int(params["resolution"]))
        save_csv(args.out, table)
    pooled = table.iloc[-1]
    print(
        f"hri-visibility: palm {pooled['palm_px_median']:.2f} px (goal {PALM_PX_GOAL:g}),"
        f" unoccluded {pooled['unoccluded']:.2f} (goal {UNOCCLUDED_GOAL:g}),"
        f" {int(table['meets'][:-1].sum())} of {len(table) - 1} subjects meet both"
    )
    return 0
