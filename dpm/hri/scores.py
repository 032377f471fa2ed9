"""The HRI predictions as the tables and figures see them (thesis §4.2.3-4.2.4).

Predictions live at `.../{config}/{split}.npz` (hri.smk's layout). Protocols as for the bars
(dpm/scoring.py): the MCC-maximising threshold chosen on the evaluated set itself (`set`,
the thesis') or on the validation subjects' predictions of the same configuration (`val`).
"The best configuration" of a modality is the one with the highest validation MCC (ties by
name): test subjects never choose a model.

Intervals: evaluate's percentile bootstrap (dpm/metrics.py `group_counts`, `resample_weights`,
`intervals`), with one interaction (one approach of one subject: from the end of the previous
interaction's return to the end of its own) as the resampling unit instead of a whole episode,
since a split holds only a few subjects (quick profile: 2 test subjects) but tens of approaches.
The threshold is the protocol's and is not re-searched per replicate; the draws are seeded
from the global seed and the split, the same for every config (paired rows).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import astuple, dataclass, field
from pathlib import Path

import numpy as np

from dpm import metrics
from dpm.config import derive_seed
from dpm.errors import InputError
from dpm.hri.folds import HELDOUT, SPLITS
from dpm.io import load_npz
from dpm.robot import CONTROL_DT
from dpm.scoring import SHAPES, Bootstrap, prob_grid

EVAL_SPLITS = (*SPLITS, HELDOUT)

DATA_SHAPES = {"contact": ("E", "T"), "subject": ("E",), "plan_t_contact": ("E", "I")}
LABEL_SHAPES = {"label": ("E", "T")}


@dataclass(frozen=True)
class Where:
    """A selection of a split's samples: at `threshold` (None: the protocol's), p_t+h's column
    (`horizon` = h - 1; None: pooled), one `episode` (None: all)."""

    threshold: float | None = None
    horizon: int | None = None
    episode: int | None = None


@dataclass
class HRI:
    """Split files (data, labels) and predictions by (config, split)."""

    data: dict[str, dict[str, np.ndarray]]
    labels: dict[str, dict[str, np.ndarray]]
    runs: dict[tuple[str, str], dict[str, np.ndarray]] = field(default_factory=dict)
    configs: list[str] = field(default_factory=list)
    bootstrap: Bootstrap = field(default_factory=Bootstrap)

    def run(self, config: str, split: str) -> dict[str, np.ndarray]:
        if (config, split) not in self.runs:
            raise InputError(f"--predictions: no file for config {config}, split {split}")
        return self.runs[(config, split)]

    def threshold(self, config: str) -> float:
        """The `val` protocol's threshold: MCC-optimal on the validation subjects."""
        run = self.run(config, "val")
        return metrics.best_threshold(run["label"].astype(bool), run["prob"])[0]

    def row(
        self,
        config: str,
        split: str,
        protocol: str = "set",
        threshold: float | None = None,
        horizon: int | None = None,
        episode: int | None = None,
    ) -> dict[str, float]:
        """metrics.summary with 95 % intervals (`precision_lo`, ..., `MCC_hi`) of the samples of
        one split (pooled over the k horizons, or p_t+h's column with `horizon` = h - 1; only
        `episode`'s samples if given), at the protocol's threshold or at `threshold`."""
        out, counts = self._counts(config, split, protocol, Where(threshold, horizon, episode))
        weights = self._weights(len(counts), split, episode)
        for name, (lo, hi) in metrics.intervals(counts, weights, self.bootstrap.level).items():
            out[f"{name}_lo"], out[f"{name}_hi"] = lo, hi
        return out

    def paired(self, config: str, other: str, split: str, protocol: str = "set") -> dict:
        """`config`'s pooled MCC minus `other`'s on one split, each at its protocol's threshold,
        with the 95 % interval of the difference: both are scored on the same bootstrap draws
        of interactions (the same weights), so the interval is that of the paired difference.
        Both runs must hold the same samples."""
        a, b = self.run(config, split), self.run(other, split)
        if not all(np.array_equal(a[k], b[k]) for k in ("episode", "t")):
            raise InputError(f"--predictions: {config} and {other} on {split} differ in samples")
        (sa, ca), (sb, cb) = (self._counts(c, split, protocol) for c in (config, other))
        weights = self._weights(len(ca), split, None)
        boot = [metrics.mcc(*(weights @ c.astype(np.float64)).T) for c in (ca, cb)]
        q = [(1 - self.bootstrap.level) / 2, (1 + self.bootstrap.level) / 2]
        lo, hi = np.quantile(boot[0] - boot[1], q)
        return {"diff": sa["MCC"] - sb["MCC"], "lo": float(lo), "hi": float(hi)}

    def _counts(
        self, config: str, split: str, protocol: str, where: Where | None = None
    ) -> tuple[dict[str, float], np.ndarray]:
        """(metrics.summary of a selection, its confusion counts per interaction [G, 4]), the
        interactions with no sample in it left out."""
        threshold, horizon, episode = astuple(where or Where())
        run = self.run(config, split)
        y, prob = run["label"].astype(bool), run["prob"]
        if threshold is None and protocol != "set":
            threshold = self.threshold(config)
        groups, n_groups = interaction_groups(self.data[split], run)
        if episode is not None:
            mine = run["episode"] == episode
            y, prob, groups = y[mine], prob[mine], groups[mine]
        if horizon is not None:
            y, prob = y[:, horizon], prob[:, horizon]
        out = metrics.summary(y, prob, threshold)
        counts = metrics.group_counts(y, prob, out["threshold"], groups, n_groups)
        return out, counts[counts.sum(axis=1) > 0]

    def _weights(self, n_groups: int, split: str, episode: int | None) -> np.ndarray:
        """The bootstrap draws of one split (or one episode of it): seeded by the split alone,
        so that every config's rows are drawn alike (paired)."""
        seed = derive_seed(self.bootstrap.seed, "bootstrap", "hri", split, str(episode))
        return metrics.resample_weights(n_groups, self.bootstrap.samples, seed)

    def best(self, modality: str) -> str | None:
        """The config of this modality (D, F, DF) with the highest validation MCC."""
        cands = [c for c in self.configs if c.split("-")[-1] == modality]
        scored = sorted(cands, key=lambda c: (-self.row(c, "val")["MCC"], c))
        return scored[0] if scored else None


