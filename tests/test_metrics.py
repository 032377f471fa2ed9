"""dpm.metrics against hand-computed cases, scikit-learn, and a brute-force threshold search."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sklearn.metrics import matthews_corrcoef, roc_auc_score

from dpm import metrics

# 8 cells; at threshold 0.5: predicted positive = {0, 1, 2}; tp = {0, 1}, fp = {2}, fn = {4}
Y = np.array([1, 1, 0, 0, 1, 0, 0, 0])
S = np.array([0.9, 0.8, 0.7, 0.3, 0.2, 0.1, 0.4, 0.05])


def test_confusion_precision_recall_mcc_by_hand() -> None:
    c = metrics.confusion(Y, S, 0.5)
    assert (c.tp, c.fp, c.fn, c.tn) == (2, 1, 1, 4)
    assert c.true_pos == 2 and c.pred_pos == 3 and c.positives == 3
    assert c.precision == pytest.approx(2 / 3)
    assert c.recall == pytest.approx(2 / 3)
    # (2*4 - 1*1) / sqrt(3 * 3 * 5 * 5) = 7 / 15
    assert c.mcc == pytest.approx(7 / 15)


def test_threshold_is_inclusive() -> None:
    c = metrics.confusion(Y, S, 0.7)  # score 0.7 itself counts as positive
    assert c.pred_pos == 3


def test_degenerate_cases_are_zero_not_nan() -> None:
    assert float(metrics.mcc(0, 0, 3, 5)) == 0.0  # nothing predicted positive
    assert float(metrics.mcc(3, 5, 0, 0)) == 0.0  # everything predicted positive
    assert float(metrics.precision(0, 0)) == 0.0
    assert float(metrics.recall(0, 0)) == 0.0
    assert float(metrics.mcc(4, 0, 0, 4)) == 1.0
    assert float(metrics.mcc(0, 4, 4, 0)) == -1.0


def test_mcc_does_not_overflow_large_counts() -> None:
    # products of four counts ~1e7 are 1e28: beyond int64
    v = float(metrics.mcc(10**7, 10**7, 10**7, 3 * 10**7))
    assert math.isfinite(v)
    assert v == pytest.approx((3e14 - 1e14) / math.sqrt(2e7 * 2e7 * 4e7 * 4e7))


def test_auc_by_hand() -> None:
    # positives {0.35, 0.8}, negatives {0.1, 0.4}: 3 of 4 pairs ordered right
    assert metrics.auc(np.array([0, 0, 1, 1]), np.array([0.1, 0.4, 0.35, 0.8])) == 0.75
    # a tie between a positive and a negative counts one half
    assert metrics.auc(np.array([0, 1]), np.array([0.5, 0.5])) == 0.5
    assert metrics.auc(np.array([0, 0, 1]), np.array([0.1, 0.2, 0.9])) == 1.0
    assert math.isnan(metrics.auc(np.zeros(4), np.arange(4.0)))


def test_roc_endpoints() -> None:
    fpr, tpr = metrics.roc(np.array([0, 0, 1, 1]), np.array([0.1, 0.4, 0.35, 0.8]))
    assert fpr[0] == 0 and tpr[0] == 0 and fpr[-1] == 1 and tpr[-1] == 1
    assert np.trapezoid(tpr, fpr) == pytest.approx(0.75)


def _brute_force(y: np.ndarray, s: np.ndarray) -> float:
    """Best MCC over every distinct score, every midpoint between them, and +/- inf."""
    u = np.unique(s)
    cands = np.r_[-np.inf, u, (u[1:] + u[:-1]) / 2, np.inf]
    best = -2.0
    for t in cands:
        pred = (s >= t).astype(int)
        best = max(best, matthews_corrcoef(y.ravel(), pred.ravel()))
    return best


@pytest.mark.parametrize("seed", range(6))
def test_threshold_search_finds_the_maximum(seed: int) -> None:
    rng = np.random.default_rng(seed)
    y = rng.random((40, 3)) < 0.2
    # rounded scores: plenty of ties, which is where an off-by-one would show
    s = np.round(np.clip(0.3 * y + rng.normal(0.3, 0.2, y.shape), 0, 1), 1).astype(np.float32)
    thr, counts = metrics.best_threshold(y, s)
    assert counts.mcc == pytest.approx(_brute_force(y, s), abs=1e-12)
    # the returned threshold reproduces the returned counts, and is a score value
    assert metrics.confusion(y, s, thr) == counts
    assert thr in set(s.ravel().tolist())
    assert metrics.confusion(y, s, thr).mcc == pytest.approx(
        matthews_corrcoef(y.ravel(), (s >= thr).ravel())
    )


def test_threshold_curve_matches_direct_counts() -> None:
    rng = np.random.default_rng(7)
    y = rng.random(200) < 0.3
    s = np.round(rng.random(200), 2)
    curve = metrics.threshold_curve(y, s)
    assert curve["threshold"][0] == np.inf and curve["tp"][0] == 0 and curve["fp"][0] == 0
    assert np.all(np.diff(curve["threshold"][1:]) < 0)  # distinct, descending
    for i in range(0, len(curve["threshold"]), 7):
        c = metrics.confusion(y, s, curve["threshold"][i])
        assert (c.tp, c.fp, c.fn, c.tn) == tuple(int(curve[k][i]) for k in ("tp", "fp", "fn", "tn"))


def test_ties_go_to_the_highest_threshold() -> None:
    # >= 0.9: tp 1, fp 0, fn 1, tn 2; >= 0.4: tp 2, fp 1, fn 0, tn 1; both MCC = 2 / sqrt(12)
    y = np.array([1, 0, 1, 0])
    s = np.array([0.9, 0.6, 0.4, 0.1])
    curve = metrics.threshold_curve(y, s)
    assert curve["mcc"][1] == curve["mcc"][3] == pytest.approx(2 / math.sqrt(12))
    thr, c = metrics.best_threshold(y, s)
    assert thr == 0.9 and (c.tp, c.fp) == (1, 0)


def test_summary_pools_horizons_and_applies_a_given_threshold() -> None:
    y = np.stack([Y, Y[::-1]], axis=1)  # [8, 2]
    s = np.stack([S, S[::-1]], axis=1)
    row = metrics.summary(y, s, threshold=0.5)
    assert (row["true+"], row["pred+"], row["positives"], row["n"]) == (4, 6, 6, 16)
    assert row["MCC"] == pytest.approx(7 / 15)
    assert row["AUC"] == pytest.approx(roc_auc_score(y.ravel(), s.ravel()))
    best = metrics.summary(y, s)
    assert best["MCC"] >= row["MCC"]
    assert best["MCC"] == pytest.approx(_brute_force(y, s))


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="shape"):
        metrics.confusion(np.zeros(3), np.zeros(4), 0.5)
    with pytest.raises(ValueError, match="NaN"):
        metrics.best_threshold(np.zeros(3), np.array([0.1, np.nan, 0.2]))


def test_group_counts_split_the_pooled_counts_by_episode() -> None:
    y = np.stack([Y, Y[::-1]], axis=1)  # [8, 2]: both horizons of a sample share its episode
    s = np.stack([S, S[::-1]], axis=1)
    groups = np.array([0, 0, 0, 1, 1, 1, 2, 2])
    per = metrics.group_counts(y, s, 0.5, groups, 4)
    assert per.shape == (4, 4) and per[3].tolist() == [0, 0, 0, 0]  # an empty group
    pooled = metrics.confusion(y, s, 0.5)
    assert per.sum(axis=0).tolist() == [pooled.tp, pooled.fp, pooled.fn, pooled.tn]
    # episode 0 = samples 0-2: horizon 0 has tp 0.9, 0.8 and fp 0.7; horizon 1 (reversed) 0.05,
    # 0.4, 0.1 against labels 0, 0, 0: three tn
    assert per[0].tolist() == [2, 1, 0, 3]


def test_bootstrap_resamples_whole_groups_deterministically() -> None:
    w = metrics.resample_weights(5, 200, seed=11)
    assert w.shape == (200, 5) and (w.sum(axis=1) == 5).all()
    assert np.array_equal(w, metrics.resample_weights(5, 200, seed=11))
    assert not np.array_equal(w, metrics.resample_weights(5, 200, seed=12))
    # a single episode has nothing to resample: the interval is the point
    one = metrics.intervals(np.array([[3, 1, 1, 5]]), metrics.resample_weights(1, 50, 0))
    point = metrics.Counts(3, 1, 1, 5)
    assert one["MCC"] == (pytest.approx(point.mcc),) * 2
    assert one["precision"] == (0.75, 0.75)


def test_bootstrap_interval_matches_a_naive_loop() -> None:
    rng = np.random.default_rng(3)
    counts = rng.integers(0, 30, size=(6, 4))
    w = metrics.resample_weights(6, 400, seed=5)
    got = metrics.intervals(counts, w, level=0.9)
    draws = np.random.default_rng(5).integers(0, 6, size=(400, 6))  # the same draws, by hand
    mccs = [metrics.Counts(*(int(v) for v in counts[d].sum(axis=0))).mcc for d in draws]
    assert got["MCC"] == pytest.approx(tuple(np.quantile(mccs, [0.05, 0.95])))
    lo, hi = got["MCC"]
    assert lo < metrics.Counts(*(int(v) for v in counts.sum(axis=0))).mcc < hi
