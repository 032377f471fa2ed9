"""The closed loop (dpm/avoid): candidate plans, the decision rule, paired bars, the oracle, and
the refusals of bad input. The workflow's controllers on the tiny profile: test_avoid_workflow.py.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from dpm.avoid.controllers import Oracle, Random, Task, check_tau, choose
from dpm.avoid.episode import Decision, World, run
from dpm.avoid.plans import KINDS, Progress, candidates, plan
from dpm.config import load_config
from dpm.errors import InputError
from dpm.params import stage_params
from dpm.robot import TARGET_HIGH
from dpm.simulate.maneuvers import task_target

DURATIONS = {"hold": 3, "retract": 2, "reverse": 3}
CONFIG = load_config(["config.yaml"])
BAR1 = CONFIG["scenarios"]["bar1_cw"]
SPEEDS = [CONFIG["simulate"]["bar_speed"]]


def test_candidates_on_the_task_come_in_tie_order_and_start_where_the_arm_is() -> None:
    at = Progress(7.0, task_target(7.0))
    opts = candidates(DURATIONS, at, 5)
    assert [p.kind for p in opts] == list(KINDS[:4])
    for p in opts:  # every plan's first action leaves from the targets now
        assert np.allclose(p.steps[0].target - p.steps[0].action, at.target)
    task = opts[0]
    assert [s.phase for s in task.steps] == [8.0, 9.0, 10.0, 11.0, 12.0]
    assert (opts[1].actions(5) == 0).all()  # hold: zero actions, padded past its end too


def test_off_the_loop_the_task_plan_first_goes_back_and_reverse_is_not_offered() -> None:
    at = Progress(4.0, task_target(4.0) + np.array([0.0, -0.3, 0, 0, 0, 0, 0]))
    opts = candidates(DURATIONS, at, 4)
    assert "reverse" not in [p.kind for p in opts]
    task = opts[0]
    back = [s for s in task.steps if s.phase == 4.0]
    assert back and np.allclose(back[-1].target, task_target(4.0))  # the leg ends on the loop
    assert task.steps[len(back)].phase == 5.0  # then the task runs on


def test_a_candidate_that_leaves_the_joint_limits_is_refused_naming_it() -> None:
    near = task_target(0.0).copy()
    near[1] = TARGET_HIGH[1] + 0.5  # a target past joint s1's range
    with pytest.raises(InputError, match="maneuver 'retract'"):
        plan("retract", 2, Progress(0.0, near), 3)


def test_the_rule_carries_on_below_tau_else_takes_the_first_safe_one_else_carries_on() -> None:
    opts = candidates(DURATIONS, Progress(0.0, task_target(0.0)), 4)
    assert choose(opts, np.array([0.4, 0.1, 0.1, 0.0]), 0.5) == 0
    assert choose(opts, np.array([0.6, 0.1, 0.1, 0.3]), 0.5) == 1  # hold before reverse
    assert choose(opts, np.array([0.6, 0.2, 0.1, 0.0]), 0.15) == 2  # the first at most tau
    assert choose(opts, np.array([0.9, 0.8, 0.9, 0.7]), 0.5) == 0  # none safe: no maneuver
    assert choose(opts, np.array([1.0, 1.0, 1.0, 1.0]), 1.0) == 0  # tau 1: never deviates
    assert choose(opts, np.array([1.0, 0.0, 1.0, 0.0]), 0.5) == 1  # oracle: first of the safe


@pytest.mark.parametrize("tau", [-0.1, 1.5])
def test_tau_outside_0_1_is_refused(tau: float) -> None:
    with pytest.raises(InputError, match=r"outside \[0, 1\]"):
        check_tau(tau)
    with pytest.raises(InputError, match=r"outside \[0, 1\]"):
        Random(tau, 0)


def _episode(controller, steps: int = 40, seed: int = 5) -> dict[str, np.ndarray]:
    """Seed 5: the bar hits the uncontrolled arm at steps 31-37."""
    world = World(BAR1, None)
    try:
        ep, _ = run(world, controller, 0, steps, SPEEDS, seed, DURATIONS, 7)
    finally:
        world.close()
    return ep


@pytest.fixture(scope="module")
def none_and_oracle() -> tuple[dict, dict]:
    return _episode(Task()), _episode(Oracle(6))


def test_the_bars_move_the_same_whatever_the_arm_does(none_and_oracle) -> None:
    plain, oracle = none_and_oracle
    assert plain["contact"].any(), "the comparison means little without a contact"
    assert not np.array_equal(plain["states"], oracle["states"])  # the arm did differ
    assert np.array_equal(plain["bar_angle"], oracle["bar_angle"])
    assert np.array_equal(plain["bar_speed"], oracle["bar_speed"])


def test_the_oracle_avoids_every_contact_its_rollouts_see(none_and_oracle) -> None:
    plain, oracle = none_and_oracle
    risk = oracle["risk"][np.arange(len(oracle["chosen"])), oracle["chosen"]]
    assert np.isfinite(risk).all()
    assert not oracle["contact"][risk == 0].any()  # a step it saw free was free
    assert plain["contact"].sum() == 7 and oracle["contact"].sum() == 0


class _EveryCandidate(Oracle):
    """The oracle scoring every candidate (shared prefixes once), then choose()."""

    def decide(self, obs, options, running):
        touch = self.world.rollout_contacts([p.actions(self.horizon + 1) for p in options])
        risk = np.array(touch, float)
        return Decision(options[choose(options, risk, 0.5)], risk=risk)


def test_the_oracle_scoring_up_to_the_first_safe_chooses_as_scoring_every_one(
    none_and_oracle,
) -> None:
    _, oracle = none_and_oracle
    every = _episode(_EveryCandidate(6))
    assert np.array_equal(oracle["chosen"], every["chosen"])
    assert np.array_equal(oracle["states"], every["states"])
    scored = np.isfinite(oracle["risk"])
    assert (oracle["risk"][scored] == every["risk"][scored]).all()  # what it scored, exact
    assert (~scored).any() and np.isfinite(every["risk"]).sum() > scored.sum()  # it skipped


def test_the_uncontrolled_arm_runs_the_periodic_task(none_and_oracle) -> None:
    plain, _ = none_and_oracle
    assert (plain["maneuver"] == 0).all()
    assert float(plain["final_phase"]) == 40.0
    assert np.array_equal(plain["task_phase"], np.arange(40, dtype=np.float32))


def test_unknown_controller_is_refused_with_one_line(capsys) -> None:
    from dpm.cli import main

    params = json.dumps(stage_params(CONFIG, "avoid", "bar1_cw"))
    argv = [
        "avoid",
        "--params",
        params,
        "--seed",
        "0",
        "--controller",
        "psychic",
        "--scenario",
        "bar1_cw",
        "--split",
        "val",
        "--out",
        "/tmp/never.npz",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--controller: 'psychic'" in err[0]


def _stream(name: str, m: int):
    from bench.avoid_latency import random_model
    from dpm.pam.inference import StreamingPAM

    model, header = random_model(16, m, name)
    stream = StreamingPAM(model, header)
    return stream


def _closed_loop(controller, seed: int = 5, steps: int = 40) -> dict[str, np.ndarray]:
    world = World(BAR1, 16 if controller.needs_frames else None)
    try:
        ep, _ = run(world, controller, 0, steps, SPEEDS, seed, DURATIONS, 7)
    finally:
        world.close()
    return ep


@pytest.mark.parametrize(
    "role, name, m", [("sa", "ConvLSTM-SA-D", 1), ("plan", "ConvLSTM-SA-D", 3)]
)
def test_a_learned_controller_scores_every_candidate_every_step(role: str, name: str, m: int):
    from dpm.avoid.controllers import Learned

    tau = 0.55  # the untrained model's risks lie about 0.53-0.6: some steps on either side
    ep = _closed_loop(Learned(role, _stream(name, m), tau, 6, None))
    scored = np.isfinite(ep["risk"]).sum(1)
    window = 9
    assert (scored[:window] >= 3).all()  # free to choose: the task and at least two maneuvers
    assert (scored >= 1).all()  # committed to a maneuver: its own risk, still streamed
    free = np.flatnonzero(scored >= 3)
    free = free[free >= window]
    # every free warm step: the first candidate (KINDS order) at most tau, else the task
    assert len(free)
    for t in free:
        risk = ep["risk"][t]
        ok = np.flatnonzero(risk <= tau)
        assert ep["chosen"][t] == (ok[0] if len(ok) else KINDS.index("task"))
    assert (ep["risk"][free, 0] > tau).any() and (ep["risk"][free, 0] <= tau).any()
    assert ep["depth"].shape == (40, 16, 16) and ep["frame"].dtype == np.uint8


class _RetractOnce(Task):
    """Takes a retract at step 9, committed; otherwise the first option (as every controller
    does while a plan runs)."""

    def decide(self, obs, options, running):
        if obs.t == 9:
            return Decision(plan("retract", 2, obs.progress, 1), keep=True)
        return Decision(options[0])


def test_a_committed_maneuver_runs_its_whole_part_before_the_next_choice() -> None:
    ep = _closed_loop(_RetractOnce())
    commit = plan("retract", 2, Progress(9.0, task_target(9.0)), 1).commit
    assert commit >= 4  # the way up to the pose
    assert (ep["chosen"][9 : 9 + commit] == KINDS.index("retract")).all()
    assert ep["chosen"][9 + commit] == KINDS.index("task")  # then the leg back


def test_the_vision_controller_runs_its_one_maneuver_when_it_fires():
    from dpm.avoid.controllers import Learned

    fixed = {"kind": "retract", "duration": 2}
    ep = _closed_loop(Learned("vision", _stream("ConvLSTM-D", 1), 0.0, 6, fixed))
    off = np.flatnonzero(ep["maneuver"] != 0)
    assert off.size and off[0] == 9  # tau 0: it fires as soon as the window is full
    assert set(ep["maneuver"][off]) == {2}  # retract only, run to its end
    assert np.isfinite(ep["risk"]).sum(1).max() == 1  # one risk a step: actions unseen


def test_the_reactive_controller_retracts_after_the_ddm_detects_the_bar(tmp_path_factory):
    from ddm_fixtures import babble_arrays, trained

    from dpm.avoid.controllers import Reactive
    from dpm.label.score import score_bound
    from dpm.label.stage import babble_thresholds

    ddm = trained(str(tmp_path_factory.getbasetemp() / "ddm_fixture"))  # test_ddm's, cached
    label = {"mc_passes": 10, "quantile": 0.995}
    threshold = babble_thresholds(ddm["model"], ddm["norm"], babble_arrays(), label, 0)["bound"]
    detector = (ddm["model"], ddm["norm"], threshold, 10, score_bound)
    ep = _closed_loop(Reactive({"kind": "retract", "duration": 2}, 1, detector, 0))
    first_contact = int(np.flatnonzero(ep["contact"])[0])
    off = np.flatnonzero(ep["maneuver"] != 0)
    assert off.size and first_contact < off[0] <= first_contact + 3  # after the hit, at once
    assert set(ep["maneuver"][off]) == {2}


def test_a_random_controller_maneuvers_at_its_rate_and_repeats_byte_for_byte():
    """Same seed, same episode: the closed loop's runs are deterministic (the tiny workflow's
    second fresh run leaves them out)."""
    first, again = _closed_loop(Random(0.2, 3)), _closed_loop(Random(0.2, 3))
    assert (first["maneuver"] != 0).any() and float(first["final_phase"]) < 40.0
    for key in first:
        assert first[key].tobytes() == again[key].tobytes(), key
