"""`dpm train-ddm`: grid search and training of the Deep Dynamics Model on babbling (§3.1).

Every configuration of `ddm.grid` (depth x width x dropout; an axis left out of the grid takes
the section's own `hidden` / `depth` / `dropout`) is trained with Adam on the babbling training
split and scored on the held-out babbling split (`val`) with the Euclidean loss of §3.1, dropout
off. The best one is written as the model; the whole grid, with the "next state = current state"
baseline in the same units, goes to the grid table.
"""

from __future__ import annotations

import argparse
import itertools
import math
import sys
from typing import Any

import numpy as np
import pandas as pd
import torch
from tqdm import tqdm

from dpm.config import derive_seed, deterministic_torch, parse_params
from dpm.ddm.model import DDM, DDMConfig, Normalisation, euclidean_loss, save_ddm
from dpm.errors import InputError
from dpm.io import load_npz, save_csv
from dpm.provenance import Stage

BABBLE_SHAPES: dict[str, tuple[int | str, ...]] = {
    "states": ("N", 28),
    "actions": ("N", 7),
    "next_states": ("N", 28),
    "val": ("N",),
}


def grid_configs(params: dict[str, Any]) -> list[DDMConfig]:
    grid = params.get("grid", {})
    axes = [grid.get(k, [params[k]]) for k in ("hidden", "depth", "dropout")]
    return [DDMConfig(hidden=h, depth=d, dropout=float(p)) for h, d, p in itertools.product(*axes)]


def split_babble(babble: dict[str, np.ndarray], where: str) -> tuple[dict, dict]:
    val = babble["val"].astype(bool)
    if val.all() or not val.any():
        raise InputError(f"{where}: 'val' must mark some but not all triplets as held out")
    keys = ("states", "actions", "next_states")
    return {k: babble[k][~val] for k in keys}, {k: babble[k][val] for k in keys}


@torch.no_grad()
def evaluate(model: DDM, x: torch.Tensor, y: torch.Tensor, batch: int = 8192) -> float:
    """Euclidean loss over a whole set, dropout off (the point prediction)."""
    model.eval()
    total = 0.0
    for i in range(0, len(x), batch):
        total += float(
            torch.linalg.vector_norm(model(x[i : i + batch]) - y[i : i + batch], dim=-1).sum()
        )
    return total / len(x)


def train_one(
    cfg: DDMConfig,
    x: torch.Tensor,
    y: torch.Tensor,
    epochs: int,
    lr: float,
    batch_size: int,
    seed: int,
    progress: bool = False,
) -> tuple[DDM, float]:
    """Adam on the Euclidean loss; cosine-decayed step size (converges in few epochs). Returns
    the model and its last-epoch training loss."""
    torch.manual_seed(seed)  # the initial weights
    gen = torch.Generator().manual_seed(seed)  # the mini-batch order
    model = DDM(cfg)
    model.seed_dropout(seed)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    steps_per_epoch = math.ceil(len(x) / batch_size)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=epochs * steps_per_epoch)
    last = float("nan")
    bar = tqdm(
        range(epochs),
        desc=f"ddm h{cfg.hidden} d{cfg.depth} p{cfg.dropout}",
        disable=not progress,
        leave=False,
    )
    for _ in bar:
        model.train()
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for i in range(0, len(x), batch_size):
            idx = perm[i : i + batch_size]
            loss = euclidean_loss(model(x[idx]), y[idx])
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
        last = total / len(x)
        bar.set_postfix(loss=f"{last:.3f}")
    model.eval()
    return model, last


def baseline_loss(norm: Normalisation, states: np.ndarray, next_states: np.ndarray) -> float:
    """Euclidean loss of "next state = current state" (a zero change) in the model's units."""
    y = norm.targets(states, next_states)
    zero = norm.targets(states, states)
    return float(torch.linalg.vector_norm(zero - y, dim=-1).mean())


def grid_search(
    params: dict[str, Any], babble: dict[str, np.ndarray], seed: int, where: str = "babble"
) -> tuple[DDM, Normalisation, pd.DataFrame, dict[str, Any]]:
    """Train every grid configuration; return the winner, the normalisation, the grid table and
    the training record for the model header."""
    train, val = split_babble(babble, where)
    norm = Normalisation.fit(train["states"], train["actions"], train["next_states"])
    x_tr = norm.inputs(train["states"], train["actions"])
    y_tr = norm.targets(train["states"], train["next_states"])
    x_va = norm.inputs(val["states"], val["actions"])
    y_va = norm.targets(val["states"], val["next_states"])
    base = baseline_loss(norm, val["states"], val["next_states"])
    progress = sys.stderr.isatty()
    rows, best, best_loss = [], None, math.inf
    for cfg in grid_configs(params):
        cfg_seed = derive_seed(seed, "train_ddm", cfg.hidden, cfg.depth, cfg.dropout)
        model, train_loss = train_one(
            cfg,
            x_tr,
            y_tr,
            params["epochs"],
            params["lr"],
            params["batch_size"],
            cfg_seed,
            progress,
        )
        val_loss = evaluate(model, x_va, y_va)
        rows.append(
            {
                "hidden": cfg.hidden,
                "depth": cfg.depth,
                "dropout": cfg.dropout,
                "train_loss": train_loss,
                "val_loss": val_loss,
                "baseline_val_loss": base,
                "val_loss_ratio": val_loss / base,
            }
        )
        if val_loss < best_loss:  # ties keep the first (smaller) configuration
            best, best_loss = model, val_loss
    assert best is not None
    table = pd.DataFrame(rows)
    table["winner"] = [
        (r.hidden, r.depth, r.dropout) == (best.cfg.hidden, best.cfg.depth, best.cfg.dropout)
        for r in table.itertuples()
    ]
    record = {
        "val_loss": best_loss,
        "baseline_val_loss": base,
        "n_train": len(x_tr),
        "n_val": len(x_va),
        "epochs": params["epochs"],
        "lr": params["lr"],
        "batch_size": params["batch_size"],
        "grid": rows,
        "target": "standardised s_t+1 - s_t",
    }
    return best, norm, table, record


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "train_ddm")
    torch.set_num_threads(getattr(args, "threads", 1))
    deterministic_torch()  # what makes reruns byte-identical
    babble = load_npz(args.babble, BABBLE_SHAPES)
    with Stage(
        "train_ddm",
        params,
        inputs=[args.babble],
        outputs=[args.out, args.grid_table],
        seeds={"seed": args.seed},
    ):
        model, norm, table, record = grid_search(params, babble, args.seed, str(args.babble))
        save_ddm(args.out, model, norm, record)
        save_csv(args.grid_table, table)
    win = table[table.winner].iloc[0]
    print(
        f"train-ddm: winner hidden={win.hidden} depth={win.depth} dropout={win.dropout} "
        f"val_loss={win.val_loss:.4f} (next=current: {win.baseline_val_loss:.4f})"
    )
    return 0
