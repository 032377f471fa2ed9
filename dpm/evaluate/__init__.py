"""`dpm evaluate`: run one trained PAM over scenario splits and store its predictions.

Output (docs/architecture.md): `prob` [N,k] f32, `label` [N,k] u8 (DDM labels at t+1..t+k),
`contact` [N,k] u8 (simulator truth at t+1..t+k), `label_recent` / `contact_recent` [N,2] u8
(the same series at t-1 and t: onset windows and the persistence baseline), `episode` [N],
`t` [N], plus the scalars
`config` and `scenario` so that a predictions file says what it holds. Metrics are computed
later, by `dpm tables` / `dpm figures`, from these files: the thresholds of the "val" protocol
need another split's predictions, which one evaluate job does not see.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.evaluate.targets import build_predictions
from dpm.io import load_npz, save_npz
from dpm.provenance import Stage

DEFAULT_BATCH = 256


def main(args: argparse.Namespace) -> int:
    """One job per model over all its splits: torch's import and the model load are paid once
    (64 one-split jobs spent most of their ~4 s each starting up). Each output gets its own
    sidecar naming exactly its inputs and the one-split command that remakes it."""
    params = parse_params(args.params, "evaluate")
    if not len(args.data) == len(args.labels) == len(args.out):
        raise InputError("--data, --labels and --out need the same number of files")
    import torch

    from dpm.pam.inference import load_model, predict, run_precision
    from dpm.pam.model import device

    torch.set_num_threads(max(1, int(args.threads)))
    model, header = load_model(args.model)
    chosen = run_precision(header, device().type, where=args.model)  # once: every split's run
    for data_path, labels_path, out in zip(args.data, args.labels, args.out, strict=True):
        data = load_npz(data_path, {"contact": ("E", "T"), "states": ("E", "T", 28)})
        labels = load_npz(labels_path, {"label": ("E", "T")})
        if labels["label"].shape != data["contact"].shape:
            raise InputError(
                f"{labels_path}: label shape {labels['label'].shape} does not match the "
                f"episodes {data_path} (contact {data['contact'].shape})"
            )
        argv = _one_split_argv(args, data_path, labels_path, out)
        inputs = [args.model, data_path, labels_path]
        with Stage("evaluate", params, inputs=inputs, outputs=[out], argv=argv) as stage:
            stage.numerics = model.numerics(chosen)
            with torch.no_grad():
                batch = params.get("batch_size", DEFAULT_BATCH)
                pred = predict(model, header, data, batch, chosen.precision)
            arrays = build_predictions(pred, data, labels, f"{args.model} on {data_path}")
            arrays["config"] = np.array(str(header.get("name", "")))
            arrays["plan_steps"] = np.array(model.cfg.plan_steps, np.int32)  # m, from the header
            arrays["scenario"] = np.array(str(data.get("scenario", "")))
            save_npz(out, arrays)
    return 0


def _one_split_argv(args: argparse.Namespace, data: str, labels: str, out: str) -> list[str]:
    return [
        *sys.argv[:1],
        "evaluate",
        "--params",
        args.params,
        "--model",
        args.model,
        "--data",
        data,
        "--labels",
        labels,
        "--out",
        out,
        "--threads",
        str(args.threads),
    ]
