"""Binary-classification metrics of the thesis' evaluation (§4.1.2-4.1.3, Tables 4.1-4.3).

Everything here works on a label array `y` (bool/0-1) and a score array `score` (the PAM's
probabilities) of the same shape; a [N, k] pair is pooled over all its cells, which is the
thesis' "Overall" (Table 4.2 counts 4060 positives in 60000 = 6000 samples x 10 horizons).
A prediction is positive when `score >= threshold`.

The MCC-maximising threshold is found exactly: every distinct score value is a candidate (plus
"nothing positive"), and the confusion counts of all candidates come from one sort and one
cumulative sum, so the search is O(n log n) and needs no grid of thresholds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Counts:
    """Confusion counts at one threshold."""

    tp: int
    fp: int
    fn: int
    tn: int

    @property
    def true_pos(self) -> int:  # the thesis' `true+`
        return self.tp

    @property
    def pred_pos(self) -> int:  # the thesis' `pred+`
        return self.tp + self.fp

    @property
    def positives(self) -> int:
        return self.tp + self.fn

    @property
    def precision(self) -> float:
        return float(precision(self.tp, self.fp))

    @property
    def recall(self) -> float:
        return float(recall(self.tp, self.fn))

    @property
    def mcc(self) -> float:
        return float(mcc(self.tp, self.fp, self.fn, self.tn))


def precision(tp: np.ndarray | int, fp: np.ndarray | int) -> np.ndarray:
    """tp / (tp + fp); 0 where nothing is predicted positive (scikit-learn's zero_division=0)."""
    tp, fp = np.asarray(tp, np.float64), np.asarray(fp, np.float64)
    den = tp + fp
    return np.divide(tp, den, out=np.zeros_like(den), where=den > 0)


def recall(tp: np.ndarray | int, fn: np.ndarray | int) -> np.ndarray:
    """tp / (tp + fn); 0 where there are no positives."""
    tp, fn = np.asarray(tp, np.float64), np.asarray(fn, np.float64)
    den = tp + fn
    return np.divide(tp, den, out=np.zeros_like(den), where=den > 0)


def mcc(
    tp: np.ndarray | int, fp: np.ndarray | int, fn: np.ndarray | int, tn: np.ndarray | int
) -> np.ndarray:
    """Matthews correlation coefficient, vectorised over count arrays.

    (TP*TN - FP*FN) / sqrt((TP+FP)(TP+FN)(TN+FP)(TN+FN)); 0 where a factor of the denominator
    is 0 (scikit-learn's convention: an all-one or all-zero prediction carries no correlation).
    Float64 throughout: the product of four counts of 1e5 would overflow int64.
    """
    tp, fp, fn, tn = (np.asarray(a, np.float64) for a in (tp, fp, fn, tn))
    den = np.sqrt((tp + fp) * (tp + fn) * (tn + fp) * (tn + fn))
    num = tp * tn - fp * fn
    return np.divide(num, den, out=np.zeros_like(den), where=den > 0)


def _flat(y: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    y = np.asarray(y)
    score = np.asarray(score, np.float64)
    if y.shape != score.shape:
        raise ValueError(f"labels {y.shape} and scores {score.shape} differ in shape")
    if not np.all(np.isfinite(score)):
        raise ValueError("scores contain NaN or infinity")
    return y.reshape(-1).astype(bool), score.reshape(-1)


def confusion(y: np.ndarray, score: np.ndarray, threshold: float) -> Counts:
    """Confusion counts of the prediction `score >= threshold` against `y` (pooled)."""
    yf, sf = _flat(y, score)
    pred = sf >= threshold
    tp = int(np.count_nonzero(pred & yf))
    fp = int(np.count_nonzero(pred & ~yf))
    fn = int(np.count_nonzero(~pred & yf))
    return Counts(tp=tp, fp=fp, fn=fn, tn=int(yf.size - tp - fp - fn))


def threshold_curve(y: np.ndarray, score: np.ndarray) -> dict[str, np.ndarray]:
    """Counts and MCC at every candidate threshold, highest threshold first.

    Candidates: +inf (nothing positive) and every distinct score value t (positive: score >= t).
    """
    yf, sf = _flat(y, score)
    order = np.argsort(-sf, kind="stable")
    s, ys = sf[order], yf[order]
    # the last index of each run of equal scores: predicting score >= s[i] takes the whole run
    last = np.flatnonzero(np.r_[s[1:] != s[:-1], True]) if s.size else np.array([], int)
    tp = np.r_[0, np.cumsum(ys)[last]].astype(np.int64)
    fp = np.r_[0, last + 1].astype(np.int64) - tp
    pos = int(yf.sum())
    fn = pos - tp
    tn = (yf.size - pos) - fp
    thresholds = np.r_[np.inf, s[last]]
    return {
        "threshold": thresholds,
        "tp": tp,
        "fp": fp,
        "fn": fn,
        "tn": tn,
        "mcc": mcc(tp, fp, fn, tn),
    }


def best_threshold(y: np.ndarray, score: np.ndarray) -> tuple[float, Counts]:
    """The threshold that maximises MCC on (y, score) (§4.1.2: "thresholded to get optimal
    MCC"), and its counts. Ties go to the highest threshold (fewest positives), deterministic.
    """
    curve = threshold_curve(y, score)
    i = int(np.argmax(curve["mcc"]))  # first maximum = highest threshold among ties
    counts = Counts(*(int(curve[c][i]) for c in ("tp", "fp", "fn", "tn")))
    return float(curve["threshold"][i]), counts


def roc(y: np.ndarray, score: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """ROC curve (false-positive rate, true-positive rate), pooled; Fig. 4.3."""
    from sklearn.metrics import roc_curve

    yf, sf = _flat(y, score)
    if yf.all() or not yf.any():
        return np.array([np.nan]), np.array([np.nan])  # undefined with one class
    fpr, tpr, _ = roc_curve(yf, sf, drop_intermediate=True)
    return fpr, tpr


def auc(y: np.ndarray, score: np.ndarray) -> float:
    """Area under the ROC curve; NaN when `y` has only one class (AUC is undefined)."""
    from sklearn.metrics import roc_auc_score

    yf, sf = _flat(y, score)
    if yf.all() or not yf.any():
        return float("nan")
    return float(roc_auc_score(yf, sf))


def summary(y: np.ndarray, score: np.ndarray, threshold: float | None = None) -> dict[str, float]:
    """One table row: true+, pred+, precision, recall, MCC, threshold, AUC (pooled).

    `threshold=None` chooses the MCC-maximising threshold on (y, score) itself (the thesis'
    protocol); a number applies a threshold chosen elsewhere (e.g. on the validation split).
    """
    if threshold is None:
        threshold, counts = best_threshold(y, score)
    else:
        counts = confusion(y, score, threshold)
    return {
        "true+": counts.true_pos,
        "pred+": counts.pred_pos,
        "positives": counts.positives,
        "n": counts.tp + counts.fp + counts.fn + counts.tn,
        "precision": counts.precision,
        "recall": counts.recall,
        "MCC": counts.mcc,
        "threshold": float(threshold),
        "AUC": auc(y, score),
    }


# --- 95 % intervals: a bootstrap over episodes ------------------------------------------------
# The windows of one episode are strongly correlated (one bar passage spans ~10 consecutive
# samples and all k horizons), so the resampling unit is the whole episode: each replicate
# draws the evaluated set's E episodes with replacement and sums their confusion counts. The
# threshold stays the one the protocol chose (it is not re-searched per replicate), so the
# interval is that of the reported operating point.


def group_counts(
    y: np.ndarray, score: np.ndarray, threshold: float, groups: np.ndarray, n_groups: int
) -> np.ndarray:
    """Confusion counts (tp, fp, fn, tn) per group, [G, 4] int64; `groups` [N] labels the rows
    of a [N] or [N, k] pair (every horizon of a sample belongs to its episode)."""
    yf, sf = _flat(y, score)
    g = np.asarray(groups, np.int64).reshape(-1, *([1] * (np.ndim(y) - 1)))
    g = np.broadcast_to(g, np.shape(y)).reshape(-1)
    pred = sf >= threshold
    out = np.empty((n_groups, 4), np.int64)
    for i, cell in enumerate((pred & yf, pred & ~yf, ~pred & yf, ~pred & ~yf)):
        out[:, i] = np.bincount(g[cell], minlength=n_groups)[:n_groups]
    return out


def resample_weights(n_groups: int, samples: int, seed: int) -> np.ndarray:
    """[samples, G]: how often each group is drawn in each bootstrap replicate (rows sum to G)."""
    rng = np.random.default_rng(seed)
    draws = rng.integers(0, n_groups, size=(samples, n_groups))
    weights = np.zeros((samples, n_groups), np.float64)
    np.add.at(weights, (np.arange(samples)[:, None], draws), 1.0)
    return weights


def intervals(
    counts: np.ndarray, weights: np.ndarray, level: float = 0.95
) -> dict[str, tuple[float, float]]:
    """Percentile bootstrap intervals of precision, recall and MCC from per-group counts [G, 4]
    and resampling weights [B, G]: {name: (lo, hi)} at the central `level`."""
    boot = weights @ np.asarray(counts, np.float64)  # [B, 4] counts of each replicate
    tp, fp, fn, tn = boot.T
    values = {
        "precision": precision(tp, fp),
        "recall": recall(tp, fn),
        "MCC": mcc(tp, fp, fn, tn),
    }
    q = [(1 - level) / 2, (1 + level) / 2]
    out = {}
    for name, v in values.items():
        lo, hi = np.quantile(v, q)
        out[name] = (float(lo), float(hi))
    return out
