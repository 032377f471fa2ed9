"""Stage babble (§3.1 "Data Collection", Eq. 3.1, Fig. 3.1-3.2): motor babbling, no obstacles.

The arm (no bars in its world, so it can touch nothing) takes N actions from one of three
samplers, starting at HOME:

- gaussian:          a_t ~ N(0, sigma^2 I)                       (the naive sampler of §3.1)
- bimodal:           a_t = u_t, u_t ~ tau N(mu 1, sigma^2 I) + (1 - tau) N(-mu 1, sigma^2 I)
- bimodal_momentum:  a_t = (u_t + a_t-1) / 2                      (Eq. 3.1, the thesis' choice)

tau ~ Bernoulli(0.5) is drawn per joint. Read literally, Eq. 3.1 draws one tau for all joints,
so every joint would move in the same direction at every step and the babbling would cover only
the diagonal of joint space; per-joint modes keep the marginals of Eq. 3.1 and cover the box.

Targets stay inside HOME +- `range` (and the joint limits less a margin): a proposed action that
would leave the box is reflected in that joint (its sign flips, momentum included), so the arm
turns back smoothly instead of slamming into an end stop. The box is centred on the periodic
policy's home posture so that the DDM, trained on babbling only, has seen the policy's region.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from tqdm import tqdm

from dpm.config import derive_seed, parse_params
from dpm.io import save_figure, save_npz
from dpm.provenance import Stage
from dpm.robot import HOME, JOINT_NAMES, TARGET_HIGH, TARGET_LOW, Arm

SAMPLERS = ("gaussian", "bimodal", "bimodal_momentum")
FIGURE_STEPS = 1000  # per sampler, for Fig. 3.1 / 3.2


def sample_proposal(rng: np.random.Generator, sampler: str, mu: float, sigma: float) -> np.ndarray:
    """One u_t in R^7: Gaussian, or Eq. 3.1's bimodal mixture with a mode per joint."""
    if sampler == "gaussian":
        return rng.normal(0.0, sigma, 7)
    tau = rng.random(7) < 0.5  # tau ~ Bernoulli(0.5), Eq. 3.1
    return np.where(tau, mu, -mu) + rng.normal(0.0, sigma, 7)


