"""`dpm figures`: the thesis' Figures 4.2, 4.3, 4.5, 4.8 and 4.11 from predictions and models.

collision_example.png  Fig. 4.2: predictions over time around a contact, best D and best F model
roc_horizons.png       Fig. 4.3: ROC per predictor of the best configuration (bar1_cw test)
spikes.png             Fig. 4.5: thresholded predictions per scenario, best configuration
anticipation.png       Fig. 4.11: contact onsets anticipated without a false alarm, lead times
saliency.png           Fig. 4.8: gradient saliency of p_t+h for evaluate.saliency_config

"Best" is the configuration with the highest validation MCC (dpm.scoring.ranking), test.csv's
first row. Thresholds for the binarised figures (4.5, 4.11) are the `val` protocol's: chosen on
bar1_cw val (DDM labels), then applied.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import load_npz, save_figure
from dpm.provenance import Stage
from dpm.render import plots
from dpm.render.lead import ALWAYS, DEFAULT_QUIET, DEFAULT_TOLERANCE, lead_table
from dpm.scoring import (
    Predictions,
    best_config,
    bootstrap_from,
    load_predictions,
    onsets,
    ordered,
    prob_grid,
    ranking,
    target,
    timeline,
)

FIGURES = ("collision_example", "roc_horizons", "spikes", "anticipation", "saliency")


def _window(run: dict[str, np.ndarray]) -> tuple[int, int]:
    """(j, k): the first prediction time and the number of horizons of a predictions file."""
    return int(run["t"].min()), int(run["prob"].shape[1])


def pick_onset(contact: np.ndarray, lo: int, hi: int, before: int, after: int) -> tuple[int, int]:
    """The first contact onset (episode, c) with `before` steps before and `after` after it
    inside [lo, hi); else the first onset at all; else (0, middle of the range)."""
    events = onsets(contact)
    for e, c in events:
        if c - before >= lo and c + after <= hi:
            return e, c
    return events[0] if events else (0, (lo + hi) // 2)


def collision_panels(preds: Predictions) -> list[dict[str, Any]]:
    panels: list[dict[str, Any]] = []
    for modality, name in (("D", "depth"), ("F", "grayscale frame")):
        config = best_config(preds, modality)
        if config is None:
            panels.append({"title": f"best {name} model", "missing": f"no -{modality} model"})
            continue
        run = preds.get(config, preds.train, "test")
        j, k = _window(run)
        probs, contact = prob_grid(run), timeline(run, "contact")
        e, c = pick_onset(contact, j, probs.shape[1] - k, 2 * k, k)
        lo, hi = max(j, c - 2 * k), min(probs.shape[1] - k, c + k + 1)
        panels.append(
            {
                "title": f"{config} ({name}), 1-Bar Clockwise test, episode {e}",
                "probs": probs[e],
                "contact": contact[e],
                "onset": c,
                "lo": lo,
                "hi": hi,
            }
        )
    return panels


def spike_panels(preds: Predictions, config: str) -> list[dict[str, Any]]:
    thr = preds.val_threshold(config, "ddm")
    panels = []
    for slug, name in preds.names.items():
        if not preds.has(config, slug, "test"):
            continue
        run = preds.get(config, slug, "test")
        probs = prob_grid(run)
        fired = np.nan_to_num(probs[0], nan=-1.0) >= thr  # episode 0; no sample -> not fired
        panels.append(
            {
                "title": f"{name}: {config}, episode 0",
                "contact": timeline(run, "contact")[0],
                "label": timeline(run, "label")[0],
                "fired": fired,
                "threshold": thr,
            }
        )
    return panels


def saliency_inputs(
    preds: Predictions, params: dict[str, Any], models: list[str], data_path: str
) -> dict[str, Any]:
    """Load the saliency model and the bar1_cw test episodes; compute maps at moments around
    a contact onset (Fig. 4.8: attention before, at and after the contact)."""
    from dpm.pam.data import episode_shapes
    from dpm.pam.inference import load_model, saliency

    by_name = {Path(m).name.removesuffix(".safetensors"): m for m in models}
    config = params.get("saliency_config")
    if config not in by_name:
        # validate_config keeps saliency_config inside the grid; a hand run may pass other models.
        if not by_name:
            raise InputError("--models: no model file given")
        fallback = next(iter(by_name))
        print(
            f"dpm figures: saliency_config {config!r} not among --models; using {fallback}",
            file=sys.stderr,
        )
        config = fallback
    model, header = load_model(by_name[config])
    data = load_npz(data_path, {"contact": ("E", "T"), **episode_shapes(header["modality"])})
    j, k = int(header["window"]), int(header["horizons"])
    h = min(int(params.get("saliency_horizon", 5)), k)
    steps = data["contact"].shape[1]
    e, c = pick_onset(data["contact"].astype(np.int8), j, steps - k, 2 * h, 1)
    moments = sorted({int(t) for t in np.linspace(c - 2 * h, c + 1, 5).round()})
    moments = [t for t in moments if j <= t <= steps - 1 - k] or [j]
    image_key = "frame" if header["modality"] == "F" else "depth"
    frames, maps, titles = [], [], []
    for t in moments:
        sal = saliency(model, header, data, e, t, horizon=h)
        maps.append(sal.max(axis=0))  # the strongest influence over the window's frames
        frames.append(np.asarray(data[image_key][e, t], np.float32))
        titles.append(f"t = c{t - c:+d}")
    return {
        "frames": frames,
        "maps": maps,
        "titles": titles,
        "suptitle": f"{config}: |d p_t+{h} / d input frames|, 1-Bar Clockwise test episode {e}, "
        f"contact onset c = step {c}",
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "figures")
    import torch

    torch.set_num_threads(max(1, int(getattr(args, "threads", 1))))
    torch.manual_seed(0)  # saliency is deterministic; this only pins any stray randomness
    out_dir = Path(args.out_dir)
    outputs = [out_dir / f"{name}.png" for name in FIGURES]
    preds = load_predictions(
        args.predictions, params["scenarios"], bootstrap_from(params, args.seed)
    )
    data = load_npz(args.data, {"contact": ("E", "T")})
    rate = float(data.get("rate_hz", 5.0))
    inputs = [*args.predictions, *args.models, args.data]
    with Stage("figures", params, inputs=inputs, outputs=outputs, seeds={"seed": args.seed}):
        best = ranking(preds)[0][0]
        run = preds.get(best, preds.train, "test")
        figs = {
            "collision_example": plots.collision_figure(collision_panels(preds), rate),
            "roc_horizons": plots.roc_figure(
                target(run, "ddm"), run["prob"], f"{best}, 1-Bar Clockwise test (DDM labels)"
            ),
            "spikes": plots.spikes_figure(spike_panels(preds, best), rate),
            "anticipation": plots.anticipation_figure(
                lead_table(
                    preds,
                    params.get("lead_quiet", DEFAULT_QUIET),
                    params.get("lead_tolerance", DEFAULT_TOLERANCE),
                ),
                [*ordered(preds), ALWAYS],
                list(preds.names.values()),
            ),
            "saliency": plots.saliency_figure(
                **saliency_inputs(preds, params, args.models, args.data)
            ),
        }
        for name, path in zip(FIGURES, outputs, strict=True):
            save_figure(path, figs[name])
    return 0
