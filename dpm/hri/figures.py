"""`dpm hri-figures`: the HRI figures (thesis §4.2) as PNG, from the test subjects' files.

hri_approach.png     a test subject walking up and reaching, depth and grayscale (cf. Fig. 4.7's
                     camera views)
hri_ddm_score.png    Fig. 4.7a: the DDM's perturbation score over a session, touches and feints
                     marked, the contact truth shaded
hri_predictions.png  Fig. 4.9: contact truth and the p_t+1..p_t+k activations over time of the best
                     depth and frame configs (by validation MCC), per test subject
hri_ahead.png        Fig. 4.11: per test subject, the share of touches all k predictors saw coming
hri_feint_alarms.png beyond the thesis: over the threshold, the feints' false-alarm rate against the
                     share of touches all predictors saw coming (test subjects pooled)
hri_feint_curve.png  beyond the thesis (the feint curve): each predictor p_t+h's false alarms on
                     feints against the steps before the would-be contact the feint diverged
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from dpm.config import parse_params
from dpm.hri.scores import HRI, anticipation, feint_alarms, interactions, load, step
from dpm.io import save_figure
from dpm.provenance import Stage
from dpm.robot import CONTROL_DT
from dpm.scoring import prob_grid

FIGURES = ("approach", "ddm_score", "predictions", "ahead", "feint_alarms", "feint_curve")
FLOOR = 1e-3  # where a score of 0 is drawn (log axis)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _first_touch(hri: HRI, e: int) -> dict[str, float] | None:
    return next((it for it in interactions(hri.data["test"], e) if not it["feint"]), None)


def approach_figure(hri: HRI) -> Any:
    plt = _plt()
    data = hri.data["test"]
    e = next((e for e in range(len(data["subject"])) if _first_touch(hri, e)), 0)
    touch = _first_touch(hri, e)
    c = step(touch["t_contact"]) if touch else data["contact"].shape[1] // 2
    steps = np.linspace(max(c - 14, 0), min(c + 1, data["contact"].shape[1] - 1), 8).astype(int)
    near, far = float(data["camera_near"]), float(data["camera_far"])
    fig, axes = plt.subplots(2, len(steps), figsize=(1.6 * len(steps), 3.6), squeeze=False)
    for col, t in enumerate(steps):
        hit = bool(data["contact"][e, t])
        axes[0, col].imshow(data["frame"][e, t], cmap="gray", vmin=0, vmax=255)
        depth = data["depth"][e, t].astype(np.float32)
        axes[1, col].imshow(depth, cmap="viridis_r", vmin=near, vmax=min(far, 6.0))
        axes[0, col].set_title(
            f"{t * CONTROL_DT:.1f} s" + (" contact" if hit else ""),
            fontsize=8,
            color="red" if hit else "black",
        )
        for ax in axes[:, col]:
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0, 0].set_ylabel("grayscale", fontsize=8)
    axes[1, 0].set_ylabel("depth (m)", fontsize=8)
    fig.suptitle(f"subject {data['subject'][e]} walks up and touches the moving arm", fontsize=10)
    fig.tight_layout()
    return fig


def _mark(ax: Any, hri: HRI, e: int) -> None:
    """Touches (solid) and feints (dashed) at their planned contact times."""
    for it in interactions(hri.data["test"], e):
        ax.axvline(
            it["t_contact"],
            color="0.5" if it["feint"] else "black",
            linestyle="--" if it["feint"] else "-",
            linewidth=0.8,
        )


def ddm_score_figure(hri: HRI) -> Any:
    plt = _plt()
    data, labels = hri.data["test"], hri.labels["test"]
    e = 0
    n_t = data["contact"].shape[1]
    time = np.arange(n_t - 1) * CONTROL_DT
    fig, ax = plt.subplots(figsize=(9, 3))
    ax.semilogy(time, np.clip(labels["score"][e, :-1], FLOOR, None), lw=0.8, label="DDM score")
    ax.axhline(float(labels["threshold"]), color="red", lw=0.8, label="threshold")
    contact = data["contact"][e, :-1].astype(bool)
    ax.fill_between(time, FLOOR, 1, where=contact, color="orange", alpha=0.4,
                    transform=ax.get_xaxis_transform(), label="contact (simulator)")  # fmt: skip
    _mark(ax, hri, e)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("perturbation score")
    ax.set_title(
        f"subject {data['subject'][e]}: touches (solid) and feints (dashed) at their contact times"
    )
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    return fig


def predictions_figure(hri: HRI) -> Any:
    plt = _plt()
    data = hri.data["test"]
    configs = [c for c in (hri.best("D"), hri.best("F")) if c]
    n_sub = len(data["subject"])
    fig, axes = plt.subplots(
        n_sub, len(configs), figsize=(6 * len(configs), 2.4 * n_sub), squeeze=False
    )
    n_t = data["contact"].shape[1]
    for col, config in enumerate(configs):
        run, thr = hri.run(config, "test"), hri.threshold(config)
        grid = prob_grid(run, n_t)
        k = grid.shape[2]
        for e in range(n_sub):
            ax = axes[e, col]
            truth = data["contact"][e].astype(float)
            fired = (np.nan_to_num(grid[e], nan=0.0) >= thr).T.astype(float)  # [k, T]
            img = np.vstack([truth[None], np.zeros((1, n_t)), fired])
            ax.imshow(img, aspect="auto", cmap="Reds", interpolation="nearest",
                      extent=(0, n_t * CONTROL_DT, k + 1.5, -0.5))  # fmt: skip
            ax.set_yticks([0, 2, k + 1], ["GT", "p_t+1", f"p_t+{k}"], fontsize=7)
            ax.set_title(f"{config}, subject {data['subject'][e]}", fontsize=9)
            _mark(ax, hri, e)
        axes[-1, col].set_xlabel("time (s)")
    fig.tight_layout()
    return fig


def subjects_figure(hri: HRI) -> Any:
    plt = _plt()
    data = hri.data["test"]
    subjects = list(data["subject"].astype(str))
    fig, ax = plt.subplots(figsize=(1.6 + 1.4 * len(subjects), 3))
    x = np.arange(len(subjects))
    for i, modality in enumerate(("D", "F")):
        config = hri.best(modality)
        if config is None:
            continue
        thr = hri.threshold(config)
        share = [anticipation(hri, config, "test", e, thr)["all_ahead"] for e in x]
        ax.bar(x + (i - 0.5) * 0.38, np.nan_to_num(share), 0.36, label=config)
    ax.set_xticks(x, subjects)
    ax.set_ylim(0, 1)
    ax.set_ylabel("touches all predictors saw coming")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def feint_alarms_figure(hri: HRI) -> Any:
    plt = _plt()
    subjects = range(len(hri.data["test"]["subject"]))
    fig, ax = plt.subplots(figsize=(5, 3.6))
    for modality, colour in (("D", "tab:blue"), ("F", "tab:orange")):
        config = hri.best(modality)
        if config is None:
            continue
        rates = []
        prob = hri.run(config, "test")["prob"]
        for thr in np.unique(np.quantile(prob, np.linspace(0.5, 1.0, 41))):
            per = [anticipation(hri, config, "test", e, thr) for e in subjects]
            touches, feints = sum(p["touches"] for p in per), sum(p["feints"] for p in per)
            ahead = sum(p["all_ahead"] * p["touches"] for p in per if p["touches"])
            alarms = sum(p["feint_alarm"] * p["feints"] for p in per if p["feints"])
            rates.append((alarms / max(feints, 1), ahead / max(touches, 1)))
        x, y = np.array(rates).T
        ax.plot(x, y, "-", color=colour, label=config)
        val = [anticipation(hri, config, "test", e, hri.threshold(config)) for e in subjects]
        vx = np.nanmean([p["feint_alarm"] for p in val])
        vy = np.nanmean([p["all_ahead"] for p in val])
        ax.plot([vx], [vy], "o", color=colour)
    ax.set_xlim(-0.02, 1.02)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("feints with a false alarm")
    ax.set_ylabel("touches all predictors saw coming")
    ax.set_title("over the threshold (dot: validation threshold)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def feint_curve_figure(hri: HRI) -> Any:
    """Per modality's best config, test subjects pooled: the share of feints that diverged d
    steps before the would-be contact on which p_t+h fired; top row at the validation threshold,
    bottom row at the threshold chosen on the test subjects (Table 4.8's protocol)."""
    plt = _plt()
    configs = [c for c in (hri.best("D"), hri.best("F")) if c]
    cols = max(len(configs), 1)
    fig, axes = plt.subplots(2, cols, figsize=(5 * cols, 6.4), squeeze=False, sharey=True)
    for col, config in enumerate(configs):
        thresholds = (("validation", hri.threshold(config)),
                      ("test-set", hri.row(config, "test")["threshold"]))  # fmt: skip
        for row, (name, thr) in enumerate(thresholds):
            ax = axes[row, col]
            alarms = feint_alarms(hri, config, "test", thr)
            if not alarms:
                continue
            ds = sorted({d for d, _ in alarms})
            fired = {d: np.array([f for dd, f in alarms if dd == d], float) for d in ds}
            k = len(alarms[0][1])
            colours = plt.cm.viridis(np.linspace(0, 0.9, k))
            for h in range(k):
                ax.plot(ds, [fired[d][:, h].mean() for d in ds], "o-", ms=3, lw=1,
                        color=colours[h], label=f"p_t+{h + 1}")  # fmt: skip
            for d in ds:
                ax.annotate(f"n={len(fired[d])}", (d, -0.02), ha="center", va="top", fontsize=6,
                            annotation_clip=False)  # fmt: skip
            ax.set_title(f"{config} ({name} threshold {thr:.3f})", fontsize=9)
            ax.set_ylim(-0.08, 1.02)
        axes[1, col].set_xlabel("feint diverged d steps before the would-be contact")
    for row in range(2):
        axes[row, 0].set_ylabel("feints with a false alarm")
    axes[0, -1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return fig


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "hri_figures")
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"hri_{name}.png" for name in FIGURES]
    inputs = [*args.data, *args.labels, *args.predictions]
    makers = (
        approach_figure,
        ddm_score_figure,
        predictions_figure,
        subjects_figure,
        feint_alarms_figure,
        feint_curve_figure,
    )
    with Stage("hri_figures", params, inputs=inputs, outputs=outputs):
        hri = load(args.data, args.labels, args.predictions)
        for make, path in zip(makers, outputs, strict=True):
            save_figure(path, make(hri))
    return 0
