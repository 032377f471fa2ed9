"""Scoring predictions: loading, indexing, protocols, intervals, the best configuration.

The layer above dpm/metrics.py that the tables and figures (dpm/render/), the HRI experiment
(dpm/hri/) and the benchmarks share.

A predictions file lives at `.../{config}/{scenario}/{split}.npz` (the evaluate rule's layout);
the three path parts say which it is. Protocols (docs/experiments.md, Evaluate): the
MCC-maximising threshold is chosen on the training scenario's validation split of the same
configuration and label kind, then applied (`val`, the headline), or on the evaluated set itself
(`set`, the thesis' protocol, §4.1.2). Labels: `ddm` (the DDM's self-supervised labels, the
thesis) or `contact` (simulator truth). Every rate carries a 95 % bootstrap interval over the
set's episodes at the protocol's threshold (dpm.metrics.intervals), and an onset-only MCC over
the windows with no perturbation at t-1 and t. "The best configuration" is chosen on validation
data only.

Baselines: `SA-only` (pam.baselines) is a trained model without frames (dpm/pam/model.py): it has
predictions files and both protocols like any configuration, but is never ranked, so "the best
configuration" is always a vision model. `persistence` predicts label[t+h] := label[t-1] for
every h (from the labels alone, no model), scored on the same sets, windows and intervals as the
models; its predictions are 0/1, so it has no threshold to choose (1 under both protocols).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dpm import metrics
from dpm.config import derive_seed
from dpm.errors import InputError
from dpm.io import load_npz
from dpm.scenarios import names, primary, splits

LABELS = ("ddm", "contact")
PROTOCOLS = ("val", "set")
PERSISTENCE = "persistence"
BASELINES = (PERSISTENCE,)  # label rules: no model, no predictions file
MODEL_BASELINES = ("SA-only",)  # trained baselines (pam.baselines): files, but never ranked
_KEY = {"ddm": "label", "contact": "contact"}
SHAPES = {
    "prob": ("N", "K"),
    "label": ("N", "K"),
    "contact": ("N", "K"),
    "label_recent": ("N", 2),
    "contact_recent": ("N", 2),
    "episode": ("N",),
    "t": ("N",),
}
RATES = ("precision", "recall", "MCC")


@dataclass(frozen=True)
class Bootstrap:
    """Episode bootstrap settings (config `evaluate.bootstrap`; seed from the global seed)."""

    samples: int = 1000
    level: float = 0.95
    seed: int = 0


@dataclass
class Predictions:
    """Every predictions file, by (config, scenario, split); configs in first-seen order."""

    runs: dict[tuple[str, str, str], dict[str, np.ndarray]] = field(default_factory=dict)
    configs: list[str] = field(default_factory=list)
    bootstrap: Bootstrap = field(default_factory=Bootstrap)
    scenarios: dict[str, dict[str, Any]] = field(default_factory=dict)  # scenarios.catalogue
    _thresholds: dict[tuple[str, str], float] = field(default_factory=dict)
    _weights: dict[tuple[str, str], np.ndarray] = field(default_factory=dict)

    @property
    def names(self) -> dict[str, str]:
        """Scenario slug -> the name the tables print, in the config's order."""
        return names(self.scenarios)

    @property
    def train(self) -> str:
        """The primary training scenario: its val split selects, its test split is the test set."""
        return primary(self.scenarios)

    def get(self, config: str, scenario: str, split: str) -> dict[str, np.ndarray]:
        """One file's arrays; a baseline reads the first model's file (same samples, targets)."""
        key = (self.configs[0] if config in BASELINES and self.configs else config, scenario, split)
        try:
            return self.runs[key]
        except KeyError:
            raise InputError(
                f"--predictions: no file for config {config}, scenario {scenario}, split {split}"
            ) from None

    def has(self, config: str, scenario: str, split: str) -> bool:
        if config in BASELINES:
            return bool(self.configs) and self.has(self.configs[0], scenario, split)
        return (config, scenario, split) in self.runs

    def scores(self, config: str, run: dict[str, np.ndarray], labels: str) -> np.ndarray:
        """The scores [N, k] that `config` gives `run`'s samples (the model's prob, or a
        baseline's 0/1 predictions from the same label kind)."""
        if config == PERSISTENCE:  # label[t+h] := label[t-1] for every h
            prev = run[f"{_KEY[labels]}_recent"][:, :1].astype(np.float32)
            return np.repeat(prev, run["prob"].shape[1], axis=1)
        return run["prob"]

    def val_threshold(self, config: str, labels: str) -> float:
        """The MCC-maximising threshold on bar1_cw val, pooled over horizons (`val` protocol).
        A baseline's predictions are 0/1 and used as they are: threshold 1."""
        if config in BASELINES:
            return 1.0
        key = (config, labels)
        if key not in self._thresholds:
            run = self.get(config, self.train, "val")
            score = self.scores(config, run, labels)
            self._thresholds[key] = metrics.best_threshold(target(run, labels), score)[0]
        return self._thresholds[key]

    def val_mcc(self, config: str, labels: str = "ddm") -> float:
        """The selection criterion: MCC on bar1_cw val at the val threshold (pooled)."""
        run = self.get(config, self.train, "val")
        score = self.scores(config, run, labels)
        return metrics.confusion(target(run, labels), score, self.val_threshold(config, labels)).mcc

    def threshold(self, config: str, labels: str, protocol: str) -> float | None:
        """None for `set` (choose on the evaluated set itself), a number for `val`."""
        if protocol not in PROTOCOLS:
            raise ValueError(f"unknown threshold protocol {protocol}")
        if config in BASELINES:
            return 1.0  # nothing to choose: both protocols apply the baseline's own rule
        return None if protocol == "set" else self.val_threshold(config, labels)

    def weights(self, scenario: str, split: str, n_episodes: int) -> np.ndarray:
        """Bootstrap weights [B, E] of one set; the same draws for every config and protocol,
        so the intervals of two rows on one set are paired."""
        key = (scenario, split)
        if key not in self._weights:
            seed = derive_seed(self.bootstrap.seed, "bootstrap", scenario, split)
            self._weights[key] = metrics.resample_weights(n_episodes, self.bootstrap.samples, seed)
        return self._weights[key]

    def row(
        self,
        config: str,
        scenario: str,
        split: str,
        labels: str = "ddm",
        protocol: str = "val",
        horizon: int | None = None,
        threshold: float | None = None,
    ) -> dict[str, float]:
        """metrics.summary of one set under one protocol (pooled over the k horizons, or only
        p_t+h's column with `horizon` = h - 1), with 95 % intervals and the onset-only MCC.
        `threshold` overrides the protocol's."""
        run = self.get(config, scenario, split)
        y, score = target(run, labels), self.scores(config, run, labels)
        if threshold is None:
            threshold = self.threshold(config, labels, protocol)
        if horizon is not None:
            y, score = y[:, horizon], score[:, horizon]
        out = metrics.summary(y, score, threshold)
        thr = out["threshold"]
        episode = run["episode"].astype(np.int64)
        n_ep = int(episode.max()) + 1 if episode.size else 0
        w = self.weights(scenario, split, n_ep)
        level = self.bootstrap.level
        counts = metrics.group_counts(y, score, thr, episode, n_ep)
        for name, (lo, hi) in metrics.intervals(counts, w, level).items():
            out[f"{name}_lo"], out[f"{name}_hi"] = lo, hi
        quiet = onset_windows(run, labels)
        onset = metrics.group_counts(y[quiet], score[quiet], thr, episode[quiet], n_ep)
        out["MCC_onset"] = metrics.Counts(*(int(v) for v in onset.sum(axis=0))).mcc
        lo, hi = metrics.intervals(onset, w, level)["MCC"]
        out["MCC_onset_lo"], out["MCC_onset_hi"] = lo, hi
        out["onset_windows"] = int(quiet.sum())
        return out


