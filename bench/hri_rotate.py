"""Rotating folds (`hri.rotate`): the HRI experiment once for each rotation of the subjects, so
that every subject is a test subject once, and an interval across people.

    python -m bench.hri_rotate [--rotations 4] [--root results-rotate] [--configfile X.yaml ...]

Rotation r runs `snakemake -j2 {root}-r{r}/tables/hri_test.csv` with `hri.rotate: r` and
`results: {root}-r{r}` on config.yaml (and the overlays): the same subjects, the folds turned
by r test-fold sizes (dpm/hri/folds.py). The babble, the DDM, the subjects' sessions and the
label threshold do not depend on the folds: the first rotation's are copied into the others
(times and bytes kept, so Snakemake reuses them).
Per rotation, from its own tables: the grid's best configuration by validation MCC (HRI.best
of each modality, then the higher of the two), its test MCC at the validation threshold, the
ceiling's and the floor's (SA-only) under the same protocol, the best minus the floor (paired
interval, hri_test.csv `vs_SA_val`) and the best's share of the ceiling. Across rotations:
the mean and a Student-t 95 % interval over folds (each fold's test subjects are other people,
so the folds are the units). Results: bench/results/hri_rotate.json and stdout.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from scipy import stats

from bench.run import machine
from dpm.hri.folds import SPLITS
from dpm.hri.scores import HELDOUT, load

OUT = Path(__file__).parent / "results" / "hri_rotate.json"
SHARED = ("data/babble.npz", "models/ddm.safetensors", "tables/ddm_grid.csv",
          "hri/labels/thresholds.json")  # fmt: skip
SHARED_FIGURES = ("figures/babble_coverage.png", "figures/babble_end_effector.png")


def run_rotation(root: str, r: int, overlays: list[str], jobs: int) -> float:
    """Build rotation r's HRI test table; its wall seconds."""
    res, first = Path(f"{root}-r{r}"), Path(f"{root}-r0")
    res.mkdir(parents=True, exist_ok=True)
    if r > 0:  # the fold-independent stages: the first rotation's outputs and sidecars
        sessions = [p.relative_to(first) for p in (first / "hri" / "subjects").glob("*.npz")]
        for rel in (*SHARED, *SHARED_FIGURES, *map(str, sessions)):
            for suffix in ("", ".prov.json"):
                src, dst = first / f"{rel}{suffix}", res / f"{rel}{suffix}"
                if src.exists() and not dst.exists():
                    dst.parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(src, dst)
    overlay = res / "rotate.yaml"  # the results key is one folder name (the schema)
    overlay.write_text(yaml.safe_dump({"results": str(res), "hri": {"rotate": r}}))
    cmd = ["snakemake", f"-j{jobs}", f"{res}/tables/hri_test.csv", f"{res}/tables/hri_subjects.csv"]
    cmd += ["--configfile", *overlays, str(overlay)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True)
    return time.perf_counter() - t0


def summarise(res: Path) -> dict[str, Any]:
    """One rotation's row from its tables and predictions."""
    hri_dir = res / "hri"
    splits = (*SPLITS, HELDOUT)
    preds = sorted(str(p) for p in (hri_dir / "predictions").glob("*/*.npz"))
    hri = load(
        [str(hri_dir / "data" / f"{s}.npz") for s in splits],
        [str(hri_dir / "labels" / f"{s}.npz") for s in splits],
        preds,
    )
    best = [c for c in (hri.best(m) for m in ("D", "F")) if c is not None]
    best = sorted(best, key=lambda c: (-hri.row(c, "val")["MCC"], c))[0]
    test = pd.read_csv(res / "tables" / "hri_test.csv").set_index("config")
    folds = json.loads((hri_dir / "folds.json").read_text())
    row = test.loc[best]
    return {
        "test_subjects": folds["test"],
        "val_subjects": folds["val"],
        "best": best,
        "best_MCC_val": float(row["MCC_val"]),
        "best_MCC_val_ci": [float(row["MCC_val_lo"]), float(row["MCC_val_hi"])],
        "ceiling_MCC_val": float(test.loc["ceiling", "MCC_val"]),
        "SA_only_MCC_val": float(test.loc["SA-only", "MCC_val"]),
        "best_vs_SA_val": float(row["vs_SA_val"]),
        "best_vs_SA_val_ci": [float(row["vs_SA_val_lo"]), float(row["vs_SA_val_hi"])],
        "share_of_ceiling": float(row["ceiling_share_val"]),
    }


def across(values: list[float], level: float = 0.95) -> dict[str, float]:
    """Mean and Student-t interval over the folds."""
    v = np.asarray(values, np.float64)
    half = stats.t.ppf((1 + level) / 2, len(v) - 1) * v.std(ddof=1) / np.sqrt(len(v))
    return {"mean": float(v.mean()), "lo": float(v.mean() - half), "hi": float(v.mean() + half)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rotations", type=int, default=4)
    parser.add_argument("--root", default="results-rotate")
    parser.add_argument("--configfile", nargs="*", default=[], help="overlays on config.yaml")
    parser.add_argument("--jobs", type=int, default=2)
    args = parser.parse_args()
    root = args.root
    rows = []
    for r in range(args.rotations):
        wall = run_rotation(root, r, args.configfile, args.jobs)
        rows.append({"rotate": r, "wall_s": round(wall, 1), **summarise(Path(f"{root}-r{r}"))})
        print(json.dumps(rows[-1]))
    keys = ("best_MCC_val", "ceiling_MCC_val", "SA_only_MCC_val", "best_vs_SA_val",
            "share_of_ceiling")  # fmt: skip
    result = {
        "machine": machine(),
        "command": "python -m bench.hri_rotate " + " ".join(
            [f"--rotations {args.rotations}", f"--root {args.root}"]
            + ([f"--configfile {' '.join(args.configfile)}"] if args.configfile else [])
        ),
        "rotations": rows,
        "across_folds": {k: across([row[k] for row in rows]) for k in keys},
    }
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result["across_folds"], indent=2))


if __name__ == "__main__":
    main()