def babble_actions(
    rng: np.random.Generator, steps: int, sampler: str, mu: float, sigma: float, half_range: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Actions, their raw proposals u_t and the joint targets [steps + 1, 7] of one babbling run.

    The reflection at the box works on the targets alone (they are what the action changes),
    so the sequence is known before the physics runs.
    """
    lo = np.maximum(HOME - half_range, TARGET_LOW)
    hi = np.minimum(HOME + half_range, TARGET_HIGH)
    target = HOME.copy()
    prev = np.zeros(7)
    actions, proposals, targets = [], [], [target.copy()]
    for _ in range(steps):
        u = sample_proposal(rng, sampler, mu, sigma)
        a = (u + prev) / 2.0 if sampler == "bimodal_momentum" else u  # Eq. 3.1 momentum
        out = (target + a < lo) | (target + a > hi)
        a = np.where(out, -a, a)  # reflect: turn back before the box edge
        a = np.clip(target + a, lo, hi) - target  # (only if |a| exceeds the box itself)
        target = target + a
        prev = a
        actions.append(a)
        proposals.append(u)
        targets.append(target.copy())
    return np.asarray(actions), np.asarray(proposals), np.asarray(targets)


def rollout(actions: np.ndarray, arm: Arm | None = None) -> tuple[np.ndarray, bool]:
    """States [len(actions) + 1, 28] of the obstacle-free arm; also whether anything touched it."""
    arm = arm or Arm()
    states = [arm.reset()]
    touched = False
    show = sys.stderr.isatty() and len(actions) > 5000
    for a in tqdm(actions, desc="babble", disable=not show):
        states.append(arm.step(a))
        touched |= arm.contact
    return np.asarray(states), touched


def generate(params: dict, seed: int) -> dict[str, np.ndarray]:
    """The babble.npz arrays for `params` (the `babble` config section) and the global seed."""
    steps = params["steps"]
    rng = np.random.default_rng(derive_seed(seed, "babble", params["sampler"]))
    actions, proposals, _ = babble_actions(
        rng, steps, params["sampler"], params["mu"], params["sigma"], params["range"]
    )
    arm = Arm()
    assert not arm.bars, "babbling runs in the obstacle-free world"
    states, touched = rollout(actions, arm)
    if touched:
        raise RuntimeError("the babbling arm touched something: its world should be empty")
    # Held-out babbling: one contiguous final block (neighbouring steps are correlated, so a
    # random split would leak near-duplicates into validation).
    val = np.zeros(steps, bool)
    val[steps - max(1, round(steps * params["val_fraction"])) :] = True
    return {
        "states": states[:-1].astype(np.float32),
        "actions": actions.astype(np.float32),
        "next_states": states[1:].astype(np.float32),
        "val": val,
        "proposals": proposals.astype(np.float32),
        "sampler": np.array(params["sampler"]),
        "seed": np.array(seed, np.int64),
    }


def _figure_runs(
    params: dict, seed: int, main_run: dict[str, np.ndarray]
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """(actions, states) of a short run of each sampler, for the comparison figures; the
    configured sampler's run is the start of the recorded babbling itself."""
    n = min(params["steps"], FIGURE_STEPS)
    runs = {}
    arm = Arm()
    for name in SAMPLERS:
        if name == params["sampler"]:
            states = np.concatenate([main_run["states"][:n], main_run["next_states"][n - 1 : n]])
            runs[name] = (main_run["actions"][:n], states)
            continue
        rng = np.random.default_rng(derive_seed(seed, "babble", "figure", name))
        acts, _, _ = babble_actions(rng, n, name, params["mu"], params["sigma"], params["range"])
        states, _ = rollout(acts, arm)
        runs[name] = (acts, states)
    return runs


def _titles() -> dict[str, str]:
    return {
        "gaussian": "Gaussian",
        "bimodal": "bimodal",
        "bimodal_momentum": "bimodal + momentum (Eq. 3.1)",
    }


def figure_coverage(runs: dict[str, tuple[np.ndarray, np.ndarray]]):  # noqa: ANN201
    """Fig. 3.1: 2-D joint-space coverage (s0, s1) and the action distribution per sampler."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(11, 7))
    for col, (name, (acts, states)) in enumerate(runs.items()):
        ax = axes[0, col]
        ax.plot(states[:, 0], states[:, 1], lw=0.5, color="tab:blue")
        ax.plot(states[0, 0], states[0, 1], "k*", ms=10, label="start (HOME)")
        ax.set(
            title=_titles()[name],
            xlabel=f"{JOINT_NAMES[0]} (rad)",
            ylabel=f"{JOINT_NAMES[1]} (rad)",
        )
        ax.set_aspect("equal", adjustable="datalim")
        ax = axes[1, col]
        ax.scatter(acts[:, 0], acts[:, 1], s=2, alpha=0.4, color="tab:orange")
        ax.set(xlabel=f"a[{JOINT_NAMES[0]}] (rad)", ylabel=f"a[{JOINT_NAMES[1]}] (rad)")
        ax.set_xlim(-0.3, 0.3)
        ax.set_ylim(-0.3, 0.3)
        ax.set_aspect("equal")
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.suptitle(f"Motor babbling: joint-space coverage and actions ({len(acts)} steps each)")
    fig.tight_layout()
    return fig


def figure_end_effector(runs: dict[str, tuple[np.ndarray, np.ndarray]]):  # noqa: ANN201
    """Fig. 3.2: end-effector positions visited by each sampler (top view, height in colour)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2), sharex=True, sharey=True)
    sc = None
    for ax, (name, (_acts, states)) in zip(axes, runs.items(), strict=True):
        p = states[:, 21:24]
        sc = ax.scatter(p[:, 0], p[:, 1], c=p[:, 2], s=2, cmap="viridis", vmin=0.6, vmax=1.6)
        ax.set(title=_titles()[name], xlabel="x (m)")
        ax.set_aspect("equal")
    axes[0].set_ylabel("y (m)")
    fig.colorbar(sc, ax=axes, label="end-effector height z (m)", shrink=0.8)
    fig.suptitle("End-effector coverage of motor babbling")
    return fig


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "babble")
    outputs = [args.out, args.fig_coverage, args.fig_end_effector]
    with Stage("babble", params, inputs=[], outputs=outputs, seeds={"seed": args.seed}):
        data = generate(params, args.seed)
        save_npz(args.out, data)
        runs = _figure_runs(params, args.seed, data)
        save_figure(args.fig_coverage, figure_coverage(runs))
        save_figure(args.fig_end_effector, figure_end_effector(runs))
    return 0