def _split_of(path: str, arrays: dict[str, np.ndarray]) -> str:
    name = str(arrays.get("scenario", ""))
    split = name.removeprefix("hri_") if name.startswith("hri_") else Path(path).stem
    if split not in EVAL_SPLITS:
        raise InputError(f"{path}: not an HRI split file (scenario '{name}')")
    return split


def interaction_groups(data: dict[str, np.ndarray], run: dict[str, np.ndarray]) -> tuple:
    """([N] resampling unit of every sample, number of units): sample (e, t) belongs to the
    first interaction of episode e whose return (`plan_t_back`) is not over at step t; steps
    after an episode's last return form a unit of their own."""
    ends = np.where(np.isfinite(data["plan_t_back"]), data["plan_t_back"], np.inf)
    n_ep, width = ends.shape
    episode, t = run["episode"].astype(np.int64), run["t"].astype(np.float64) * CONTROL_DT
    index = np.zeros(episode.shape, np.int64)
    for e in range(n_ep):
        mine = episode == e
        index[mine] = np.searchsorted(np.sort(ends[e]), t[mine], side="left")
    return episode * (width + 1) + index, n_ep * (width + 1)


def load(
    data: list[str],
    labels: list[str],
    predictions: Iterable[str],
    bootstrap: Bootstrap | None = None,
) -> HRI:
    if len(data) != len(labels):
        raise InputError("--data and --labels need the same number of files")
    hri = HRI(data={}, labels={}, bootstrap=bootstrap or Bootstrap())
    for d, lab in zip(data, labels, strict=True):
        arrays = load_npz(d, DATA_SHAPES)
        split = _split_of(d, arrays)
        hri.data[split] = arrays
        hri.labels[split] = load_npz(lab, LABEL_SHAPES)
        if hri.labels[split]["label"].shape != arrays["contact"].shape:
            raise InputError(f"{lab}: labels do not match the episodes of {d}")
    missing = [s for s in SPLITS if s not in hri.data]
    if missing:
        raise InputError(f"--data: no file for the HRI split(s) {missing}")
    for path in predictions:
        p = Path(path)
        config, split = p.parent.name, p.stem
        if split not in hri.data:
            raise InputError(f"{p}: expected .../{{config}}/{{split}}.npz of a --data split")
        hri.runs[(config, split)] = load_npz(p, SHAPES)
        if config not in hri.configs:
            hri.configs.append(config)
    if not hri.configs:
        raise InputError("--predictions: no files given")
    return hri


