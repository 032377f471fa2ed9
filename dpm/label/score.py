"""MC-dropout moments, prediction error and the perturbation scores (thesis Eq. 3.2-3.4).

Everything here works in the DDM's standardised output units (the change of state divided by the
babbling change's std), so one unit means "one typical babbling step" in every dimension.
"""

from __future__ import annotations

import numpy as np
import torch

from dpm.ddm.model import DDM, Normalisation

VARIANTS = ("thesis", "bound")
# Rows per forward pass (T copies x steps): small enough that a pass's activations and dropout
# masks stay in cache. 4000 rows x 50 passes through a 256-wide DDM, one thread: 1.84 s at 2^18
# rows a pass, 0.58 s at 2^11 (`python -m bench.run --only ddm`, docs/performance.md).
MAX_ROWS = 1 << 11


@torch.no_grad()
def mc_moments(
    model: DDM, x: torch.Tensor, passes: int, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """T stochastic forward passes with dropout on; mean and per-dimension variance (Eq. 3.2).

    Batched: the rows are repeated T times and pushed through in chunks of about MAX_ROWS rows
    (not a loop over steps or passes). Moment matching: E = 1/T sum s^_t,
    Var = 1/T sum s^_t^2 - E^2 (population form).
    """
    model.seed_dropout(seed)
    model.train()  # dropout on: the Bayesian approximation of [12]
    n = len(x)
    chunk = max(1, MAX_ROWS // passes)
    means, variances = [], []
    for i in range(0, n, chunk):
        xb = x[i : i + chunk]
        out = model(xb.repeat(passes, 1)).double().reshape(passes, len(xb), -1)
        mean = out.mean(0)
        means.append(mean)
        variances.append((out.square().mean(0) - mean.square()).clamp_min(0.0))
    model.eval()
    if not means:
        dim = model.cfg.state_dim
        return np.zeros((0, dim)), np.zeros((0, dim))
    return torch.cat(means).numpy(), torch.cat(variances).numpy()


def prediction_error(
    model: DDM,
    norm: Normalisation,
    states: np.ndarray,
    actions: np.ndarray,
    next_states: np.ndarray,
    passes: int,
    seed: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """delta = E[s^_t+1] - s_t+1 (Eq. 3.3) and Var, standardised; rows of (s_t, a_t, s_t+1).

    Returns (delta, var, mean) with mean the predicted standardised change."""
    mean, var = mc_moments(model, norm.inputs(states, actions), passes, seed)
    target = norm.targets(states, next_states).double().numpy()
    return mean - target, var, mean


def score_thesis(delta: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Eq. 3.4 as printed: r_i = exp(delta_i - 2 Var_i), A = ||r||.

    Note the signed delta: a large error below the prediction gives r_i ~ 0, and a perfect
    prediction gives r_i ~ 1, so nominal A sits near sqrt(P)."""
    with np.errstate(over="ignore"):
        r = np.exp(delta - 2.0 * var)
    return _norm(r)


def score_bound(delta: np.ndarray, var: np.ndarray) -> np.ndarray:
    """The error beyond the 2-sigma confidence bound: r_i = exp(max(|delta_i| - 2 sigma_i, 0)) - 1,
    A = ||r||; zero while every dimension stays inside its bound."""
    excess = np.maximum(np.abs(delta) - 2.0 * np.sqrt(var), 0.0)
    with np.errstate(over="ignore"):
        r = np.expm1(excess)
    return _norm(r)


def _norm(r: np.ndarray) -> np.ndarray:
    """||r|| over the last axis without overflowing in the squares (r >= 0; a hard contact
    gives r_i ~ e^300): scale by the largest entry first. An infinite r_i gives inf."""
    m = r.max(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        scaled = r / np.where((m > 0) & np.isfinite(m), m, 1.0)[..., None]
        out = m * np.sqrt(np.square(scaled).sum(-1))
    return np.where(np.isfinite(m), np.where(m > 0, out, 0.0), np.inf)


def scores(delta: np.ndarray, var: np.ndarray) -> dict[str, np.ndarray]:
    return {"thesis": score_thesis(delta, var), "bound": score_bound(delta, var)}


def nominal_threshold(score: np.ndarray, quantile: float) -> float:
    """The label threshold from nominal (perturbation-free) scores: their `quantile`."""
    return float(np.quantile(score, quantile, method="higher"))
