"""Deep Dynamics Model: it learns the arm's dynamics from real babbling (beats "next = current"
widely), its MC-dropout variance grows away from the data, its file round-trips, and the CLI
writes the model, the grid table and their sidecars."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch
from ddm_fixtures import DDM_PARAMS, babble_arrays, trained

from dpm.cli import main as cli_main
from dpm.ddm.model import load_ddm
from dpm.ddm.train import grid_configs
from dpm.label.score import mc_moments


@pytest.fixture(scope="module")
def small_ddm(tmp_path_factory) -> dict:
    return trained(str(tmp_path_factory.getbasetemp() / "ddm_fixture"))


def test_ddm_beats_next_equals_current(small_ddm) -> None:
    rec = small_ddm["record"]
    # held-out babbling, Euclidean loss in standardised units: a wide margin, not a hair
    assert rec["val_loss"] < 0.5 * rec["baseline_val_loss"], rec


def test_variance_grows_far_from_the_data(small_ddm) -> None:
    model, norm = small_ddm["model"], small_ddm["norm"]
    b = babble_arrays()
    val = b["val"].astype(bool)
    near = norm.inputs(b["states"][val][:300], b["actions"][val][:300])
    rng = np.random.default_rng(0)
    # far: the same inputs pushed 6 standard deviations away along random directions
    shift = rng.normal(size=near.shape)
    shift *= 6.0 / np.linalg.norm(shift, axis=1, keepdims=True) * np.sqrt(near.shape[1])
    far = near + torch.from_numpy(shift.astype(np.float32))
    _, var_near = mc_moments(model, near, passes=50, seed=1)
    _, var_far = mc_moments(model, far, passes=50, seed=1)
    assert var_far.mean() > 3.0 * var_near.mean()
    # and per sample, not only on average
    assert (var_far.mean(1) > var_near.mean(1)).mean() > 0.9


def test_model_file_round_trips(small_ddm) -> None:
    model, norm, header = load_ddm(small_ddm["path"])
    assert header["arch"]["hidden"] == DDM_PARAMS["hidden"]
    assert np.allclose(norm.x_std, small_ddm["norm"].x_std)
    x = torch.randn(5, 35)
    model.eval()
    small_ddm["model"].eval()
    assert torch.equal(model(x), small_ddm["model"](x))


def test_grid_axes_default_to_the_section() -> None:
    cfgs = grid_configs({**DDM_PARAMS, "grid": {"hidden": [8, 16], "dropout": [0.1, 0.2]}})
    assert [(c.hidden, c.depth, c.dropout) for c in cfgs] == [
        (8, 2, 0.1),
        (8, 2, 0.2),
        (16, 2, 0.1),
        (16, 2, 0.2),
    ]


def test_train_ddm_cli(tmp_path, small_ddm) -> None:
    params = {**DDM_PARAMS, "epochs": 2, "grid": {"hidden": [16, 32]}}
    out, table = tmp_path / "ddm.safetensors", tmp_path / "grid.csv"
    argv = [
        "train-ddm",
        "--params",
        json.dumps(params),
        "--seed",
        "0",
        "--babble",
        str(small_ddm["babble_path"]),
        "--out",
        str(out),
        "--grid-table",
        str(table),
    ]
    assert cli_main(argv) == 0
    grid = pd.read_csv(table)
    assert len(grid) == 2 and grid.winner.sum() == 1
    assert grid.val_loss[grid.winner].iloc[0] == grid.val_loss.min()
    _, _, header = load_ddm(out)
    assert header["arch"]["hidden"] == int(grid.hidden[grid.winner].iloc[0])
    assert (tmp_path / "ddm.safetensors.prov.json").is_file()
    first = out.read_bytes(), table.read_bytes()
    assert cli_main(argv) == 0
    assert (out.read_bytes(), table.read_bytes()) == first  # deterministic
    # bad config: one line, exit 2, nothing written
    bad = [
        "train-ddm",
        "--params",
        json.dumps({**params, "lr": -1}),
        "--seed",
        "0",
        "--babble",
        str(small_ddm["babble_path"]),
        "--out",
        str(tmp_path / "x.st"),
        "--grid-table",
        str(tmp_path / "x.csv"),
    ]
    assert cli_main(bad) == 2 and not (tmp_path / "x.st").exists()


def test_mask_dropout_is_inverted_dropout_with_seeded_masks() -> None:
    """Zeroes a fraction p, scales the rest by 1/(1-p) (as nn.Dropout), gradients through the
    same mask, identity in eval mode or at p = 0, and masks fixed by the seed alone."""
    from dpm.ddm.model import DDM, DDMConfig, MaskDropout

    x = torch.rand(400, 500) + 0.5  # no zeros of its own
    drop = MaskDropout(0.1)
    drop.rng = np.random.default_rng(7)
    y = drop(x.requires_grad_(True))
    dropped = y == 0
    assert abs(dropped.float().mean().item() - 0.1) < 0.004  # 200k draws: sd 0.0007
    assert torch.allclose(y[~dropped], x[~dropped] / 0.9)
    (g,) = torch.autograd.grad(y.sum(), x)
    assert torch.equal(g, (~dropped).float() / 0.9)
    drop.eval()
    assert torch.equal(drop(x), x)
    off = MaskDropout(0.0)
    assert torch.equal(off(x), x)

    model = DDM(DDMConfig(hidden=32, depth=2, dropout=0.5)).train()
    inp = torch.randn(64, 35)
    outs = []
    for seed in (3, 3, 4):
        model.seed_dropout(seed)
        outs.append(model(inp))
    assert torch.equal(outs[0], outs[1]) and not torch.equal(outs[0], outs[2])
