"""`dpm seeds-table`: results/tables/seeds.csv, every configuration trained once per seed.

The headline of test.csv (Table 4.2's MCC on bar1_cw test, DDM labels, threshold chosen on
bar1_cw val) for each seed of `pam.seeds`, summarised per configuration: `MCC` is the mean over
the seeds, `MCC_lo` / `MCC_hi` its 95 % interval, `MCC_sd` / `MCC_min` / `MCC_max` the spread of
the per-seed values (`MCC_per_seed`, in `seeds` order). Then one `difference` row per pair of
configurations, A - B, paired: the same seeds' models (seed s of A against seed s of B) on the
same test episodes. `resolved` says whether the difference's interval excludes 0.

The interval is a two-level bootstrap: each replicate draws the seeds with replacement and,
independently, the test episodes with replacement (the same draw for every configuration, so
rows and differences are paired); it covers both the training seed's variance and the test
set's. Seeds from the config only (derive_seed of the global seed).
"""

from __future__ import annotations

import argparse
import itertools
from pathlib import Path

import numpy as np
import pandas as pd

from dpm import metrics
from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import save_csv
from dpm.provenance import Stage
from dpm.scoring import (
    Bootstrap,
    Predictions,
    bootstrap_from,
    load_predictions,
    ordered,
    target,
)

COLUMNS = ["kind", "config", "versus", "seeds", "MCC", "MCC_lo", "MCC_hi", "MCC_sd", "MCC_min"]
COLUMNS += ["MCC_max", "resolved", "MCC_per_seed"]


def replicate_of(path: str | Path, seeds: list[int]) -> int:
    """The training seed of a predictions file: `.../seed{s}/{config}/{scenario}/{split}.npz`
    is seed s, any other (the plain layout) the first of `seeds`."""
    part = Path(path).parts[-4] if len(Path(path).parts) >= 4 else ""
    if part.startswith("seed") and part[4:].isdigit():
        seed = int(part[4:])
        if seed not in seeds:
            raise InputError(f"{path}: seed {seed} is not one of --seeds {seeds}")
        return seed
    return seeds[0]


def per_episode_counts(preds: Predictions, config: str) -> np.ndarray:
    """[E, 4] confusion counts of bar1_cw test per episode at the val threshold (DDM labels)."""
    run = preds.get(config, preds.train, "test")
    y, score = target(run, "ddm"), preds.scores(config, run, "ddm")
    threshold = preds.threshold(config, "ddm", "val")
    assert threshold is not None
    episode = run["episode"].astype(np.int64)
    return metrics.group_counts(y, score, threshold, episode, int(episode.max()) + 1)


def _mcc(counts: np.ndarray) -> np.ndarray:
    tp, fp, fn, tn = np.moveaxis(np.asarray(counts, np.float64), -1, 0)
    return metrics.mcc(tp, fp, fn, tn)


def seeds_table(by_seed: dict[int, Predictions], bootstrap: Bootstrap) -> pd.DataFrame:
    seeds = list(by_seed)
    configs = ordered(by_seed[seeds[0]])
    counts = {c: np.stack([per_episode_counts(by_seed[s], c) for s in seeds]) for c in configs}
    n_ep = {arr.shape[1] for arr in counts.values()}
    if len(n_ep) != 1:
        raise InputError(f"--predictions: the seeds' bar1_cw test sets differ ({n_ep} episodes)")
    b, level = bootstrap.samples, bootstrap.level
    w_ep = metrics.resample_weights(n_ep.pop(), b, derive_seed(bootstrap.seed, "seeds", "ep"))
    w_seed = metrics.resample_weights(len(seeds), b, derive_seed(bootstrap.seed, "seeds", "s"))
    point = {c: _mcc(arr.sum(axis=1)) for c, arr in counts.items()}  # [S]
    # [S, B]: each seed's model on each episode resample; then the seed resample's mean -> [B]
    boot = {c: _mcc(np.einsum("be,sek->sbk", w_ep, arr)) for c, arr in counts.items()}
    q = [(1 - level) / 2, (1 + level) / 2]

    def row(kind: str, config: str, versus: str, per_seed: np.ndarray, draws: np.ndarray) -> dict:
        mean_draws = (w_seed * draws.T).sum(axis=1) / len(seeds)
        lo, hi = (float(v) for v in np.quantile(mean_draws, q))
        return {
            "kind": kind,
            "config": config,
            "versus": versus,
            "seeds": len(seeds),
            "MCC": float(per_seed.mean()),
            "MCC_lo": lo,
            "MCC_hi": hi,
            "MCC_sd": float(per_seed.std(ddof=1)) if len(seeds) > 1 else 0.0,
            "MCC_min": float(per_seed.min()),
            "MCC_max": float(per_seed.max()),
            "resolved": bool(lo > 0 or hi < 0) if kind == "difference" else "",
            "MCC_per_seed": ";".join(f"{v:.4f}" for v in per_seed),
        }

    rows = [row("config", c, "", point[c], boot[c]) for c in configs]
    for a, other in itertools.combinations(configs, 2):
        rows.append(row("difference", a, other, point[a] - point[other], boot[a] - boot[other]))
    return pd.DataFrame(rows)[COLUMNS]


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "seeds_table")
    seeds = [int(s) for s in args.seeds]
    if len(set(seeds)) != len(seeds):
        raise InputError(f"--seeds: {seeds} repeats a seed")
    groups: dict[int, list[str]] = {s: [] for s in seeds}
    for path in args.predictions:
        groups[replicate_of(path, seeds)].append(path)
    missing = [s for s, paths in groups.items() if not paths]
    if missing:
        raise InputError(f"--predictions: no file of seed(s) {missing}")
    bootstrap = bootstrap_from(params, args.seed)
    record = {"seed": args.seed}
    with Stage("seeds_table", params, inputs=args.predictions, outputs=[args.out], seeds=record):
        scenarios = params["scenarios"]
        by_seed = {s: load_predictions(paths, scenarios, bootstrap) for s, paths in groups.items()}
        save_csv(args.out, seeds_table(by_seed, bootstrap))
    return 0
