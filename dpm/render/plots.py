"""The matplotlib drawings of the thesis' figures; data selection lives in dpm/render/figures.py.

Time axes are the prediction time t (when the model sees frames t-j..t): predictor p_t+h fires
h steps ahead of the moment it predicts, so a good model's activations line up along a
diagonal before the contact (thesis §4.2.1, Fig. 4.7).
"""

from __future__ import annotations

from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, never a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dpm import metrics  # noqa: E402


def shown_horizons(k: int) -> list[int]:
    """p_t+1, p_t+5, p_t+10 for k = 10, as Fig. 4.2 / 4.7."""
    return sorted({1, (k + 1) // 2, k})


def _no_data(ax: Any, text: str) -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_xticks([])
    ax.set_yticks([])


def roc_figure(y: np.ndarray, prob: np.ndarray, title: str) -> Any:
    """Fig. 4.3: ROC of each predictor p_t+h and of all pooled."""
    k = prob.shape[1]
    fig, ax = plt.subplots(figsize=(5.5, 5))
    colors = plt.get_cmap("viridis")(np.linspace(0, 0.9, k))
    for h in range(k):
        fpr, tpr = metrics.roc(y[:, h], prob[:, h])
        auc = metrics.auc(y[:, h], prob[:, h])
        ax.plot(fpr, tpr, color=colors[h], lw=1.2, label=f"p_t+{h + 1} (AUC {auc:.3f})")
    fpr, tpr = metrics.roc(y, prob)
    ax.plot(fpr, tpr, "k--", lw=1.5, label=f"Overall (AUC {metrics.auc(y, prob):.3f})")
    ax.plot([0, 1], [0, 1], color="0.7", lw=0.8)
    ax.set(xlabel="false-positive rate", ylabel="true-positive rate", title=title)
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.01)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    return fig


def collision_figure(panels: list[dict[str, Any]], rate_hz: float) -> Any:
    """Fig. 4.2: p_t+1, p_t+k/2, p_t+k over time around one contact, one panel per model.

    Each panel dict: title, probs [T, k] (NaN where no sample), contact [T] (-1 unknown),
    onset (step c), lo, hi (the step range shown); or title and `missing` (a reason).
    """
    fig, axes = plt.subplots(len(panels), 1, figsize=(9.5, 2.8 * len(panels)), squeeze=False)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        if "missing" in panel:
            _no_data(ax, panel["missing"])
            ax.set_title(panel["title"])
            continue
        probs, c, lo, hi = panel["probs"], panel["onset"], panel["lo"], panel["hi"]
        k = probs.shape[1]
        steps = np.arange(lo, hi)
        sec = steps / rate_hz
        ax.axvspan((c - k) / rate_hz, c / rate_hz, color="0.9", label=f"{k} steps before contact")
        contact = panel["contact"][lo:hi]
        ax.fill_between(
            sec,
            0,
            np.where(contact == 1, 1.0, 0.0),
            step="post",
            color="k",
            alpha=0.15,
            lw=0,
            label="contact (simulator)",
        )
        for h in shown_horizons(k):
            color = plt.get_cmap("plasma")((h - 1) / max(k - 1, 1) * 0.85)
            ax.plot(sec, probs[lo:hi, h - 1], color=color, lw=1.4, label=f"p_t+{h}")
            if lo <= c - h < hi:  # the prediction whose target is the contact's first step
                ax.plot((c - h) / rate_hz, probs[c - h, h - 1], "o", color=color, ms=4)
        ax.axvline(c / rate_hz, color="k", lw=1)
        ax.set_ylim(-0.02, 1.02)
        ax.set(ylabel="probability", title=panel["title"])
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    axes[-1, 0].set_xlabel("prediction time t (s)")
    fig.tight_layout()
    return fig


def spikes_figure(panels: list[dict[str, Any]], rate_hz: float) -> Any:
    """Fig. 4.5: per scenario, ground truth rows and each predictor's thresholded output.

    Each panel dict: title, contact [T], label [T] (-1 unknown), fired [T, k] (bool; rows with
    no sample are False), threshold.
    """
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.9 * len(panels) + 0.6), squeeze=False)
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        fired = panel["fired"]
        k = fired.shape[1]
        rows = [panel["contact"] == 1, panel["label"] == 1] + [fired[:, h] for h in range(k)]
        img = np.zeros((len(rows), fired.shape[0], 3))
        img[:] = 1.0
        for r, row in enumerate(rows):
            img[r, row] = (0, 0, 0) if r < 2 else (0.85, 0.1, 0.1)
        extent = (0, fired.shape[0] / rate_hz, len(rows) - 0.5, -0.5)
        ax.imshow(img, aspect="auto", interpolation="nearest", extent=extent)
        ax.set_yticks(range(len(rows)))
        ax.set_yticklabels(["contact", "DDM"] + [f"p_t+{h + 1}" for h in range(k)], fontsize=6)
        ax.axhline(1.5, color="0.6", lw=0.6)
        ax.set_title(f"{panel['title']}  (threshold {panel['threshold']:.3f})", fontsize=9)
    axes[-1, 0].set_xlabel("time (s): ground truth at its step, predictions at time t")
    fig.tight_layout()
    return fig


