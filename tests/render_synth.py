"""Synthetic predictions files in the evaluate stage's format, for the render tests.

Contacts come in periodic bursts; the DDM labels are the contacts with a few flips; each
config's probabilities are its labels seen through noise whose size sets how good it is, and
get worse with the horizon (as Table 4.3). Not a model: only the files' format is real.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dpm.config import defaults
from dpm.evaluate.targets import recent_targets, window_targets
from dpm.hardware import choose
from dpm.io import save_npz
from dpm.scenarios import catalogue, splits

SCENARIOS = catalogue(defaults()["scenarios"])  # the thesis' six, names and training flags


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
            for split in splits(SCENARIOS, scenario):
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
                        "label_recent": recent_targets(label, ep, t),
                        "contact_recent": recent_targets(contact, ep, t),
                        "episode": ep,
                        "t": t,
                        "config": np.array(config),
                        "scenario": np.array(scenario),
                    },
                )
                paths.append(path)
    return paths


def write_episodes(path: Path, n_ep: int = 2, steps: int = 20, res: int = 16, seed: int = 0):
    """An episodes file in the simulator's format: a bright blob sweeping across the frame,
    with contact whenever it reaches the middle. Returns the arrays."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:res, 0:res]
    pos = (np.arange(steps)[None, :] * 1.7 + rng.integers(0, res, (n_ep, 1))) % res  # [E, T]
    blob = np.exp(-((xx[None, None] - pos[..., None, None]) ** 2 + (yy - res / 2) ** 2) / 6.0)
    data = {
        "states": rng.normal(size=(n_ep, steps, 28)).astype(np.float32),
        "actions": rng.normal(size=(n_ep, steps, 7)).astype(np.float32),
        "depth": (2.0 - blob).astype(np.float16),
        "frame": (255 * blob).astype(np.uint8),
        "contact": np.abs(pos - res / 2) < 2,
        "contact_force": np.zeros((n_ep, steps), np.float32),
        "scenario": np.array("bar1_cw"),
        "seed": np.array(seed),
        "rate_hz": np.array(5.0),
        "camera_near": np.array(0.5),
        "camera_far": np.array(3.0),
    }
    save_npz(path, data)
    return data


def write_model(path: Path, name: str, data: dict, window: int = 3, horizons: int = 4) -> None:
    """A real, untrained (seeded) PAM of the given grid name, saved as train-pam saves it."""
    import torch

    from dpm.io import save_safetensors
    from dpm.pam.data import normalisation
    from dpm.pam.model import PAM, PAMConfig, parse_name
    from dpm.pam.stage import header_for

    cell, cond, modality = parse_name(name)
    cfg = PAMConfig(
        cell=cell,
        conditioning=cond,
        modality=modality,
        resolution=data["depth"].shape[-1],
        window=window,
        horizons=horizons,
        channels=[4],
        dense=[8],
        sa_hidden=8,
    )
    torch.manual_seed(0)
    model = PAM(cfg)
    p = {"mode": "window", "precision": "fp32", "pos_weight": 3.0}
    record = {"numerics": model.numerics(choose("fp32"))}
    header = header_for(name, cfg, p, normalisation(data), record)
    save_safetensors(path, model.state_dict(), header)


def evaluated_workspace(root: Path, configs: tuple[str, ...] = ("ConvLSTM-SA-D", "ConvGRU-F")):
    """Episodes + labels for every scenario split, untrained models, and `dpm evaluate` run on
    every config x split, in the workflow's layout under root. Returns (predictions, models)."""
    import argparse

    from dpm.evaluate import main as evaluate_main

    splits_ = [(s, sp) for s in SCENARIOS for sp in splits(SCENARIOS, s)]
    for i, (scenario, split) in enumerate(splits_):
        data = write_episodes(root / "data" / scenario / f"{split}.npz", seed=i)
        label = np.roll(data["contact"], 1, axis=1)  # the DDM sees a contact one step late
        save_npz(root / "labels" / scenario / f"{split}.npz", {"label": label})
    train = dict(np.load(root / "data" / "bar1_cw" / "train.npz"))
    models = []
    for config in configs:
        models.append(root / "models" / f"{config}.safetensors")
        write_model(models[-1], config, train)
    preds = []
    for config, model in zip(configs, models, strict=True):
        outs = [root / "predictions" / config / sc / f"{sp}.npz" for sc, sp in splits_]
        preds += outs
        args = argparse.Namespace(
            params='{"batch_size": 7}',
            model=str(model),
            data=[str(root / "data" / sc / f"{sp}.npz") for sc, sp in splits_],
            labels=[str(root / "labels" / sc / f"{sp}.npz") for sc, sp in splits_],
            out=[str(o) for o in outs],
            threads=1,
        )
        assert evaluate_main(args) == 0
    return preds, models
