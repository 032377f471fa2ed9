"""`dpm evaluate`: run one trained PAM over one scenario split and store its predictions.

Output (docs/architecture.md): `prob` [N,k] f32, `label` [N,k] u8 (DDM labels at t+1..t+k),
`contact` [N,k] u8 (simulator truth at t+1..t+k), `episode` [N], `t` [N], plus the scalars
`config` and `scenario` so that a predictions file says what it holds. Metrics are computed
later, by `dpm tables` / `dpm figures`, from these files: the thresholds of the "val" protocol
need another split's predictions, which one evaluate job does not see.
"""

from __future__ import annotations

import argparse

import numpy as np

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.evaluate.targets import window_targets
from dpm.io import load_npz, save_npz
from dpm.provenance import Stage

DEFAULT_BATCH = 256


def build_predictions(
    pred: dict[str, np.ndarray],
    data: dict[str, np.ndarray],
    labels: dict[str, np.ndarray],
    where: str,
) -> dict[str, np.ndarray]:
    """Attach the DDM-label and contact targets to the model's `prob`, `episode`, `t`."""
    prob = np.asarray(pred["prob"], np.float32)
    if prob.ndim != 2:
        raise InputError(f"{where}: model returned prob of shape {prob.shape}, expected [N, k]")
    if not np.all(np.isfinite(prob)):
        raise InputError(f"{where}: model returned NaN or infinite probabilities")
    episode = np.asarray(pred["episode"], np.int64)
    t = np.asarray(pred["t"], np.int64)
    k = prob.shape[1]
    return {
        "prob": prob,
        "label": window_targets(labels["label"], episode, t, k, where),
        "contact": window_targets(data["contact"], episode, t, k, where),
        "episode": episode,
        "t": t,
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "evaluate")
    import torch

    from dpm.pam.inference import load_model, predict

    torch.set_num_threads(max(1, int(args.threads)))
    data = load_npz(args.data, {"contact": ("E", "T"), "states": ("E", "T", 28)})
    labels = load_npz(args.labels, {"label": ("E", "T")})
    if labels["label"].shape != data["contact"].shape:
        raise InputError(
            f"{args.labels}: label shape {labels['label'].shape} does not match the episodes "
            f"{args.data} (contact {data['contact'].shape})"
        )
    with Stage("evaluate", params, inputs=[args.model, args.data, args.labels], outputs=[args.out]):
        model, header = load_model(args.model)
        with torch.no_grad():
            pred = predict(model, header, data, batch_size=params.get("batch_size", DEFAULT_BATCH))
        arrays = build_predictions(pred, data, labels, f"{args.model} on {args.data}")
        arrays["config"] = np.array(str(header.get("name", "")))
        arrays["scenario"] = np.array(str(data.get("scenario", "")))
        save_npz(args.out, arrays)
    return 0
