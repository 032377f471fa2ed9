"""Closed-loop decision latency: ms per control step to render the camera's frames and push
every candidate plan through the streaming PAM (dpm/avoid), on one thread.

    python -m bench.avoid_latency [--model results/avoid/models/plan.safetensors]
        [--configfile configs/avoid_study.yaml]   # its candidates (default: config.yaml's)
        [--stream window]   # avoid.stream: a fresh window of j+1 frames each step

Without --model, a plan-conditioned ConvLSTM-SA-D of the quick profile's architecture (32 x 32,
channels 16-32-32, plan_steps 10) with random weights: the cost does not depend on the weights'
values. One closed-loop episode of 1-Bar Clockwise (200 steps) with the plan controller at
tau 0.5; the latency of a step is what the controller waits for before it acts: the render plus
the decision (dpm.avoid.episode.run times exactly that). Budget: 50 ms a step (the control
period is 200 ms). Results: bench/results/avoid_latency.json (`--stream window`:
avoid_latency_window.json) and stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bench.run import machine
from dpm.avoid.controllers import Learned
from dpm.avoid.episode import World, run
from dpm.avoid.plans import catalogue
from dpm.config import load_config
from dpm.pam.data import normalisation
from dpm.pam.inference import StreamingPAM, load_model
from dpm.pam.model import PAM, parse_name
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings
from dpm.pam.windowed import WindowedPAM

OUT = Path(__file__).parent / "results" / "avoid_latency.json"


def random_model(
    resolution: int = 32, m: int = 10, name: str = "ConvLSTM-SA-D"
) -> tuple[PAM, dict[str, Any]]:
    """A PAM of the quick profile's architecture (default: its plan model), random weights,
    with a header as train-pam writes it."""
    cell, cond, mod = parse_name(name)
    data, _ = synthetic_episodes(1, 40, resolution, seed=0)
    p = settings(
        {
            "window": 9,
            "horizons": 10,
            "channels": [16, 32, 32],
            "dense": [128],
            "sa_hidden": 32,
            "plan_steps": m,
        }
    )
    cfg = model_config(p, cell, cond, mod, resolution)
    torch.manual_seed(0)
    model = PAM(cfg).eval()
    header = {
        "name": name,
        "modality": mod,
        "conditioning": cond,
        "window": cfg.window,
        "horizons": cfg.horizons,
        "config": cfg.to_dict(),
        "normalisation": normalisation(data),
        "precision": "fp32",
        "mode": "window",
    }
    return model, header


def measure(
    model_path: str | None,
    steps: int = 200,
    overlays: list[str] | None = None,
    mode: str = "carried",
) -> dict[str, Any]:
    torch.set_num_threads(1)
    model, header = load_model(model_path) if model_path else random_model()
    stream = (StreamingPAM if mode == "carried" else WindowedPAM)(model, header)
    config = load_config(["config.yaml", *(overlays or [])])
    avoid = config["avoid"]
    world = World(config["scenarios"]["bar1_cw"], header["config"]["resolution"])
    controller = Learned("plan", stream, 0.5, avoid["horizon"], avoid["fixed"])
    speeds = [config["simulate"]["bar_speed"]]
    try:
        m = stream.plan_steps
        run(world, controller, 0, 20, speeds, 1, avoid["candidates"], m)  # warm-up
        _, latency = run(world, controller, 0, steps, speeds, 0, avoid["candidates"], m)
    finally:
        world.close()
    ms = 1000 * np.asarray(latency)
    return {
        "machine": machine(),
        "model": model_path or "random weights, quick architecture, plan_steps 10",
        "precision": stream.precision if mode == "carried" else stream.inner.precision,
        "stream": mode,
        "config": ["config.yaml", *(overlays or [])],
        "candidates": catalogue(avoid["candidates"]),  # the task, then each offer
        "steps": steps,
        "median_ms": round(float(np.median(ms)), 2),
        "p95_ms": round(float(np.percentile(ms, 95)), 2),
        "max_ms": round(float(ms.max()), 2),
        "budget_ms": 50,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default=None, help="a trained PAM .safetensors")
    parser.add_argument("--configfile", nargs="*", default=[], help="overlays on config.yaml")
    parser.add_argument("--stream", choices=["carried", "window"], default="carried")
    args = parser.parse_args()
    result = measure(args.model, overlays=args.configfile, mode=args.stream)
    out = OUT if args.stream == "carried" else OUT.with_name("avoid_latency_window.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