def step(t: float) -> int:
    return int(np.floor(t / CONTROL_DT + 1e-9))


def interactions(data: dict[str, np.ndarray], e: int) -> list[dict[str, float]]:
    """Episode e's planned interactions: contact time, feint flag, reach and return (s)."""
    out = []
    for i, tc in enumerate(data["plan_t_contact"][e]):
        if np.isfinite(tc):
            out.append(
                {
                    "t_contact": float(tc),
                    "feint": bool(data["plan_feint"][e, i]),
                    "t_reach": float(data["plan_t_reach"][e, i]),
                    "t_div": float(data["plan_t_div"][e, i]),
                    "t_back": float(data["plan_t_back"][e, i]),
                }
            )
    return out


def anticipation(
    hri: HRI, config: str, split: str, e: int, threshold: float
) -> dict[str, float | int]:
    """Fig. 4.11 and feints for episode e (one subject).

    all_ahead: the share of touches whose contact onset c (simulator truth) every predictor
    p_t+h saw coming, i.e. fired (prob >= threshold) at some t in [c - h - 1, c - 1]; touches too
    early in the session for every predictor's window are left out. feint_alarm: the share of
    feints during whose reach (t_reach .. t_back) any predictor fired.
    """
    fired = touches_ahead(hri, config, split, e, threshold)
    run = hri.run(config, split)
    contact = hri.data[split]["contact"][e].astype(bool)
    grid = np.nan_to_num(prob_grid(run, contact.size)[e], nan=-1.0) >= threshold
    alarms, feints = 0, 0
    for it in interactions(hri.data[split], e):
        if it["feint"]:
            lo, hi = step(it["t_reach"]), min(step(it["t_back"]) + 2, contact.size)
            feints += 1
            alarms += bool(grid[lo:hi].any())
    return {
        "touches": len(fired),
        "feints": feints,
        "all_ahead": float(fired.all(axis=1).mean()) if len(fired) else float("nan"),
        "feint_alarm": alarms / feints if feints else float("nan"),
    }


def touches_ahead(hri: HRI, config: str, split: str, e: int, threshold: float) -> np.ndarray:
    """[touches, k] bool: for each scoreable touch of episode e (`anticipation`), whether p_t+h
    fired (prob >= threshold) at some t in [c - h - 1, c - 1] before its contact onset c."""
    run = hri.run(config, split)
    contact = hri.data[split]["contact"][e].astype(bool)
    grid = prob_grid(run, contact.size)[e]  # [T, k], NaN where no sample
    fired = np.nan_to_num(grid, nan=-1.0) >= threshold
    k = grid.shape[1]
    rows = []
    for it in interactions(hri.data[split], e):
        lo, hi = step(it["t_reach"]), min(step(it["t_back"]) + 2, contact.size)
        hits = np.flatnonzero(contact[lo:hi])
        if it["feint"] or not hits.size:
            continue
        c = lo + int(hits[0])
        if c - k - 1 < 0 or np.isnan(grid[c - k - 1 : c]).all():
            continue
        rows.append([fired[max(c - h - 1, 0) : c, h - 1].any() for h in range(1, k + 1)])
    return np.array(rows, bool).reshape(-1, k)


def feint_alarms(hri: HRI, config: str, split: str, threshold: float) -> list[tuple[int, list]]:
    """Beyond the thesis (the feint curve): for every feint of the split, the steps d before
    its would-be contact at which it left its touch's plan, and for each predictor p_t+h
    whether it fired (prob >= threshold) at some t whose target step t + h lies within the
    feint's reach (t_reach .. t_back, as `anticipation`)."""
    run = hri.run(config, split)
    contact = hri.data[split]["contact"]
    grid = np.nan_to_num(prob_grid(run, contact.shape[1]), nan=-1.0) >= threshold
    k = grid.shape[2]
    out = []
    for e in range(contact.shape[0]):
        for it in interactions(hri.data[split], e):
            if not it["feint"]:
                continue
            lo, hi = step(it["t_reach"]), min(step(it["t_back"]) + 2, contact.shape[1])
            d = int(round((it["t_contact"] - it["t_div"]) / CONTROL_DT))
            fired = [grid[e, max(lo - h, 0) : max(hi - h, 0), h - 1].any() for h in range(1, k + 1)]
            out.append((d, [bool(f) for f in fired]))
    return out
