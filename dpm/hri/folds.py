"""Leave-subjects-out folds (thesis §4.2: 9 subjects train, 1 validation, 3 test) and the split
files the shared stages read.

`dpm hri-folds` writes results/hri/folds.json: a seeded permutation of the subjects, cut into
train / val / test; `hri.rotate = r` turns the permutation by r test-fold sizes first (rotating
folds). `dpm hri-split --split X` stacks exactly the fold's subject files into one episodes
file (one episode per subject, plan arrays padded), refusing any other subject's file, so
normalisation, thresholds, early stopping and model selection never see a test subject.
`--split heldout` stacks the held-out kinds' recordings (`hri.heldout`), in no fold.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import load_json, load_npz, save_json, save_npz
from dpm.provenance import Stage

SPLITS = ("train", "val", "test")
HELDOUT = "heldout"  # beyond the thesis: kinds of people outside the training ranges


def assign(params: dict[str, Any], seed: int) -> dict[str, list[str]]:
    """{split: [subject names]}: disjoint, together every subject."""
    n, sizes = params["subjects"], params["folds"]
    if sum(sizes[s] for s in SPLITS) != n:
        raise InputError(
            f"config key 'hri.folds': train + val + test = {sum(sizes.values())},"
            f" but hri.subjects = {n}"
        )
    order = np.random.default_rng(derive_seed(seed, "hri", "folds")).permutation(n)
    order = np.roll(order, -params.get("rotate", 0) * sizes["test"])
    out, start = {}, 0
    for split in SPLITS:
        out[split] = sorted(f"S{i + 1:02d}" for i in order[start : start + sizes[split]])
        start += sizes[split]
    return out


def folds_main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "hri_folds")
    with Stage("hri_folds", params, inputs=[], outputs=[args.out], seeds={"seed": args.seed}):
        save_json(args.out, {"seed": args.seed, **assign(params, args.seed)})
    return 0


def read_folds(path: str) -> dict[str, list[str]]:
    folds = load_json(path)
    if not isinstance(folds, dict) or any(not isinstance(folds.get(s), list) for s in SPLITS):
        raise InputError(f"{path}: needs lists 'train', 'val' and 'test' of subject names")
    return folds


def stack(subjects: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """One episodes file from per-subject files ([1, T, ...] each); plan arrays padded."""
    out: dict[str, np.ndarray] = {}
    width = max(s["plan_t_contact"].shape[1] for s in subjects)
    for key, first in subjects[0].items():
        if first.ndim == 0:
            out[key] = first
            continue
        parts = [s[key] for s in subjects]
        if key.startswith("plan_"):
            fill = False if first.dtype == bool else np.nan
            parts = [
                np.pad(p, ((0, 0), (0, width - p.shape[1])), constant_values=fill) for p in parts
            ]
        out[key] = np.concatenate(parts)
    return out


def split_main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "hri_split")
    folds = read_folds(args.folds)
    if args.split == HELDOUT:
        wanted = list(params.get("heldout", {}))
    elif args.split in SPLITS:
        wanted = folds[args.split]
    else:
        raise InputError(f"--split: '{args.split}' is not one of {[*SPLITS, HELDOUT]}")
    given = {Path(p).stem: p for p in args.subjects}
    if sorted(given) != sorted(wanted):
        raise InputError(
            f"--subjects: {args.split} holds {wanted} ({args.folds}, hri.heldout),"
            f" given {sorted(given)}"
        )
    files = [given[name] for name in wanted]
    with Stage("hri_split", params, inputs=[args.folds, *files], outputs=[args.out]):
        subjects = [
            load_npz(f, {"states": (1, "T", 28), "plan_t_contact": (1, "I")}) for f in files
        ]
        lengths = {s["states"].shape[1] for s in subjects}
        if len(lengths) != 1:
            raise InputError(f"--subjects: sessions differ in length ({sorted(lengths)} steps)")
        arrays = stack(subjects)
        arrays["scenario"] = np.array(f"hri_{args.split}")
        save_npz(args.out, arrays)
    return 0
