"""Streaming inference: ms to update p_t+1..p_t+k when one new frame arrives.

`StreamingPAM.step` carries every layer's recurrent state, so an update is one step of each
layer (the window is not recomputed). Measured on one thread at a given architecture with
random weights (the cost does not depend on their values), the full call: scaling the raw
depth frame and s_t, a_t, the network step, the sigmoid. Budget at the thesis' 5 Hz: 200 ms.
For comparison, re-running the whole window of j+1 frames per update is timed as well.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import torch

from dpm.pam.data import normalisation
from dpm.pam.inference import StreamingPAM
from dpm.pam.model import PAM, parse_name, precision
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings


def _header(cfg: Any, norm: dict, prec: str) -> dict[str, Any]:
    return {
        "modality": cfg.modality,
        "conditioning": cfg.conditioning,
        "window": cfg.window,
        "horizons": cfg.horizons,
        "normalisation": norm,
        "precision": prec,
        "mode": "window",
    }


def measure(
    name: str = "ConvLSTM-SA-D",
    resolution: int = 64,
    channels: tuple[int, ...] = (32, 64, 64, 128),
    dense: int = 256,
    frames: int = 60,
    precisions: tuple[str, ...] = ("fp32", "bf16"),
) -> dict[str, Any]:
    torch.set_num_threads(1)
    cell, cond, mod = parse_name(name)
    data, _ = synthetic_episodes(1, frames + 10, resolution, seed=0)
    norm = normalisation(data)
    p = settings({"window": 9, "horizons": 10, "channels": list(channels), "dense": [dense]})
    cfg = model_config(p, cell, cond, mod, resolution)
    torch.manual_seed(0)
    model = PAM(cfg).eval()
    out: dict[str, Any] = {
        "config": name,
        "resolution": resolution,
        "channels": list(channels),
        "dense": dense,
        "threads": 1,
    }
    for prec in precisions:
        stream = StreamingPAM(model, _header(cfg, norm, prec))
        wall, cpu = [], []
        for t in range(frames + 10):
            t0, c0 = time.perf_counter(), time.process_time()
            stream.step(data["states"][0, t], data["actions"][0, t], depth=data["depth"][0, t])
            wall.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        # the first calls create oneDNN primitives; CPU time = what a free core would take
        w, c = np.asarray(wall[10:]) * 1e3, np.asarray(cpu[10:]) * 1e3
        out[prec] = {
            "cpu_median_ms": float(np.median(c)),
            "cpu_p90_ms": float(np.percentile(c, 90)),
            "wall_median_ms": float(np.median(w)),
            "wall_p90_ms": float(np.percentile(w, 90)),
            "wall_max_ms": float(w.max()),
            "window_recompute_cpu_ms": _window_ms(model, cfg, prec, resolution),
        }
    return out


def _window_ms(model: PAM, cfg: Any, prec: str, resolution: int, reps: int = 10) -> float:
    """The alternative: the whole window of j+1 frames through the network for every update."""
    x = torch.randn(1, cfg.window + 1, cfg.in_channels, resolution, resolution)
    sa = torch.randn(1, cfg.window + 1, 35)
    times = []
    with torch.inference_mode(), precision(prec):
        for _ in range(reps + 2):
            t0 = time.process_time()
            model(x, sa if cfg.conditioning == "SA" else None)
            times.append(time.process_time() - t0)
    return float(np.median(times[2:]) * 1e3)
