"""Counterfactual branches (dpm/avoid/branches.py, dpm/pam/branches.py): the twin's rollout is
the arm's own future, every candidate of a point shares its window, branch samples gather what
the file says, and the refusals."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dpm.avoid.branches import Brancher, explore
from dpm.avoid.controllers import Task
from dpm.avoid.episode import Decision, World, run
from dpm.avoid.plans import Progress, candidates, code, plan
from dpm.config import derive_seed, load_config
from dpm.errors import InputError
from dpm.pam.branches import BranchSamples, Pooled
from dpm.pam.data import Samples, normalisation
from dpm.params import stage_params
from dpm.simulate.maneuvers import CODES, spec_from_params

CONFIG = load_config(["config.yaml"])
BAR1 = CONFIG["scenarios"]["bar1_cw"]
SPEEDS = [CONFIG["simulate"]["bar_speed"]]
DURATIONS = {"hold": 3, "retract": 2, "reverse": 3}
J, K, M = 4, 4, 5


def test_the_twins_rollout_is_what_the_arm_then_does_byte_for_byte() -> None:
    world = World(BAR1, None)
    try:
        world.start(40, SPEEDS, 5)  # seed 5: the bar hits the uncontrolled arm at steps 31-37
        at = Progress()
        for _ in range(25):
            at.advance(step := candidates({}, at, 1)[0].steps[0])
            world.step(step.action)
        actions = candidates({}, at, 12)[0].actions(12)
        states, contact, force = world.rollout(actions)
        assert world.rollout_contact(actions[:3]) == bool(contact[:3].any())
        lived = [world.step(a) for a in actions]
        assert contact.any()  # the stretch holds a contact: the twin saw the bar too
        assert np.array_equal(states, np.asarray(lived))
    finally:
        world.close()


@pytest.fixture(scope="module")
def explored() -> tuple[list[dict], list[dict]]:
    spec = spec_from_params({"maneuvers": CONFIG["avoid"]["maneuvers"]})
    world = World(BAR1, 16)
    seeds = (3, derive_seed(3, "maneuvers"), derive_seed(3, "points"))
    try:
        return explore(world, 60, SPEEDS, seeds, spec, DURATIONS, J, K, 0.2)
    finally:
        world.close()


def test_every_candidate_of_a_point_shares_its_window_and_runs_its_own_plan(explored) -> None:
    branches, points = explored
    assert len(points) >= 3
    n = K + 1
    for p, point in enumerate(points):
        mine = [b for b in branches if b["point"] == p]
        kinds = [int(b["kind"]) for b in mine]
        assert kinds[0] == CODES["task"] and CODES["hold"] in kinds and CODES["retract"] in kinds
        assert point["depth"].shape == (J + 1, 16, 16)
        for b in mine:
            assert b["states"].shape == (J + n + 1, 28) and b["actions"].shape == (J + n + 1, 7)
            assert np.array_equal(b["states"][: J + 1], mine[0]["states"][: J + 1])
            assert np.array_equal(b["actions"][:J], mine[0]["actions"][:J])
            assert not b["actions"][-1].any()  # the last step's action: never used
        # the candidates differ where their plans do: the first action after the window
        assert len({b["actions"][J].tobytes() for b in mine}) >= 2


def test_a_branchs_actions_are_the_candidates_plan_padded_with_holds(explored) -> None:
    branches, _ = explored
    hold = [b for b in branches if b["kind"] == CODES["hold"]]
    assert all(not b["actions"][J:].any() for b in hold)  # hold: zero actions, then still zero
    reverse = [b for b in branches if b["kind"] == code("reverse")]
    assert reverse and all(not b["actions"][J + DURATIONS["reverse"] :].any() for b in reverse)


def _pooled_parts() -> tuple[Samples, BranchSamples]:
    rng = np.random.default_rng(0)
    e, t, n, p = 2, 12, 6, 3
    episodes = {
        "states": rng.normal(size=(e, t, 28)).astype(np.float32),
        "actions": rng.normal(size=(e, t, 7)).astype(np.float32),
        "depth": rng.uniform(0.5, 3, size=(e, t, 8, 8)).astype(np.float16),
    }
    labels = rng.random((e, t)) < 0.3
    norm = normalisation(episodes)
    tb = J + K + 2
    branches = {
        "states": rng.normal(size=(n, tb, 28)).astype(np.float32),
        "actions": rng.normal(size=(n, tb, 7)).astype(np.float32),
        "depth": rng.uniform(0.5, 3, size=(p, J + 1, 8, 8)).astype(np.float16),
        "point": np.array([0, 0, 1, 1, 2, 2], np.int32),
        "window": np.int32(J),
    }
    blabels = rng.random((n, tb)) < 0.3
    return (
        Samples(episodes, labels, "D", J, K, norm, M),
        BranchSamples(branches, blabels, "D", J, K, norm, M),
    )


def test_a_branch_sample_is_its_points_frames_its_own_plan_and_the_labels_after_b() -> None:
    _, br = _pooled_parts()
    frames, sa, y = br.batch(np.array([3, 0]))
    assert frames.shape == (2, J + 1, 1, 8, 8) and sa.shape == (2, J + 1, 28 + 7 * M)
    assert np.array_equal(frames[0], br.batch(np.array([2]))[0][0])  # branches 2, 3: point 1
    assert not np.array_equal(frames[0], frames[1])
    assert np.array_equal(y[0], br.labels[3, J + 1 : J + 1 + K].astype(np.float32))
    assert np.array_equal(sa[1], br.sa[0, : J + 1])


def test_pooled_batches_are_each_parts_own_in_the_order_asked() -> None:
    episodes, br = _pooled_parts()
    pooled = Pooled(episodes, [br])
    assert len(pooled) == len(episodes) + len(br)
    idx = np.array([len(episodes) + 4, 1, len(episodes), 0])
    frames, sa, y = pooled.batch(idx)
    want = [br.batch(np.array([4])), episodes.batch(np.array([1]))]
    want += [br.batch(np.array([0])), episodes.batch(np.array([0]))]
    for i, (f, s, t) in enumerate(want):
        assert np.array_equal(frames[i], f[0]) and np.array_equal(sa[i], s[0])
        assert np.array_equal(y[i], t[0])


def test_branches_made_for_another_window_or_too_short_for_the_plan_are_refused() -> None:
    episodes, br = _pooled_parts()
    with pytest.raises(InputError, match="made for window 4, model 5"):
        BranchSamples(br.data, br.labels, "D", J + 1, K, episodes.norm, M)
    with pytest.raises(InputError, match="pam.plan_steps is 6"):
        BranchSamples(br.data, br.labels, "D", J, K, episodes.norm, K + 2)


def test_avoid_branch_refuses_episodes_too_short_for_a_branch_point(tmp_path) -> None:
    cfg = json.loads(json.dumps(CONFIG))
    cfg["avoid"]["branches"] = {"episodes": 1, "rate": 0.5}
    cfg["avoid"]["steps"] = 20
    params = json.dumps(stage_params(cfg, "avoid_branch", "bar1_cw"))
    out = tmp_path / "b.npz"
    proc = subprocess.run(
        [sys.executable, "-m", "dpm", "avoid-branch", "--params", params, "--seed", "0",
         "--scenario", "bar1_cw", "--out", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "config key 'avoid.steps'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()


class _RetractAt9(Task):
    """The task, but a retract taken at step 9 and run through its committed part."""

    def decide(self, obs, options, running):
        if obs.t == 9:
            return Decision(plan("retract", 2, obs.progress, 1), keep=True)
        return Decision(options[0])


@pytest.mark.parametrize("inner", [Task, _RetractAt9])
def test_branches_under_a_controller_start_from_its_own_states(inner) -> None:
    """Brancher (DAgger-style rounds): each point's window is the controller's own executed
    steps, and where the controller then runs the task the task's branch is its own future."""
    world = World(BAR1, 16)
    brancher = Brancher(inner(), DURATIONS, 40, J, K, 0.4, 11)
    try:
        ep, _ = run(world, brancher, 0, 40, SPEEDS, 5, DURATIONS, 7)
    finally:
        world.close()
    assert len(brancher.points) >= 3
    if inner is _RetractAt9:
        assert (ep["maneuver"][9:12] == CODES["retract"]).all()
    for p, point in enumerate(brancher.points):
        t = int(point["t"])
        mine = [b for b in brancher.branches if b["point"] == p]
        assert mine[0]["kind"] == CODES["task"]
        for b in mine:
            assert np.array_equal(b["states"][: J + 1], ep["states"][t - J : t + 1])
            assert np.array_equal(b["actions"][:J], ep["actions"][t - J : t])
            assert np.array_equal(b["contact"][:J], ep["contact"][t - J : t])
        if (ep["maneuver"][t : t + K + 2] == 0).all():  # the arm carried on: its own future
            assert np.array_equal(mine[0]["states"][J + 1 :], ep["states"][t + 1 : t + K + 2])
