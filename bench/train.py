"""PAM training: samples/s side by side with the plain model, and test MCC of both.

`speed`: bench.speed's interleaved training steps (synthetic episodes, batch 32, one thread)
at a given architecture: the plain model in fp32 (the reference), the fast path in fp32
and bf16 (window mode) and bf16 sequence mode; samples/s by CPU time and by wall time.

`mcc`: the same configuration trained on the quick profile's bar1_cw train/val data (model
selection on val, as `dpm train-pam`) by each variant from the same seed, then scored on
bar1_cw test (DDM labels, all k horizons pooled, MCC at the MCC-optimal threshold = the thesis'
protocol; also at the val-chosen threshold, and against the simulator's contact truth).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from bench.speed import measure as speed_measure
from dpm import metrics
from dpm.config import derive_seed
from dpm.evaluate.targets import window_targets
from dpm.pam.data import Samples, normalisation
from dpm.pam.inference import predict
from dpm.pam.model import parse_name
from dpm.pam.stage import header_for, load_split
from dpm.pam.train import model_config, settings, train

THESIS = {"resolution": 64, "channels": [32, 64, 64, 128], "dense": 256, "sa_hidden": 64}
QUICK = {"resolution": 32, "channels": [16, 32, 32], "dense": 128, "sa_hidden": 32}
# A quick step is ~10x shorter than a thesis one, so at equal rounds its ratio rests on ~1 s of
# steps a variant and moved by +-5 % between runs minutes apart (8 rounds: ConvLSTM 2.64x and
# 2.82x); at 5x the rounds (40) repeated runs agreed within 1 % (2.79x, 2.79x).
ROUNDS_FACTOR = {"thesis": 1, "quick": 5}

# name -> pam keys that differ from the profile's (same seed, data, epochs, everything else)
VARIANTS: dict[str, dict[str, Any]] = {
    "plain fp32 window": {"implementation": "plain", "precision": "fp32", "mode": "window"},
    "fast bf16 window": {"implementation": "fast", "precision": "bf16", "mode": "window"},
    # the control: the fast path in fp32 computes the plain model's math in another order, so its
    # MCC spread against plain fp32 is what float rounding alone does to a quick training
    "fast fp32 window": {"implementation": "fast", "precision": "fp32", "mode": "window"},
    "fast bf16 sequence": {"implementation": "fast", "precision": "bf16", "mode": "sequence"},
    # sequence mode is ~2x faster per sample than window mode: does 3x the epochs (early
    # stopping still on) reach window mode's MCC, in less time than plain fp32?
    "fast bf16 sequence 3x epochs": {"mode": "sequence", "epochs_factor": 3},
}


def speed_args(arch: dict[str, Any], cell: str, rounds: int) -> argparse.Namespace:
    """bench.speed's arguments for `arch`: `rounds` per variant (x ROUNDS_FACTOR)."""
    rounds *= ROUNDS_FACTOR["quick" if arch == QUICK else "thesis"]
    return argparse.Namespace(
        resolution=arch["resolution"],
        channels=arch["channels"],
        cell=cell,
        dense=arch["dense"],
        sa_hidden=arch["sa_hidden"],
        batch_size=32,
        sequence_length=20,
        steps=100,
        rounds=rounds,
        threads=1,
    )


def speed(arch: dict[str, Any], cell: str = "ConvLSTM", rounds: int = 3) -> dict[str, Any]:
    """Interleaved training steps at `arch`, every variant of bench.speed."""
    args = speed_args(arch, cell, rounds)
    rates = speed_measure(args)
    ref = rates["plain fp32"]
    return {
        "architecture": {**arch, "cell": cell, "batch_size": 32, "threads": 1,
                         "rounds": args.rounds},
        "samples_per_s": rates,
        "speedup_cpu": {k: v["cpu"] / ref["cpu"] for k, v in rates.items()},
        "speedup_wall": {k: v["wall"] / ref["wall"] for k, v in rates.items()},
    }


def _score(model: Any, header: dict, data: dict, labels: np.ndarray, thr: float | None) -> dict:
    pred = predict(model, header, data)
    k = header["horizons"]
    y = window_targets(labels, pred["episode"], pred["t"], k, "labels")
    contact = window_targets(data["contact"], pred["episode"], pred["t"], k, "contact")
    own = metrics.summary(y, pred["prob"])
    out = {"mcc": own["MCC"], "threshold": own["threshold"], "auc": own.get("AUC")}
    out["mcc_contact"] = metrics.summary(contact, pred["prob"])["MCC"]
    if thr is not None:
        out["mcc_val_threshold"] = metrics.summary(y, pred["prob"], thr)["MCC"]
    return out


def mcc(
    project: Path,
    name: str = "ConvLSTM-SA-D",
    seeds: tuple[int, ...] = (0,),
    variants: tuple[str, ...] = tuple(VARIANTS),
    epochs: int | None = None,
) -> dict[str, Any]:
    """Train each variant on `project`'s quick bar1_cw data and score it on bar1_cw test."""
    torch.set_num_threads(1)
    cfg_yaml = yaml.safeload_split((project / "config.yaml").read_text())
    base = dict(cfg_yaml["pam"])
    if epochs is not None:
        base["epochs"] = epochs
    d = project / "results"
    cell, cond, mod = parse_name(name)
    split = {
        s: load_split(str(d / f"data/bar1_cw/{s}.npz"), str(d / f"labels/bar1_cw/{s}.npz"), mod)
        for s in ("train", "val", "test")
    }
    (tr_data, tr_labels), (va_data, va_labels), (te_data, te_labels) = split.values()
    te_data = dict(te_data, contact=np.load(d / "data/bar1_cw/test.npz")["contact"])
    norm = normalisation(tr_data)
    runs: list[dict[str, Any]] = []
    for seed in seeds:
        for variant in variants:
            params = {**base, **VARIANTS[variant]}
            params["epochs"] = params["epochs"] * params.pop("epochs_factor", 1)
            p = settings(params)
            tr = Samples(tr_data, tr_labels, mod, p["window"], p["horizons"], norm)
            va = Samples(va_data, va_labels, mod, p["window"], p["horizons"], norm)
            cfg = model_config(p, cell, cond, mod, int(tr_data["depth"].shape[-1]))
            t0, c0 = time.perf_counter(), time.process_time()
            pam_seed = derive_seed(seed, "train_pam", name)
            model, record = train(params, cfg, tr, va, pam_seed, log=_Null())
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            header = header_for(name, cfg, p, norm, record)
            val_thr = _score(model, header, va_data, va_labels, None)["threshold"]
            runs.append(
                {
                    "variant": variant,
                    "seed": seed,
                    "epochs_run": record["epochs_run"],
                    "best_epoch": record["best_epoch"],
                    "train_wall_s": wall,
                    "train_cpu_s": cpu,
                    "train_samples_per_s_wall": record["samples_per_s"],
                    "train_loss": record["train_loss"],  # per epoch (Eq. 3.8)
                    "val_loss": record["val_loss"],
                    **_score(model, header, te_data, te_labels, val_thr),
                }
            )
    return {"config": name, "pam": base, "data": str(project), "runs": runs}


class _Null:
    def write(self, _: str) -> int:
        return 0

    def flush(self) -> None:
        pass


if __name__ == "__main__":  # python -m bench.train PROJECT: the MCC comparison alone
    import sys

    print(json.dumps(mcc(Path(sys.argv[1])), indent=1))