def target(run: dict[str, np.ndarray], labels: str) -> np.ndarray:
    if labels not in LABELS:
        raise ValueError(f"unknown label kind {labels}")
    return run[_KEY[labels]].astype(bool)


def onset_windows(run: dict[str, np.ndarray], labels: str) -> np.ndarray:
    """[N] bool: samples with no perturbation (of that label kind) at t-1 and t, where every
    positive target is a perturbation still to come, not one already under way."""
    return ~run[f"{_KEY[labels]}_recent"].astype(bool).any(axis=1)


def parse_path(path: str | Path, scenarios: dict[str, dict[str, Any]]) -> tuple[str, str, str]:
    p = Path(path)
    if p.suffix != ".npz" or len(p.parts) < 3:
        raise InputError(
            f"{p}: expected a predictions file .../{{config}}/{{scenario}}/{{split}}.npz"
        )
    config, scenario, split = p.parts[-3], p.parts[-2], p.stem
    if scenario not in scenarios or split not in splits(scenarios, scenario):
        raise InputError(f"{p}: '{scenario}/{split}' is not a split of the config's scenarios")
    if config in BASELINES:
        raise InputError(f"{p}: '{config}' is a baseline's name, not a configuration")
    return config, scenario, split


def load_predictions(
    paths: Iterable[str | Path],
    scenarios: dict[str, dict[str, Any]],
    bootstrap: Bootstrap | None = None,
) -> Predictions:
    """Every predictions file of `paths`; `scenarios`: the config's (scenarios.catalogue)."""
    preds = Predictions(bootstrap=bootstrap or Bootstrap(), scenarios=dict(scenarios))
    for path in paths:
        key = parse_path(path, preds.scenarios)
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


def bootstrap_from(params: dict, seed: int) -> Bootstrap:
    """Bootstrap settings from the evaluate section and the global seed."""
    cfg = params.get("bootstrap", {})
    return Bootstrap(
        samples=int(cfg.get("samples", 1000)), level=float(cfg.get("level", 0.95)), seed=seed
    )


def ranking(preds: Predictions) -> list[tuple[str, float]]:
    """Configs by validation MCC (bar1_cw val, DDM labels, at the val threshold), descending,
    ties by name: 'the best configuration' is chosen on validation data only, once for all
    tables and figures. Baselines are never ranked."""
    rows = [(c, preds.val_mcc(c)) for c in preds.configs if c not in MODEL_BASELINES]
    return sorted(rows, key=lambda cr: (-cr[1], cr[0]))


def ordered(preds: Predictions) -> list[str]:
    """Table rows: configs in selection order (validation MCC), then the trained baselines
    (SA-only) present, then persistence."""
    trained = [c for c in MODEL_BASELINES if c in preds.configs]
    return [c for c, _ in ranking(preds)] + trained + list(BASELINES)


def best_config(preds: Predictions, modality: str | None = None) -> str | None:
    """The best config overall, or the best with the given modality suffix (D, F, DF)."""
    for config, _mcc in ranking(preds):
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
