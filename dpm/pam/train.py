"""Training one PAM configuration (thesis §3.2): weighted BCE (Eq. 3.8), Adam, model selection.

Loss: Eq. 3.8 (loss.py) over samples and the k horizons, w = `pam.pos_weight`. Adam with
`pam.lr`; after every epoch the loss on the validation split (bar1_cw val) is
computed exactly as `inference.predict` will later see the model, the best epoch's weights are
kept, and training stops after `pam.patience` epochs without improvement.

Modes: `window` (default, the thesis' protocol): each sample re-runs its own j+1 frames.
`sequence`: chunks of `pam.sequence_length` consecutive steps, one pass scores every
step after j warm-up frames; the recurrent state then sees up to the whole chunk, not j+1 frames.

Visual normalisation (`pam.visual_norm` batch, model.py): the features of the cell stack
standardised over each batch in training; after each epoch their statistics are recomputed
over a fixed draw of training windows under the epoch's weights (`recalibrate`), and every
evaluation (validation, inference) reads those.

Plan conditioning (`pam.plan_steps` m, absent = 1, the thesis): the SA encoder reads s_t and
the next m actions (data.plan_sa; thesis ch. 5).

Augmentation (`pam.augment`, augment.py): the training batches' frames only, never validation.

Warm start (`init`, dpm train-pam --init): the model starts from another model's weights of the
same configuration (a DAgger-style round continuing from the last one's) with a fresh Adam; its
selection and early stopping run as from scratch.

Determinism: torch and numpy seeded from `derive_seed(seed, "train_pam", name)`, deterministic
algorithms on; same config and thread count -> same weights, byte for byte.
"""

from __future__ import annotations

import copy
import sys
import time
from typing import Any

import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from dpm import hardware
from dpm.config import deterministic_torch, section_defaults
from dpm.errors import InputError
from dpm.pam.augment import augment
from dpm.pam.branches import Pooled
from dpm.pam.data import Samples
from dpm.pam.inference import val_loss
from dpm.pam.loss import weighted_bce
from dpm.pam.model import PAM, PAMConfig, device, implementation, precision


def settings(params: dict[str, Any]) -> dict[str, Any]:
    """The pam section with the schema's defaults for the optional keys (plan_steps absent = 1,
    the thesis' [s_t, a_t]); the switch resolved (model.py)."""
    out = {**section_defaults("pam"), **params}
    out["implementation"] = implementation(out["implementation"])
    return out


def model_config(p: dict[str, Any], cell: str, cond: str, modality: str, res: int) -> PAMConfig:
    return PAMConfig(
        cell=cell,
        conditioning=cond,
        modality=modality,
        resolution=res,
        window=p["window"],
        horizons=p["horizons"],
        channels=list(p["channels"]),
        strides=list(p["strides"]) if p["strides"] else None,
        dense=list(p["dense"]),
        sa_encoder=p["sa_encoder"],
        sa_hidden=p["sa_hidden"],
        plan_steps=p["plan_steps"],
        visual_norm=p["visual_norm"],
    )


def _tensors(dev: torch.device, *arrays: np.ndarray | None) -> list[Tensor | None]:
    return [
        None if a is None else torch.from_numpy(np.ascontiguousarray(a)).to(dev) for a in arrays
    ]


STATS_WINDOWS = 4096  # training windows that set the visual statistics after each epoch


def recalibrate(model: PAM, train_set: Samples | Pooled, run_as: str, seed: int) -> None:
    """The visual normalisation's running statistics recomputed under the epoch's final weights
    over a fixed draw of training windows (precise batch statistics, as torch.optim.swa_utils'
    update_bn after weight averaging): the running average of the training batches lags
    weights that moved during the epoch, and every evaluation reads it."""
    norm = model.visual_norm
    assert norm is not None
    dev = next(model.parameters()).device
    pick = np.sort(np.random.default_rng([seed, 2]).permutation(len(train_set))[:STATS_WINDOWS])
    norm.reset_running_stats()
    norm.momentum = None  # a cumulative average over the passes below
    model.train()
    with torch.no_grad(), precision(run_as, dev.type):
        for i in range(0, len(pick), 256):
            frames, sa, _ = train_set.batch(pick[i : i + 256])
            frames, sa = _tensors(dev, frames, sa)
            model(frames, sa if model.sa is not None else None)
    norm.momentum = 0.1  # BatchNorm1d's default, for the next epoch's training batches
    model.eval()


def adam(model: PAM, lr: float) -> torch.optim.Adam:
    """Adam; on the fast path as one fused kernel over all parameters (the same update, in
    another rounding), plain as torch's default loop."""
    return torch.optim.Adam(model.parameters(), lr=lr, fused=model.runs_fast())


