"""`dpm avoid-branch`: counterfactual training data for the closed loop's PAMs (thesis ch. 5).

A plan-conditioned PAM answers "will I be hit in the next k steps if I do this?". Varied
episodes show each step under one plan only, the one the arm happened to run, so what a plan
changes can only be inferred across episodes, from rare random maneuvers. Here the simulator
answers the question for every candidate at the same moment: the arm runs the varied policy (the
task interrupted by random maneuvers, simulate's `varied_steps`) among the closed loop's
prescribed bars (episode.World), and at random steps b (probability `avoid.branches.rate` a
step) the state is copied into the twin arm and every candidate plan the controller would be
offered there (plans.candidates) is rolled out for k + 1 steps. Each candidate gives
one branch: the window the PAM reads (steps b-j .. b, shared by the point's candidates) followed
by that candidate's states. The DDM labels branches like any episode (`dpm label`); contact
truth is kept only for the audit. The episode itself goes on under its own plan.

DAgger-style rounds (`--model`, `--choice`): the arm runs the plan controller instead of the
varied policy (dpm.avoid.controllers.Learned at the tau its validation chose, avoid.stream as
its runs), so the branch points are the states the controller's own maneuvers lead to, the
states its closed-loop runs meet and varied episodes do not (Ross et al., 2011: train on the
learner's own state distribution). The same branches file; with L = derive_seed(seed,
"avoid_branch", "loop", scenario), the bars of episode e from derive_seed(L, e) and its branch
points from derive_seed(L, "points", e): not the varied episodes' nor any closed-loop split's.

File (`avoid/data/{scenario}/branches.npz`): branches [N, T] with T = j + k + 2: states, actions
(the window's executed actions, then the candidate's a_b .. a_b+k, zero where its plan has
ended: the arm holds, as Plan.actions pads; the last step's action is never used), contact,
contact_force; `point` [N] (which branch point), `kind` [N] (plans.ESCAPE_CODES of the candidate);
per point [P]: depth and frame [P, j+1, R, R] (the window's frames), `episode`, `t`; `window`
(j). Seeds: derive_seed(seed, "avoid_branch", scenario, episode) for the bars, with "maneuvers"
and "points" appended for the policy and the branch points.
"""

from __future__ import annotations

import argparse
import sys
from collections import deque
from typing import Any

import numpy as np

from dpm.avoid.choice import load_choice
from dpm.avoid.controllers import learned, load_stream
from dpm.avoid.episode import Decision, Observation, World, run
from dpm.avoid.plans import Plan, Progress, candidates, code
from dpm.avoid.study import rule_of, stream_of
from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.io import save_npz
from dpm.provenance import Stage
from dpm.robot import CONTROL_DT
from dpm.robot.mjcf import CAMERA_FAR, CAMERA_NEAR
from dpm.simulate.maneuvers import spec_from_params, varied_steps


def explore(
    world: World,
    steps: int,
    speeds: list[dict],
    seeds: tuple[int, int, int],
    spec: Any,
    durations: dict[str, int],
    window: int,
    horizons: int,
    rate: float,
) -> tuple[list[dict[str, np.ndarray]], list[dict[str, np.ndarray]]]:
    """One varied episode with its branch points -> (branches, points): each branch's arrays
    [T, ...] (module docstring) and each point's window frames [j+1, R, R] and step."""
    bars_seed, policy_seed, points_seed = seeds
    state = world.start(steps, speeds, bars_seed)
    policy = varied_steps(np.random.default_rng(policy_seed), spec)
    points_rng = np.random.default_rng(points_seed)
    after = horizons + 1  # the candidate's a_b .. a_b+k: labels b+1 .. b+k need s_b+k+1
    past: deque = deque(maxlen=window + 1)  # (state, depth, frame, action, contact, force)
    progress = Progress()
    branches: list[dict[str, np.ndarray]] = []
    points: list[dict[str, np.ndarray]] = []
    assert world.camera is not None
    for t in range(steps):
        depth, frame = world.camera.shoot()
        past.append([state, depth, frame, None, False, 0.0])
        if window <= t <= steps - after - 1 and points_rng.random() < rate:
            points.append(
                {
                    "depth": np.stack([p[1] for p in past]),
                    "frame": np.stack([p[2] for p in past]),
                    "t": np.int32(t),
                }
            )
            for plan in candidates(durations, progress, after):
                branches.append(_branch(world, list(past), plan, after, len(points) - 1))
        step, _ = next(policy)
        state = world.step(step.action)
        progress.advance(step)
        past[-1][3:] = [step.action, world.arm.contact, world.arm.contact_force]
    return branches, points


