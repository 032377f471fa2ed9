"""results/figures/scene_{scenario}.png: depth and grayscale frames around one contact, so that
a person can see the scene the models learn from (cf. Fig. 4.1 / 4.4)."""

from __future__ import annotations

from typing import Any

import numpy as np

BEFORE, AFTER = 6, 2  # frames shown before and after the contact's first step


def pick_contact(contact: np.ndarray) -> tuple[int, int]:
    """(episode, step) of the first contact onset with BEFORE frames ahead of it."""
    for e, row in enumerate(contact):
        onsets = np.flatnonzero(row[1:] & ~row[:-1]) + 1
        onsets = onsets[(onsets >= BEFORE) & (onsets + AFTER < len(row))]
        if len(onsets):
            return e, int(onsets[0])
    return 0, min(BEFORE, contact.shape[1] - AFTER - 1)  # no contact: any stretch


def scene_figure(arrays: dict[str, np.ndarray], name: str) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    e, t0 = pick_contact(arrays["contact"])
    steps = list(range(max(0, t0 - BEFORE), t0 + AFTER + 1))
    near, far = float(arrays["camera_near"]), float(arrays["camera_far"])
    fig, axes = plt.subplots(2, len(steps), figsize=(1.6 * len(steps), 3.6), squeeze=False)
    for col, t in enumerate(steps):
        hit = bool(arrays["contact"][e, t])
        axes[0, col].imshow(arrays["frame"][e, t], cmap="gray", vmin=0, vmax=255)
        axes[1, col].imshow(
            arrays["depth"][e, t].astype(np.float32),
            cmap="viridis_r",
            vmin=near,
            vmax=min(far, 6.0),
        )
        axes[0, col].set_title(
            f"t={t}" + (" contact" if hit else ""), fontsize=8, color="red" if hit else "black"
        )
        for ax in axes[:, col]:
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0, 0].set_ylabel("grayscale", fontsize=8)
    axes[1, 0].set_ylabel("depth (m)", fontsize=8)
    fig.suptitle(f"{name}: episode {e}, frames around a contact", fontsize=10)
    fig.tight_layout()
    return fig
