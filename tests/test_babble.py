"""Stage babble (Eq. 3.1, Fig. 3.1-3.2): samplers' statistics, the box, the arrays, the CLI."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dpm import cli
from dpm.babble import babble_actions, generate, sample_proposal
from dpm.io import load_npz
from dpm.robot import HOME, TARGET_HIGH, TARGET_LOW, Arm

MU, SIGMA = 0.1, 0.05
PARAMS = {
    "steps": 150,
    "mu": MU,
    "sigma": SIGMA,
    "sampler": "bimodal_momentum",
    "val_fraction": 0.2,
    "range": 0.7,
}


def _lag1(a: np.ndarray) -> float:
    a = a - a.mean(0)
    return float(np.mean([np.corrcoef(a[:-1, j], a[1:, j])[0, 1] for j in range(a.shape[1])]))


def test_bimodal_proposal_has_modes_at_plus_minus_mu() -> None:
    rng = np.random.default_rng(0)
    u = np.array([sample_proposal(rng, "bimodal", MU, SIGMA) for _ in range(4000)])
    assert np.mean(u > 0) == pytest.approx(0.5, abs=0.02)  # tau ~ Bernoulli(0.5)
    assert u[u > 0].mean() == pytest.approx(MU, abs=0.01)
    assert u[u < 0].mean() == pytest.approx(-MU, abs=0.01)
    near_zero = np.mean(np.abs(u) < 0.02)
    assert near_zero < 0.05  # a dip between the modes: not a Gaussian centred at 0
    g = np.array([sample_proposal(rng, "gaussian", MU, SIGMA) for _ in range(4000)])
    assert g.mean() == pytest.approx(0, abs=0.005) and g.std() == pytest.approx(SIGMA, rel=0.05)


def test_momentum_has_lag1_autocorrelation_one_half() -> None:
    # A box wide enough that reflections are rare, so the sampler's own statistics show.
    rng = np.random.default_rng(1)
    mom, _, _ = babble_actions(rng, 3000, "bimodal_momentum", MU, SIGMA, half_range=3.0)
    plain, _, _ = babble_actions(rng, 3000, "bimodal", MU, SIGMA, half_range=3.0)
    assert _lag1(mom) == pytest.approx(0.5, abs=0.08)  # a_t = (u_t + a_t-1) / 2 is AR(1), 1/2
    assert abs(_lag1(plain)) < 0.08
    assert mom.std() < plain.std()  # averaging halves the spread of the modes


def test_targets_stay_in_the_box_and_inside_the_limits() -> None:
    rng = np.random.default_rng(2)
    acts, _, targets = babble_actions(rng, 2000, "bimodal_momentum", MU, SIGMA, half_range=0.7)
    assert np.all(targets >= np.maximum(HOME - 0.7, TARGET_LOW) - 1e-12)
    assert np.all(targets <= np.minimum(HOME + 0.7, TARGET_HIGH) + 1e-12)
    np.testing.assert_allclose(np.diff(targets, axis=0), acts)
    assert np.abs(acts).max() < 0.35  # small changes only, no jump to a limit
    # ... and the box is really explored (the periodic policy's region lies within it)
    assert np.all(targets.max(0) - targets.min(0) > 1.0)


def test_generate_arrays_and_the_obstacle_free_world() -> None:
    out = generate(PARAMS, seed=0)
    n = PARAMS["steps"]
    assert out["states"].shape == (n, 28) and out["next_states"].shape == (n, 28)
    assert out["actions"].shape == (n, 7) and out["val"].shape == (n,)
    assert out["states"].dtype == np.float32 and out["val"].dtype == bool
    np.testing.assert_array_equal(out["states"][1:], out["next_states"][:-1])
    assert out["val"].sum() == round(0.2 * n) and out["val"][-1] and not out["val"][0]
    np.testing.assert_allclose(np.linalg.norm(out["states"][:, 24:], axis=1), 1, atol=1e-5)
    # Babbling never touches a bar: its world holds no geom the arm can collide with.
    arm = Arm()
    assert not arm.bars
    assert not any(arm.model.geom_conaffinity & arm.model.geom_contype.max())
    assert not any("bar" in arm.model.body(i).name for i in range(arm.model.nbody))


def test_same_seed_same_arrays_other_seed_other_babbling() -> None:
    a, b, c = generate(PARAMS, 0), generate(PARAMS, 0), generate(PARAMS, 1)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not np.allclose(a["actions"], c["actions"])


def test_cli_writes_npz_figures_and_sidecars(tmp_path) -> None:
    out = tmp_path / "babble.npz"
    cov, ee = tmp_path / "cov.png", tmp_path / "ee.png"
    argv = [
        "babble",
        "--params",
        json.dumps({**PARAMS, "steps": 100}),
        "--seed",
        "0",
        "--out",
        str(out),
        "--fig-coverage",
        str(cov),
        "--fig-end-effector",
        str(ee),
    ]
    assert cli.main(argv) == 0
    data = load_npz(out, {"states": ("N", 28), "actions": ("N", 7), "next_states": ("N", 28)})
    assert len(data["val"]) == 100
    for p in (out, cov, ee):
        assert p.stat().st_size > 0
        assert json.loads((tmp_path / f"{p.name}.prov.json").read_text())["stage"] == "babble"
    first = out.read_bytes()
    assert cli.main(argv) == 0
    assert out.read_bytes() == first  # same seed, same bytes


def test_help_and_bad_value_fail_with_one_line_naming_the_key(tmp_path) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "dpm.cli", "babble", "--help"], capture_output=True, text=True
    )
    assert res.returncode == 0 and "--fig-coverage" in res.stdout
    bad = json.dumps({**PARAMS, "sigma": -1})
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "dpm.cli",
            "babble",
            "--params",
            bad,
            "--seed",
            "0",
            "--out",
            str(tmp_path / "b.npz"),
            "--fig-coverage",
            str(tmp_path / "c.png"),
            "--fig-end-effector",
            str(tmp_path / "e.png"),
        ],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "babble.sigma" in lines[0]
    assert not (tmp_path / "b.npz").exists()
