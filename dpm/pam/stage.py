"""`dpm train-pam`: train one Perceptual Anticipation Model configuration (thesis §3.2).

Modules: cells.py (Eq. 3.6/3.7), model.py (Fig. 3.5), data.py (samples), train.py (Eq. 3.8),
inference.py (the evaluation API), reference.py (the plain fp32 reference for benchmarks).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
import torch

from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import load_npz, save_safetensors
from dpm.provenance import Stage

FORMAT = 1


def _load(data_path: str, labels_path: str, modality: str) -> tuple[dict, np.ndarray]:
    from dpm.pam.data import episode_shapes

    data = load_npz(data_path, episode_shapes(modality))
    labels = load_npz(labels_path, {"label": ("E", "T")})["label"]
    if labels.shape != data["states"].shape[:2]:
        raise InputError(
            f"{labels_path}: label shape {labels.shape} does not match {data_path} "
            f"episodes {data['states'].shape[:2]}"
        )
    return data, labels.astype(bool)


def header_for(name: str, cfg: Any, p: dict[str, Any], norm: dict, record: dict) -> dict:
    return {
        "kind": "pam",
        "format": FORMAT,
        "name": name,
        "cell": cfg.cell,
        "conditioning": cfg.conditioning,
        "modality": cfg.modality,
        "window": cfg.window,
        "horizons": cfg.horizons,
        "channels": list(cfg.channels),
        "resolution": cfg.resolution,
        "config": cfg.to_dict(),
        "normalisation": norm,
        "mode": p["mode"],
        "precision": p["precision"],
        "implementation": p["implementation"],
        "pos_weight": p["pos_weight"],
        "training": {k: v for k, v in record.items() if k != "samples_per_s"},
    }


def main(args: argparse.Namespace) -> int:
    from dpm.pam.data import Samples, normalisation
    from dpm.pam.model import parse_name
    from dpm.pam.train import model_config, settings, train

    params = parse_params(args.params, "pam")
    p = settings(params)
    cell, cond, modality = parse_name(args.name)
    torch.set_num_threads(args.threads)
    seed = derive_seed(args.seed, "train_pam", args.name)
    inputs = [args.train_data, args.train_labels, args.val_data, args.val_labels]
    seeds = {"seed": args.seed, "train": seed}
    with Stage("train_pam", params, inputs=inputs, outputs=[args.out], seeds=seeds):
        train_data, train_labels = _load(args.train_data, args.train_labels, modality)
        val_data, val_labels = _load(args.val_data, args.val_labels, modality)
        key = "depth" if "D" in modality else "frame"
        res = int(train_data[key].shape[-1])
        if val_data[key].shape[-1] != res:
            raise InputError(f"{args.val_data}: {key} is {val_data[key].shape[-1]} px, train {res}")
        norm = normalisation(train_data)
        train_set = Samples(train_data, train_labels, modality, p["window"], p["horizons"], norm)
        val_set = Samples(val_data, val_labels, modality, p["window"], p["horizons"], norm)
        cfg = model_config(p, cell, cond, modality, res)
        print(
            f"{args.name}: {len(train_set)} train / {len(val_set)} val samples, "
            f"{res}x{res}, channels {cfg.channels}, mode {p['mode']}, {p['precision']}, "
            f"{args.threads} thread(s)",
            file=sys.stderr,
        )
        model, record = train(params, cfg, train_set, val_set, seed)
        header = header_for(args.name, cfg, p, norm, record)
        save_safetensors(args.out, model.state_dict(), header)
    return 0
