"""Shared by tests/test_ddm.py and tests/test_label.py: one small real babbling set (MuJoCo) and
one small DDM trained on it, built once per test session (a few seconds on one core)."""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

ROOT = Path(__file__).resolve().parent.parent
BABBLE_STEPS = 3000
DDM_PARAMS = {
    "hidden": 128,
    "depth": 2,
    "dropout": 0.05,
    "epochs": 25,
    "lr": 0.002,
    "batch_size": 128,
    "grid": {},
}


@functools.cache
def babble_arrays() -> dict[str, np.ndarray]:
    from dpm.babble import generate

    # the quick profile's babbling, only shorter
    params = {**yaml.safe_load((ROOT / "config.yaml").read_text())["babble"], "steps": BABBLE_STEPS}
    out = generate(params, seed=7)
    return {k: np.asarray(out[k]) for k in ("states", "actions", "next_states", "val")}


@functools.cache
def trained(tmp_dir: str) -> dict[str, Any]:
    """Grid search (one configuration) on the small babbling set; written to tmp_dir."""
    from dpm.ddm.model import save_ddm
    from dpm.ddm.train import grid_search
    from dpm.io import save_npz

    torch.set_num_threads(1)
    babble = babble_arrays()
    babble_path = Path(tmp_dir) / "babble.npz"
    save_npz(babble_path, babble)
    model, norm, table, record = grid_search(DDM_PARAMS, babble, seed=0)
    path = Path(tmp_dir) / "ddm.safetensors"
    save_ddm(path, model, norm, record)
    return {
        "model": model,
        "norm": norm,
        "table": table,
        "record": record,
        "path": path,
        "babble_path": babble_path,
    }
