"""`dpm train-pam`: train one Perceptual Anticipation Model configuration (thesis §3.2).

Reads one split's episodes and DDM labels for training and one for model selection (training
may add counterfactual branches, `--train-branches`: dpm/pam/branches.py; it may continue from
another model of the same configuration, `--init`: its weights and normalisation), writes the
model (.safetensors, its hyperparameters, normalisation and numerics in the JSON header) and its
provenance sidecar, which records the numerics too (implementation, native library, precision,
threads: the fast and the plain path round differently).
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import numpy as np
import torch

from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import load_npz, load_safetensors, save_safetensors
from dpm.pam.branches import BranchSamples, Pooled, branch_shapes
from dpm.pam.data import Samples, episode_shapes, normalisation
from dpm.pam.model import PAMConfig, parse_name
from dpm.pam.train import model_config, settings, train
from dpm.provenance import Stage

FORMAT = 1


def load_split(
    data_path: str, labels_path: str, modality: str, shapes: dict | None = None
) -> tuple[dict, np.ndarray]:
    """One split's episodes (the arrays this modality needs; `shapes`: another file's, e.g.
    branches) and its labels, shapes checked."""
    data = load_npz(data_path, shapes or episode_shapes(modality))
    labels = load_npz(labels_path, {"label": ("E", "T")})["label"]
    if labels.shape != data["states"].shape[:2]:
        raise InputError(
            f"{labels_path}: label shape {labels.shape} does not match {data_path} "
            f"episodes {data['states'].shape[:2]}"
        )
    return data, labels.astype(bool)


def load_splits(
    data_paths: list[str], labels_paths: list[str], modality: str
) -> tuple[dict, np.ndarray]:
    """The episodes of several splits (one per training scenario) stacked along episodes."""
    if len(data_paths) != len(labels_paths):
        raise InputError("--train-data/--val-data and their --*-labels need as many files each")
    parts = [load_split(d, lab, modality) for d, lab in zip(data_paths, labels_paths, strict=True)]
    if len(parts) == 1:
        return parts[0]
    shapes = {d["states"].shape[1:] for d, _ in parts}
    if len(shapes) != 1:
        raise InputError(f"{', '.join(data_paths)}: episodes of different shapes {shapes}")
    # Stack what training reads; keep the scalars every split agrees on (camera_near/far, which
    # normalisation reads). The rest differs by scenario (its name, bar_speed's bar count).
    data = {k: np.concatenate([d[k] for d, _ in parts]) for k in episode_shapes(modality)}
    for k, v in parts[0][0].items():
        if v.ndim == 0 and all(np.array_equal(d.get(k), v) for d, _ in parts):
            data[k] = v
    return data, np.concatenate([labels for _, labels in parts])


def load_branches(
    paths: list[str], labels_paths: list[str], modality: str, mode: str
) -> list[tuple[dict, np.ndarray]]:
    """Branch files (`dpm avoid-branch`) and their labels, shapes checked."""
    if len(paths) != len(labels_paths):
        raise InputError("--train-branches and --train-branch-labels need as many files each")
    if paths and mode != "window":
        raise InputError(f"--train-branches: branches are windows; pam.mode is '{mode}'")
    shapes = branch_shapes(modality)
    pairs = zip(paths, labels_paths, strict=True)
    return [load_split(path, labels, modality, shapes) for path, labels in pairs]


def warm_start(path: str, cfg: PAMConfig) -> tuple[dict[str, torch.Tensor], dict[str, Any]]:
    """The weights and normalisation of the model a training continues from (--init): it must
    be a PAM of exactly this configuration, else one line naming the file."""
    tensors, header = load_safetensors(path)
    if header.get("kind") != "pam" or "config" not in header:
        raise InputError(f"--init {path}: not a PAM model file")
    if PAMConfig.from_dict(header["config"]) != cfg:
        name = f"{cfg.cell}-{cfg.conditioning}-{cfg.modality}, plan_steps {cfg.plan_steps}"
        raise InputError(f"--init {path}: a model of another configuration than {name}")
    return tensors, header["normalisation"]


def header_for(name: str, cfg: PAMConfig, p: dict[str, Any], norm: dict, record: dict) -> dict:
    """The model file's JSON header: everything load_model needs, and how it was trained."""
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
        "precision": record["numerics"]["precision"],  # what ran; the request is in params
        "implementation": record["numerics"]["implementation"],
        "numerics": record["numerics"],
        "pos_weight": p["pos_weight"],
        "training": {k: v for k, v in record.items() if k not in ("samples_per_s", "numerics")},
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "train_pam")
    p = settings(params)
    cell, cond, modality = parse_name(args.name)
    torch.set_num_threads(args.threads)
    seed = derive_seed(args.seed, "train_pam", args.name)
    branch_paths = list(getattr(args, "train_branches", None) or [])
    branch_labels = list(getattr(args, "train_branch_labels", None) or [])
    inputs = [*args.train_data, *args.train_labels, *branch_paths, *branch_labels]
    inputs += [*args.val_data, *args.val_labels]
    init_path = getattr(args, "init", None)
    inputs += [init_path] if init_path else []
    seeds = {"seed": args.seed, "train": seed}
    with Stage("train_pam", params, inputs=inputs, outputs=[args.out], seeds=seeds) as stage:
        train_data, train_labels = load_splits(args.train_data, args.train_labels, modality)
        val_data, val_labels = load_splits(args.val_data, args.val_labels, modality)
        branches = load_branches(branch_paths, branch_labels, modality, p["mode"])
        res = 1  # SA-only reads no frame: its scaled frames are [0, 1, 1] (data.scale_frames)
        if modality != "none":
            key = "depth" if "D" in modality else "frame"
            res = int(train_data[key].shape[-1])
            if val_data[key].shape[-1] != res:
                raise InputError(
                    f"{args.val_data[0]}: {key} is {val_data[key].shape[-1]} px, train {res}"
                )
        cfg = model_config(p, cell, cond, modality, res)
        init, norm = warm_start(init_path, cfg) if init_path else (None, normalisation(train_data))
        j, k, m = p["window"], p["horizons"], p["plan_steps"]
        train_set: Samples | Pooled = Samples(train_data, train_labels, modality, j, k, norm, m)
        if branches:  # normalised as the episodes: their statistics stay the episodes' own
            parts = [BranchSamples(d, lab, modality, j, k, norm, m) for d, lab in branches]
            train_set = Pooled(train_set, parts)
        val_set = Samples(val_data, val_labels, modality, j, k, norm, m)
        print(
            f"{args.name}: {len(train_set)} train / {len(val_set)} val samples, "
            f"{res}x{res}, channels {cfg.channels}, mode {p['mode']}, precision {p['precision']}, "
            f"{p['implementation']} implementation requested, {args.threads} thread(s)"
            + (f", plans of {p['plan_steps']} actions" if p["plan_steps"] > 1 else "")
            + (f", from {init_path}" if init_path else ""),
            file=sys.stderr,
        )
        model, record = train(params, cfg, train_set, val_set, seed, init=init)
        stage.numerics = record["numerics"]
        header = header_for(args.name, cfg, p, norm, record)
        save_safetensors(args.out, model.state_dict(), header)
    return 0
