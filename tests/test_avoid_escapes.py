"""The closed loop's cheap escapes (dpm/avoid/plans.py: wait, scale, lift), their task cost
computed ahead, the cost-aware rule, speed and separation monitoring (dpm/avoid/ssm.py), the
shared rollouts of the oracle, and the refusals of bad candidates, lambdas, distances and of a
study overlay below its minimum."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dpm.avoid.controllers import Oracle, Rule, Task, check_lambda, choose, choose_cost
from dpm.avoid.episode import Decision, World, run
from dpm.avoid.plans import Plan, Progress, candidates, catalogue, offers, plan
from dpm.avoid.ssm import SSM, check_distance, separation
from dpm.avoid.study import check_study, episode_seed
from dpm.config import load_config, parse_params
from dpm.errors import InputError
from dpm.params import avoid_stage_params
from dpm.simulate.maneuvers import task_target

CONFIG = load_config(["config.yaml"])
BAR1 = CONFIG["scenarios"]["bar1_cw"]
SPEEDS = [CONFIG["simulate"]["bar_speed"]]
ESCAPES = {
    "hold": 1,
    "retract": 2,
    "reverse": 3,
    "wait": [1, 3, 6],
    "scale": [[0.0, 3], [0.5, 4], [1.5, 6], [2.0, 4]],
    "lift": [[0.3, 0], [0.5, 2]],
}


def _realised(p: Plan, at: Progress, steps: int = 60) -> float:
    """Run the whole plan from `at`, then the task, for `steps`: the clock's shortfall against
    the task run from `at` as long (what the report's task cost pools)."""
    now = Progress(at.phase, at.target.copy(), at.t)
    for step in p.steps:
        now.advance(step)
    while now.t < at.t + steps:
        now.advance(plan("task", 0, now, 1).steps[0])
    return (at.phase + steps) - now.phase


@pytest.mark.parametrize("phase", [0.0, 7.0, 13.5])
@pytest.mark.parametrize("behind", [0, 4])
def test_every_candidates_cost_computed_ahead_is_the_cost_realised_when_taken(phase, behind):
    at = Progress(phase, task_target(phase), int(np.ceil(phase)) + behind)
    opts = candidates(ESCAPES, at, 7)
    kinds = {p.kind for p in opts}
    assert {"wait", "scale", "lift", "retract", "reverse"} <= kinds
    assert ("scale2x4" in [p.name for p in opts]) == (at.lag > 0)  # a catch-up only when behind
    for p in opts:
        assert _realised(p, at) == pytest.approx(p.cost, abs=1e-9), p.name
    costs = {p.name: p.cost for p in opts}
    assert costs["task"] == 0 and costs["wait3"] == 3 and costs["scale0.5x4"] == 2
    assert costs["reverse"] == 6 and costs["hold"] == 1
    if at.lag > 0:  # a catch-up gains at most the lag
        assert -at.lag <= costs["scale1.5x6"] < 0


def test_off_the_loop_the_cost_counts_the_leg_back_and_scale_and_lift_are_not_offered():
    at = Progress(4.0, task_target(4.0) + np.array([0.0, -0.3, 0, 0, 0, 0, 0]), 4)
    opts = {p.name: p for p in candidates(ESCAPES, at, 7)}
    assert not any(n.startswith(("scale", "lift", "reverse")) for n in opts)
    assert opts["task"].cost == 3  # the 0.3 rad leg back at 0.1 rad a step
    assert opts["wait3"].cost == 6
    for p in opts.values():
        assert _realised(p, at) == pytest.approx(p.cost), p.name


class _TakeWhole(Task):
    """Takes the candidate `name` at step `at`, whole (every step committed), then the task."""

    def __init__(self, name: str, at: int) -> None:
        self.name, self.at, self.cost = name, at, None

    def decide(self, obs, options, running):
        if obs.t == self.at and not running:
            p = next(o for o in options if o.name == self.name)
            self.cost = p.cost
            return Decision(Plan(p.kind, p.steps, len(p.steps), p.name, p.cost), keep=True)
        return Decision(options[0])


@pytest.mark.parametrize("name", ["wait3", "scale0.5x4", "lift0.5x2", "retract"])
def test_in_the_simulator_a_taken_candidate_costs_the_episode_what_was_computed(name):
    world = World(BAR1, None)
    try:
        ctrl = _TakeWhole(name, 5)
        ep, _ = run(world, ctrl, 0, 40, SPEEDS, 5, ESCAPES, 7)
    finally:
        world.close()
    assert 40.0 - float(ep["final_phase"]) == pytest.approx(ctrl.cost)
    assert ep["chosen"][5] == catalogue(ESCAPES).index(name)
    assert ep["risk"].shape == (40, len(catalogue(ESCAPES)))


def test_the_cost_aware_rule_takes_the_cheapest_safe_candidate():
    at = Progress(10.0, task_target(10.0), 14)
    opts = candidates(ESCAPES, at, 7)
    names = [p.name for p in opts]
    risk = np.ones(len(opts))
    for safe in ("retract", "wait6", "scale0.5x4", "lift0.5x2"):
        risk[names.index(safe)] = 0.0
    pick = choose_cost(opts, risk, 0.5, 200)
    assert names[pick] == "scale0.5x4"  # cost 2: the cheapest of the safe ones
    assert names[choose(opts, risk, 0.5)] == "scale0.5x4"  # first-safe, by cost, agrees
    # a contact worth less than the cheapest escape (lambda 1 % of 200 steps = 2 < 2 + ...):
    # carry on, or catch up, whatever the risk
    assert opts[choose_cost(opts, risk, 0.001, 200)].cost <= 0
    # graded risks: the task 0.2, wait3 0 (cost 3 steps), the rest 0.9 (the catch-up scale2x4
    # gains the 4 steps the arm is behind): lambda x risk + cost / 200
    graded = np.full(len(opts), 0.9)
    graded[0], graded[names.index("wait3")] = 0.2, 0.0
    assert names[choose_cost(opts, graded, 0.2, 200)] == "wait3"  # 0.015 < task's 0.04
    assert names[choose_cost(opts, graded, 0.05, 200)] == "task"  # 0.01 < wait3's 0.015
    assert names[choose_cost(opts, graded, 0.01, 200)] == "scale2x4"  # -0.011 < task's 0.002
    assert Rule("cost_aware", 0.5, 200)(opts, risk) == pick


@pytest.mark.parametrize("lam", [-0.1, 1.5, float("nan")])
def test_a_lambda_outside_0_1_is_refused(lam):
    with pytest.raises(InputError, match="avoid.lambdas"):
        check_lambda(lam)


@pytest.mark.parametrize("d", [0.0, -0.2, 1.5])
def test_a_distance_out_of_range_is_refused(d):
    with pytest.raises(InputError, match="avoid.ssm_distances"):
        check_distance(d)


@pytest.mark.parametrize(
    "bad, key",
    [
        ({"jump": 3}, "avoid.candidates.jump"),
        ({"scale": [[1.0, 3]]}, "avoid.candidates.scale"),
        ({"scale": [[2.5, 3]]}, "avoid.candidates.scale"),
        ({"lift": [[0.0, 1]]}, "avoid.candidates.lift"),
        ({"wait": [0]}, "avoid.candidates.wait"),
    ],
)
def test_an_unknown_or_out_of_range_candidate_is_refused_naming_the_key(bad, key):
    with pytest.raises(InputError, match=key.replace(".", r"\.")):
        offers(bad)


def test_the_schema_refuses_bad_candidates_lambdas_and_distances_in_one_line():
    base = avoid_stage_params(CONFIG, "avoid", "bar1_cw", "oracle")
    for key, value in (
        ("candidates", {"jump": 2}),
        ("lambdas", [2.0]),
        ("ssm_distances", [0.0]),
        ("rule", "greedy"),
    ):
        with pytest.raises(InputError, match=f"avoid.{key}") as err:
            parse_params(json.dumps({**base, key: value}), "avoid")
        assert "\n" not in str(err.value)


def test_a_bad_candidate_is_refused_by_the_stage_with_exit_2(capsys):
    from dpm.cli import main

    params = {**avoid_stage_params(CONFIG, "avoid", "bar1_cw", "oracle")}
    params["candidates"] = {"scale": [[1.0, 2]]}  # the schema lets 1.0 by; the stage does not
    argv = ["avoid", "--params", json.dumps(params), "--seed", "0", "--controller", "oracle"]
    argv += ["--scenario", "bar1_cw", "--split", "val", "--out", "/tmp/never.npz"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "avoid.candidates.scale" in err[0]


def test_ssm_stops_inside_d_slows_inside_2d_and_runs_on_outside():
    world = World(BAR1, None)
    try:
        world.start(40, SPEEDS, 5)
        at = Progress(0.0, task_target(0.0), 0)
        gap = separation(world, 6)
        assert 0.05 < gap < 0.6, gap  # seed 5: the bar well away from the arm at t = 0
        from dpm.avoid.episode import Observation

        obs = Observation(0, world.arm.state(), None, None, at)
        opts = candidates(ESCAPES, at, 7)

        def pick(d: float) -> str:
            ssm = SSM(d, 6)
            ssm.reset(0, world)
            return ssm.decide(obs, opts, False).plan.name

        assert pick(1.2 * gap) == "hold"  # inside d: stop
        assert pick(0.7 * gap) == "scale0.5x4"  # inside 2d: the slowest rate offered below 1
        assert pick(0.4 * gap) == "task"  # outside 2d: the task
        behind = Observation(0, world.arm.state(), None, None, Progress(0.0, at.target, 5))
        ssm = SSM(0.4 * gap, 6)
        ssm.reset(0, world)
        late = candidates(ESCAPES, behind.progress, 7)
        assert ssm.decide(behind, late, False).plan.name == "task"  # behind: no catch-up
        # the sweep looks ahead at the bar's speed now: a longer look-ahead sees no farther
        assert separation(world, 12) <= gap <= separation(world, 1)
    finally:
        world.close()


def test_ssm_avoids_contacts_of_the_uncontrolled_arm_at_a_cost():
    world = World(BAR1, None)
    try:
        plain, _ = run(world, Task(), 0, 40, SPEEDS, 5, ESCAPES, 7)
        ssm, _ = run(world, SSM(0.15, 6), 0, 40, SPEEDS, 5, ESCAPES, 7)
    finally:
        world.close()
    assert plain["contact"].sum() > 0
    assert ssm["contact"].sum() < plain["contact"].sum()
    assert float(ssm["final_phase"]) < 40.0


def test_shared_rollouts_answer_as_fresh_ones():
    world = World(BAR1, None)
    try:
        world.start(40, SPEEDS, 5)
        progress = Progress()
        touched = 0
        for t in range(36):
            opts = candidates(ESCAPES, progress, 7)
            acts = [p.actions(7) for p in opts]
            fresh = [world.rollout_contact(a) for a in acts]
            assert world.rollout_contacts(acts) == fresh, t
            touched += sum(fresh)
            step = opts[0].steps[0]
            world.step(step.action)
            progress.advance(step)
        assert touched > 0
    finally:
        world.close()


def test_the_oracle_with_cheap_escapes_avoids_the_contact_for_less():
    world = World(BAR1, None)
    try:
        old, _ = run(world, Oracle(6), 0, 40, SPEEDS, 5, {"hold": 1, "retract": 2}, 7)
        new, _ = run(world, Oracle(6), 0, 40, SPEEDS, 5, ESCAPES, 7)
    finally:
        world.close()
    assert old["contact"].sum() == 0 and new["contact"].sum() == 0
    assert float(new["final_phase"]) > float(old["final_phase"])


def test_a_study_overlay_below_its_minimum_is_refused_naming_the_key():
    study = load_config(["config.yaml", "configs/avoid_study.yaml"])
    avoid = study["avoid"]
    check_study(avoid)  # the overlay meets its own minimum
    for where, key in (
        (("episodes", "val"), "avoid.episodes.val"),
        (("episodes", "test"), "avoid.episodes.test"),
        (("episodes", "test_of", "bar1_cw"), "avoid.episodes.test_of.bar1_cw"),
    ):
        bad = json.loads(json.dumps(avoid))
        node = bad
        for k in where[:-1]:
            node = node[k]
        node[where[-1]] = 3
        with pytest.raises(InputError, match=key.replace(".", r"\.")):
            check_study(bad)
    unsealed = {k: v for k, v in avoid.items() if k != "test_seed"}
    with pytest.raises(InputError, match="avoid.test_seed"):
        check_study(unsealed)


def test_a_study_below_its_minimum_stops_the_workflow_with_exit_2(tmp_path):
    import subprocess
    import sys

    overlay = tmp_path / "low.yaml"
    overlay.write_text("avoid:\n  episodes: {val: 24, test: 16, test_of: {bar1_cw: 20}}\n")
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "snakemake",
            "-n",
            "--configfile",
            "configs/avoid_study.yaml",
            str(overlay),
        ],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert "avoid.episodes.test_of.bar1_cw" in out.stderr + out.stdout


def test_a_studys_test_episodes_have_their_own_seeds():
    plain = {"episodes": {"val": 1, "test": 1}}
    study = {**plain, "test_seed": 1}
    assert episode_seed(0, plain, "bar1_cw", "test", 0) != episode_seed(
        0, study, "bar1_cw", "test", 0
    )
    assert episode_seed(0, plain, "bar1_cw", "val", 0) == episode_seed(
        0, study, "bar1_cw", "val", 0
    )
    seeds = {episode_seed(0, study, "bar1_cw", "test", e) for e in range(40)}
    dev = {
        episode_seed(0, plain, s, sp, e)
        for s in ("bar1_cw",)
        for sp in ("val", "test")
        for e in range(40)
    }
    assert len(seeds) == 40 and not seeds & dev


def _fake_run(contacts: list[int], phase: list[float], steps: int = 50) -> dict[str, np.ndarray]:
    """A run file's arrays [1, E, T]: `contacts[e]` separate one-step contacts in episode e."""
    c = np.zeros((1, len(contacts), steps), bool)
    for e, n in enumerate(contacts):
        c[0, e, 2 : 2 + 2 * n : 2] = True
    z = np.zeros_like(c, np.float32)
    return {
        "contact": c,
        "contact_force": z,
        "maneuver": np.zeros_like(c, np.int8),
        "final_phase": np.asarray([phase], np.float32),
        "setting": np.array([np.nan]),
    }


def test_the_table_gives_each_controller_as_a_share_of_the_oracle_and_its_cost_over_it():
    from dpm.avoid.report import table_rows

    runs = {
        "none": _fake_run([4, 4, 2, 6], [50, 50, 50, 50]),
        "oracle": _fake_run([0, 1, 0, 0], [50, 49, 50, 50]),  # avoids 15 of 16
        "ssm": _fake_run([2, 4, 1, 3], [40, 45, 50, 45]),  # avoids 6 of 16
    }
    rows = {r["controller"]: r for r in table_rows(runs, "bar1_cw", "1-Bar", BOOT, 0)}
    assert rows["oracle"]["of_oracle"] == 1.0 and rows["oracle"]["cost_vs_oracle"] == 0.0
    assert rows["ssm"]["of_oracle"] == pytest.approx((6 / 16) / (15 / 16))
    assert rows["ssm"]["cost_vs_oracle"] == pytest.approx(20 / 200 - 1 / 200)
    assert rows["ssm"]["of_oracle_lo"] <= rows["ssm"]["of_oracle"] <= rows["ssm"]["of_oracle_hi"]
    lo, hi = rows["ssm"]["cost_vs_oracle_lo"], rows["ssm"]["cost_vs_oracle_hi"]
    assert 0 < lo <= rows["ssm"]["cost_vs_oracle"] <= hi


BOOT = {"samples": 200, "level": 0.95}
