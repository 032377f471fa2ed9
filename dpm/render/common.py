"""Predictions as the tables and figures see them: loading, indexing, and the two protocols.

A predictions file lives at `.../{config}/{scenario}/{split}.npz` (the evaluate rule's layout);
the three path parts say which it is. Protocols (docs/architecture.md, evaluate): the
MCC-maximising threshold is chosen on the evaluated set itself (`set`, the thesis' protocol,
§4.1.2) or on the training scenario's validation split of the same configuration and label kind,
then applied (`val`).
Labels: `ddm` (the DDM's self-supervised labels, the thesis) or `contact` (simulator truth).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from dpm import metrics
from dpm.errors import InputError
from dpm.io import load_npz
from dpm.scenarios import SCENARIOS, TRAIN_SCENARIO, splits

LABELS = ("ddm", "contact")
PROTOCOLS = ("set", "val")
_KEY = {"ddm": "label", "contact": "contact"}
SHAPES = {
    "prob": ("N", "K"),
    "label": ("N", "K"),
    "contact": ("N", "K"),
    "episode": ("N",),
    "t": ("N",),
}


@dataclass
class Predictions:
    """Every predictions file, by (config, scenario, split); configs in first-seen order."""

    runs: dict[tuple[str, str, str], dict[str, np.ndarray]] = field(default_factory=dict)
    configs: list[str] = field(default_factory=list)
    _thresholds: dict[tuple[str, str], float] = field(default_factory=dict)

    def get(self, config: str, scenario: str, split: str) -> dict[str, np.ndarray]:
        try:
            return self.runs[(config, scenario, split)]
        except KeyError:
            raise InputError(
                f"--predictions: no file for config {config}, scenario {scenario}, split {split}"
            ) from None

    def has(self, config: str, scenario: str, split: str) -> bool:
        return (config, scenario, split) in self.runs

    def val_threshold(self, config: str, labels: str) -> float:
        """The MCC-maximising threshold on bar1_cw val, pooled over horizons (`val` protocol)."""
        key = (config, labels)
        if key not in self._thresholds:
            run = self.get(config, TRAIN_SCENARIO, "val")
            self._thresholds[key] = metrics.best_threshold(target(run, labels), run["prob"])[0]
        return self._thresholds[key]

    def threshold(self, config: str, labels: str, protocol: str) -> float | None:
        """None for `set` (choose on the evaluated set itself), a number for `val`."""
        if protocol not in PROTOCOLS:
            raise ValueError(f"unknown threshold protocol {protocol}")
        return None if protocol == "set" else self.val_threshold(config, labels)

    def row(
        self, config: str, scenario: str, split: str, labels: str = "ddm", protocol: str = "set"
    ) -> dict[str, float]:
        """metrics.summary of one file under one protocol (pooled over the k horizons)."""
        run = self.get(config, scenario, split)
        thr = self.threshold(config, labels, protocol)
        return metrics.summary(target(run, labels), run["prob"], thr)


def target(run: dict[str, np.ndarray], labels: str) -> np.ndarray:
    if labels not in LABELS:
        raise ValueError(f"unknown label kind {labels}")
    return run[_KEY[labels]].astype(bool)


def parse_path(path: str | Path) -> tuple[str, str, str]:
    p = Path(path)
    if p.suffix != ".npz" or len(p.parts) < 3:
        raise InputError(
            f"{p}: expected a predictions file .../{{config}}/{{scenario}}/{{split}}.npz"
        )
    config, scenario, split = p.parts[-3], p.parts[-2], p.stem
    if scenario not in SCENARIOS or split not in splits(scenario):
        raise InputError(f"{p}: '{scenario}/{split}' is not a scenario split of dpm.scenarios")
    return config, scenario, split


def load_predictions(paths: Iterable[str | Path]) -> Predictions:
    preds = Predictions()
    for path in paths:
        key = parse_path(path)
        if key in preds.runs:
            raise InputError(f"{path}: given twice in --predictions")
        run = load_npz(path, SHAPES)
        stored = str(run.get("config", key[0]))
        if stored and stored != key[0]:
            raise InputError(f"{path}: holds predictions of {stored}, not {key[0]}")
        preds.runs[key] = run
        if key[0] not in preds.configs:
            preds.configs.append(key[0])
    if not preds.configs:
        raise InputError("--predictions: no files given")
    ks = {run["prob"].shape[1] for run in preds.runs.values()}
    if len(ks) != 1:
        raise InputError(f"--predictions: files disagree on the number of horizons k ({ks})")
    return preds


def ranking(preds: Predictions) -> list[tuple[str, dict[str, float]]]:
    """Configs by Table 4.2's protocol (bar1_cw test, DDM labels, threshold on the set):
    MCC descending, ties by name, so 'the best configuration' is defined once for all outputs."""
    rows = [(c, preds.row(c, TRAIN_SCENARIO, "test")) for c in preds.configs]
    return sorted(rows, key=lambda cr: (-cr[1]["MCC"], cr[0]))


def best_config(preds: Predictions, modality: str | None = None) -> str | None:
    """The best config overall, or the best with the given modality suffix (D, F, DF)."""
    for config, _row in ranking(preds):
        if modality is None or config.split("-")[-1] == modality:
            return config
    return None


def timeline(run: dict[str, np.ndarray], key: str, steps: int | None = None) -> np.ndarray:
    """Rebuild an [E, T] series (label or contact) from the samples' t+1..t+k targets.

    Steps no sample covers (the first j+1 of each episode) are -1 (unknown).
    """
    episode, t, vals = run["episode"].astype(int), run["t"].astype(int), run[key]
    k = vals.shape[1]
    n_ep = int(episode.max()) + 1 if episode.size else 0
    steps = steps or (int(t.max()) + k + 1 if t.size else 0)
    out = np.full((n_ep, steps), -1, np.int8)
    for h in range(k):
        out[episode, t + 1 + h] = vals[:, h]
    return out


def prob_grid(run: dict[str, np.ndarray], steps: int | None = None) -> np.ndarray:
    """prob as [E, T, k] indexed by the prediction time t; NaN where no sample exists."""
    episode, t, prob = run["episode"].astype(int), run["t"].astype(int), run["prob"]
    n_ep = int(episode.max()) + 1 if episode.size else 0
    steps = steps or (int(t.max()) + prob.shape[1] + 1 if t.size else 0)
    out = np.full((n_ep, steps, prob.shape[1]), np.nan, np.float32)
    out[episode, t] = prob
    return out


def onsets(series: np.ndarray) -> list[tuple[int, int]]:
    """(episode, step c) of every event onset: series[e, c] == 1 and series[e, c-1] == 0.

    Unknown steps (-1) never start an event, so an onset is always preceded by a known step.
    """
    prev, cur = series[:, :-1], series[:, 1:]
    e, c = np.nonzero((prev == 0) & (cur == 1))
    return list(zip(e.tolist(), (c + 1).tolist(), strict=True))
