"""A small synthetic episode set with the simulator's artifact format, for tests and benchmarks.

A bright, near blob swings across the frame on a periodic path; the label is on while it covers
the frame's centre (a "contact"). The approach is visible frames ahead, so a PAM can anticipate
it: the same structure as the bar hitting the arm, in a few kB.
"""

from __future__ import annotations

import numpy as np

from dpm.pam.model import ACTION_DIM, STATE_DIM


def synthetic_episodes(
    episodes: int = 4, steps: int = 60, resolution: int = 16, seed: int = 0
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """-> (episodes dict as simulate writes it, labels [E, T] bool)."""
    rng = np.random.default_rng(seed)
    r = resolution
    yy, xx = np.mgrid[0:r, 0:r].astype(np.float32)
    depth = np.full((episodes, steps, r, r), 2.0, np.float16)  # background at 2 m
    frame = np.full((episodes, steps, r, r), 40, np.uint8)
    labels = np.zeros((episodes, steps), bool)
    for e in range(episodes):
        period = rng.uniform(14, 22)
        phase = rng.uniform(0, 2 * np.pi)
        row = rng.uniform(0.3, 0.7) * r
        for t in range(steps):
            cx = r / 2 + 0.45 * r * np.cos(2 * np.pi * t / period + phase)
            blob = (xx - cx) ** 2 + (yy - row) ** 2 < (0.25 * r) ** 2
            depth[e, t][blob] = 0.8
            frame[e, t][blob] = 220
            labels[e, t] = abs(cx - r / 2) < 0.12 * r
    data = {
        "states": rng.normal(size=(episodes, steps, STATE_DIM)).astype(np.float32),
        "actions": rng.normal(size=(episodes, steps, ACTION_DIM)).astype(np.float32),
        "depth": depth,
        "frame": frame,
        "camera_near": np.float32(0.1),
        "camera_far": np.float32(3.0),
    }
    return data, labels
