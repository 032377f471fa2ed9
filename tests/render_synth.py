"""Synthetic predictions files in the evaluate stage's format, for the render tests.

Contacts come in periodic bursts; the DDM labels are the contacts with a few flips; each
config's probabilities are its labels seen through noise whose size sets how good it is, and
get worse with the horizon (as Table 4.3). Not a model: only the files' format is real.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dpm.evaluate.targets import window_targets
from dpm.io import save_npz
from dpm.scenarios import SCENARIOS, splits


def episodes(rng: np.random.Generator, n_ep: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    contact = np.zeros((n_ep, steps), bool)
    for e in range(n_ep):
        start = int(rng.integers(8, 14))
        for c in range(start, steps - 2, 15):
            contact[e, c : c + int(rng.integers(2, 4))] = True
    label = contact.copy()
    flips = rng.random(label.shape) < 0.03
    label[flips] = ~label[flips]
    return contact, label


def write_predictions(
    root: Path,
    configs: dict[str, float],
    k: int = 4,
    window: int = 3,
    n_ep: int = 2,
    steps: int = 60,
    seed: int = 0,
) -> list[Path]:
    """One file per config x scenario split; `configs` maps name -> noise level."""
    paths = []
    for ci, (config, noise) in enumerate(configs.items()):
        for si, scenario in enumerate(SCENARIOS):
            for split in splits(scenario):
                rng = np.random.default_rng([seed, ci, si, len(split)])
                contact, label = episodes(rng, n_ep, steps)
                ep, t = np.meshgrid(np.arange(n_ep), np.arange(window, steps - k), indexing="ij")
                ep, t = ep.ravel(), t.ravel()
                lab = window_targets(label, ep, t, k, "synth")
                con = window_targets(contact, ep, t, k, "synth")
                spread = noise * (1 + 0.3 * np.arange(k))[None, :]
                logit = 3.0 * (lab - 0.5) + rng.normal(0, 1, lab.shape) * spread
                prob = (1 / (1 + np.exp(-logit))).astype(np.float32)
                path = root / config / scenario / f"{split}.npz"
                save_npz(
                    path,
                    {
                        "prob": prob,
                        "label": lab,
                        "contact": con,
                        "episode": ep,
                        "t": t,
                        "config": np.array(config),
                        "scenario": np.array(scenario),
                    },
                )
                paths.append(path)
    return paths