def train(
    params: dict[str, Any],
    cfg: PAMConfig,
    train_set: Samples | Pooled,
    val_set: Samples,
    seed: int,
    log: Any = None,
    init: dict[str, Tensor] | None = None,
) -> tuple[PAM, dict[str, Any]]:
    """Train and select on val loss; returns the best model (eval mode) and the training record
    (its `numerics`: how the model computed, the precision chosen and why). `init`: the weights
    to start from (a state dict of this configuration; None: a fresh initialisation)."""
    p = settings(params)
    for split in (train_set, val_set):
        if split.plan_steps != cfg.plan_steps:  # the encoder's width is fixed by the config
            raise InputError(f"samples of plan_steps {split.plan_steps}, model {cfg.plan_steps}")
    log = log or sys.stderr  # looked up at the call: a redirected stderr gets the lines
    torch.manual_seed(seed)
    deterministic_torch()
    rng = np.random.default_rng(seed)
    # its own stream: without pam.augment nothing is drawn and the order above is unchanged
    augment_rng = np.random.default_rng([seed, 1])
    dev = device()
    chosen = hardware.choose(p["precision"], dev.type)
    p["precision"] = chosen.precision  # what autocast and the validation passes run
    print(
        f"{'warning: ' if chosen.slow else ''}precision {chosen.precision}: {chosen.reason}",
        file=log,
    )
    model = PAM(cfg, p["implementation"])
    if init is not None:
        model.load_state_dict(init, strict=True)
    model = model.to(dev)
    opt = adam(model, p["lr"])
    use_sa = cfg.conditioning == "SA"
    seq = p["mode"] == "sequence"
    length = p["sequence_length"]
    units = train_set.chunks(length) if seq else np.arange(len(train_set))
    # sequence mode: about batch_size scored steps per gradient step, as in window mode
    per_batch = max(1, round(p["batch_size"] / (length - cfg.window))) if seq else p["batch_size"]

    record: dict[str, Any] = {"train_loss": [], "val_loss": [], "best_epoch": -1}
    record["numerics"] = model.numerics(chosen)
    best, best_state, stale = float("inf"), None, 0
    scored, busy = 0, 0.0
    for epoch in range(p["epochs"]):
        model.train()
        order = rng.permutation(len(units))
        losses = []
        t0 = time.perf_counter()
        bar = tqdm(
            range(0, len(order), per_batch),
            desc=f"epoch {epoch + 1}/{p['epochs']}",
            disable=not sys.stderr.isatty(),
            leave=False,
        )
        for i in bar:
            sel = units[order[i : i + per_batch]]
            if not seq and len(sel) < 2 and model.visual_norm is not None:
                continue  # a last batch of one window: batch statistics need two samples
            if seq:
                frames, sa, y, mask = train_set.chunk_batch(sel, length)
                frames = augment(frames, p["augment"], cfg.modality, train_set.norm, augment_rng)
                frames, sa, y, mask = _tensors(dev, frames, sa, y, mask)
                with precision(p["precision"], dev.type):
                    logits = model(frames, sa if use_sa else None, all_steps=True)
                loss = weighted_bce(logits, y, p["pos_weight"], mask)
                scored += int(mask.sum())
            else:
                frames, sa, y = train_set.batch(sel)
                frames = augment(frames, p["augment"], cfg.modality, train_set.norm, augment_rng)
                frames, sa, y = _tensors(dev, frames, sa, y)
                with precision(p["precision"], dev.type):
                    logits = model(frames, sa if use_sa else None)
                loss = weighted_bce(logits, y, p["pos_weight"])
                scored += len(sel)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(float(loss.detach()))
        busy += time.perf_counter() - t0
        if model.visual_norm is not None:
            recalibrate(model, train_set, p["precision"], seed)
        model.eval()
        v = val_loss(model, p, val_set)
        record["train_loss"].append(round(float(np.mean(losses)), 6))
        record["val_loss"].append(round(v, 6))
        print(
            f"epoch {epoch + 1}: train {np.mean(losses):.4f} val {v:.4f} "
            f"({scored / max(busy, 1e-9):.1f} train samples/s)",
            file=log,
        )
        if v < best:
            best, best_state, stale = v, copy.deepcopy(model.state_dict()), 0
            record["best_epoch"] = epoch + 1
        else:
            stale += 1
            if stale >= p["patience"]:
                break
    assert best_state is not None
    model.load_state_dict(best_state)
    model.to("cpu").eval()
    record.update(epochs_run=len(record["val_loss"]), best_val_loss=round(best, 6))
    record["samples_per_s"] = scored / max(busy, 1e-9)  # not stored in the model (not stable)
    return model, record