def anticipation_figure(table: Any, configs: list[str], scenarios: list[str]) -> Any:
    """Fig. 4.11 from lead_times.csv's rows (dpm/render/lead.py): per scenario x config the
    share of contact onsets that all k predictors anticipate without a false alarm (top, with
    95 % intervals), the thesis' reading that ignores false alarms (middle), and on 1-Bar
    Clockwise the median lead time of each predictor against the ideal lead h (bottom)."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 10.5))
    width = 0.8 / max(len(configs), 1)
    x = np.arange(len(scenarios))
    colors = plt.get_cmap("tab10")(np.arange(len(configs)) % 10)
    rows = table[table["horizon"] == "all"].set_index(["config", "scenario"])
    panels = (
        (
            "anticipated_share",
            "every predictor fired before the onset, none with a false alarm just before",
        ),
        (
            "fired_share",
            "the thesis' reading: all fired in the k steps before, false alarms ignored",
        ),
    )
    for ax, (col, title) in zip(axes[:2], panels, strict=True):
        for i, config in enumerate(configs):
            vals = [rows[col].get((config, s), np.nan) for s in scenarios]
            pos = x + (i - (len(configs) - 1) / 2) * width
            ax.bar(pos, 100 * np.asarray(vals, float), width, color=colors[i], label=config)
            if col == "anticipated_share":
                lo = [rows["anticipated_share_lo"].get((config, s), np.nan) for s in scenarios]
                hi = [rows["anticipated_share_hi"].get((config, s), np.nan) for s in scenarios]
                v, lo, hi = (100 * np.asarray(a, float) for a in (vals, lo, hi))
                err = np.nan_to_num(np.stack([v - lo, hi - v]), nan=0.0)
                ax.errorbar(pos, np.nan_to_num(v), yerr=err, fmt="none", ecolor="0.3", lw=0.7)
        n = [int(rows["onsets"].get((configs[0], s), 0)) for s in scenarios]
        ax.set_xticks(x)
        names = [s.replace(", ", ",\n") for s in scenarios]  # two-bar names on two lines
        ax.set_xticklabels(
            [f"{s}\n({m} onsets)" for s, m in zip(names, n, strict=True)], fontsize=7
        )
        ax.set_ylim(0, 105)
        ax.set(ylabel="% of contact onsets", title=title)
        ax.legend(fontsize=6, ncol=5, loc="upper right")
    ax = axes[2]
    first = table[table["scenario"] == scenarios[0]]
    per_h = first[first["horizon"] != "all"]
    k = int(per_h["horizon"].str.removeprefix("p_t+").astype(int).max()) if len(per_h) else 0
    hs = np.arange(1, k + 1)
    for i, config in enumerate(configs):
        sel = per_h[per_h["config"] == config]
        if not len(sel):
            continue
        ax.plot(hs, sel["lead_median"].to_numpy(float), "o-", color=colors[i], label=config)
    ax.plot(hs, hs, "k--", lw=1, label="ideal: p_t+h first fires h steps ahead")
    ax.set(
        xlabel="predictor p_t+h",
        ylabel="median lead (steps) of anticipated onsets",
        title=f"{scenarios[0]} test: lead time per predictor",
    )
    ax.set_xticks(hs)
    ax.legend(fontsize=6, ncol=3, loc="upper left")
    fig.tight_layout()
    return fig


def saliency_figure(
    frames: list[np.ndarray], maps: list[np.ndarray], titles: list[str], suptitle: str
) -> Any:
    """Fig. 4.8: the current frame (top) and its gradient saliency overlaid in red (bottom);
    one colour scale for all moments, so that attenuation shows."""
    n = len(frames)
    fig, axes = plt.subplots(2, n, figsize=(2.2 * n, 4.6), squeeze=False)
    vmax = max(float(np.max(m)) for m in maps) or 1.0
    for i in range(n):
        axes[0, i].imshow(frames[i], cmap="gray")
        axes[0, i].set_title(titles[i], fontsize=8)
        axes[1, i].imshow(frames[i], cmap="gray")
        level = np.clip(maps[i] / vmax, 0.0, 1.0)
        overlay = plt.get_cmap("autumn")(level)  # red (weak) to yellow (strong), as Fig. 4.8
        overlay[..., 3] = 0.9 * level**0.7  # transparent where the gradient is small
        axes[1, i].imshow(overlay)
        for ax in axes[:, i]:
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0, 0].set_ylabel("input frame t")
    axes[1, 0].set_ylabel("saliency")
    fig.suptitle(suptitle, fontsize=9)
    fig.tight_layout()
    return fig