class Brancher:
    """A controller's closed-loop episode with branch points: at each step t (j <= t <= T - k
    - 2, with probability `rate`) every candidate offered there is rolled out in the twin arm
    before the controller's choice runs (the same branches as `explore`'s)."""

    needs_frames = True

    def __init__(
        self,
        inner: Any,
        durations: dict[str, Any],
        steps: int,
        window: int,
        horizons: int,
        rate: float,
        seed: int,
    ) -> None:
        self.inner, self.durations, self.steps = inner, durations, steps
        self.window, self.after_steps, self.rate, self.seed = window, horizons + 1, rate, seed
        self.branches: list[dict[str, np.ndarray]] = []
        self.points: list[dict[str, np.ndarray]] = []

    def reset(self, episode: int, world: World) -> None:
        self.inner.reset(episode, world)
        self.world, self.episode = world, episode
        self.rng = np.random.default_rng(derive_seed(self.seed, "points", episode))
        self.past: deque = deque(maxlen=self.window + 1)  # as explore's

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        self.past.append([obs.state, obs.depth, obs.frame, None, False, 0.0])
        t, after = obs.t, self.after_steps
        if self.window <= t <= self.steps - after - 1 and self.rng.random() < self.rate:
            self.points.append(
                {
                    "depth": np.stack([p[1] for p in self.past]),
                    "frame": np.stack([p[2] for p in self.past]),
                    "t": np.int32(t),
                    "episode": np.int32(self.episode),
                }
            )
            point = len(self.points) - 1
            for plan in candidates(self.durations, obs.progress, after):
                self.branches.append(_branch(self.world, list(self.past), plan, after, point))
        return self.inner.decide(obs, options, running)

    def after(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None:
        self.inner.after(state, action, next_state)
        arm = self.world.arm
        self.past[-1][3:] = [action, arm.contact, arm.contact_force]


def varied(
    args: argparse.Namespace, params: dict[str, Any], world: World, speeds: list[dict]
) -> tuple[list[dict], list[dict]]:
    """The branches of `avoid.branches.episodes` varied episodes (explore)."""
    spec, b = spec_from_params(params), params["branches"]
    j, k = int(params["pam.window"]), int(params["pam.horizons"])
    branches: list[dict] = []
    points: list[dict] = []
    for e in range(int(b["episodes"])):
        base = derive_seed(args.seed, "avoid_branch", args.scenario, e)
        seeds = (base, derive_seed(base, "maneuvers"), derive_seed(base, "points"))
        got, at = explore(
            world, params["steps"], speeds, seeds, spec, params["candidates"],
            j, k, float(b["rate"]),
        )  # fmt: skip
        branches += [{**g, "point": g["point"] + len(points)} for g in got]
        points += [{**p, "episode": np.int32(e)} for p in at]
    return branches, points


def on_policy(
    args: argparse.Namespace, params: dict[str, Any], world: World, speeds: list[dict]
) -> tuple[list[dict], list[dict]]:
    """The branches of `avoid.branches.episodes` closed-loop episodes of the plan controller
    (module docstring: DAgger-style rounds)."""
    if args.choice is None:
        raise InputError("--choice: branching under the plan controller needs its choice.json")
    import torch

    torch.set_num_threads(getattr(args, "threads", 1))
    choice = load_choice(args.choice)
    if "plan" not in choice:
        raise InputError(f"{args.choice}: no 'plan' setting (the plan controller's tau)")
    if "horizon" not in params:
        raise InputError("config key 'avoid.horizon': branching under the plan controller needs h")
    stream = load_stream(args.model, "plan", True, stream_of(params))
    steps, horizon = int(params["steps"]), int(params["horizon"])
    inner = learned("plan", stream, float(choice["plan"]), horizon, None, rule_of(params), steps)
    j, k = int(params["pam.window"]), int(params["pam.horizons"])
    b = params["branches"]
    length = max(stream.plan_steps, horizon + 1)
    seed = derive_seed(args.seed, "avoid_branch", "loop", args.scenario)
    brancher = Brancher(inner, params["candidates"], steps, j, k, float(b["rate"]), seed)
    for e in range(int(b["episodes"])):
        run(world, brancher, e, steps, speeds, derive_seed(seed, e), params["candidates"], length)
    return brancher.branches, brancher.points


def _branch(world: World, past: list, plan: Any, after: int, point: int) -> dict[str, np.ndarray]:
    """One candidate's branch: the window's steps, then its rollout in the twin arm."""
    actions = plan.actions(after)
    states, contact, force = world.rollout(actions)
    window = past[:-1]  # steps b-j .. b-1: executed; step b: the candidate's first action
    return {
        "states": np.vstack([[p[0] for p in past], states]).astype(np.float32),
        "actions": np.vstack([[p[3] for p in window], actions, np.zeros((1, 7))]).astype(
            np.float32
        ),
        "contact": np.concatenate([[p[4] for p in window], contact, [False]]).astype(bool),
        "contact_force": np.concatenate([[p[5] for p in window], force, [0.0]]).astype(np.float32),
        "point": np.int32(point),
        "kind": np.int8(code(plan.kind)),
    }


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "avoid_branch")
    definition = params["scenario"]
    speeds = [bar.get("speed", params["simulate.bar_speed"]) for bar in definition["bars"]]
    j, k = int(params["pam.window"]), int(params["pam.horizons"])
    if params["steps"] < j + k + 2:
        raise InputError(
            f"config key 'avoid.steps': {params['steps']} steps leave no branch point for "
            f"window {j} and {k} horizons"
        )
    inputs = [p for p in (args.model, args.choice) if p]
    with Stage(
        "avoid_branch", params, inputs=inputs, outputs=[args.out], seeds={"seed": args.seed}
    ):
        world = World(definition, params["simulate.resolution"])
        branches: list[dict] = []
        points: list[dict] = []
        try:
            if args.model is not None:
                branches, points = on_policy(args, params, world, speeds)
            else:
                branches, points = varied(args, params, world, speeds)
        finally:
            world.close()
        if not branches:
            raise InputError(
                "config key 'avoid.branches': no branch point drawn (raise its episodes or rate)"
            )
        arrays = {k_: np.stack([x[k_] for x in branches]) for k_ in branches[0]}
        arrays.update({k_: np.stack([p[k_] for p in points]) for k_ in points[0]})
        arrays.update(
            window=np.int32(j),
            scenario=np.array(args.scenario),
            seed=np.array(args.seed, np.int64),
            rate_hz=np.array(1.0 / CONTROL_DT),
            camera_near=np.array(CAMERA_NEAR),
            camera_far=np.array(CAMERA_FAR),
        )
        save_npz(args.out, arrays)
    contacts = arrays["contact"][:, j : j + k + 1].any(axis=1)
    print(
        f"avoid-branch {args.scenario}: {len(points)} points x candidates = {len(branches)} "
        f"branches; {contacts.mean():.3f} of them touch a bar within {k + 1} steps",
        file=sys.stderr,
    )
    return 0
