"""The HRI experiment (thesis §4.2) in simulation: folds, contacts, feints, forces, real MuJoCo."""

from __future__ import annotations

import copy
import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from dpm.hri.episode import run_session, simulate_subject, subject_plan
from dpm.hri.folds import SPLITS, assign
from dpm.hri.nominal import NominalArm
from dpm.robot import CONTROL_DT
from dpm.simulate.policy import nominal_rollout

ROOT = Path(__file__).resolve().parent.parent
SUBJECTS = range(6)  # enough draws for touches and feints of both hands' kind


def _merge(into: dict, new: dict) -> dict:
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = v
    return into


@functools.cache
def tiny_params() -> dict:
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    tiny = yaml.safe_load((ROOT / "configs" / "tiny.yaml").read_text())
    return _merge(config, tiny)["hri"]


@functools.cache
def nominal() -> NominalArm:
    return NominalArm()


@functools.cache
def session(index: int) -> tuple:
    """(subject, plan, episode) of tiny-profile subject `index`, frames not rendered."""
    params = tiny_params()
    subject, plan = subject_plan(params, 0, index, nominal())
    ep = run_session(subject, plan, params, nominal(), params["steps"], render=False)
    return subject, plan, ep


def _step(t: float) -> int:
    return int(math.floor(t / CONTROL_DT + 1e-9))


def test_folds_disjoint_and_cover_every_subject() -> None:
    for n, sizes in ((13, (9, 1, 3)), (6, (4, 1, 1)), (3, (1, 1, 1))):
        for rotate in range(3):
            params = {
                "subjects": n,
                "folds": dict(zip(SPLITS, sizes, strict=True)),
                "rotate": rotate,
            }
            folds = assign(params, 0)
            names = [s for split in SPLITS for s in folds[split]]
            assert sorted(names) == [f"S{i + 1:02d}" for i in range(n)]
            assert [len(folds[s]) for s in SPLITS] == list(sizes)
    a = assign({"subjects": 13, "folds": {"train": 9, "val": 1, "test": 3}, "rotate": 0}, 0)
    b = assign({"subjects": 13, "folds": {"train": 9, "val": 1, "test": 3}, "rotate": 1}, 0)
    assert a["test"] != b["test"]  # rotating folds move the test subjects


def test_every_touch_makes_contact_and_no_feint_does() -> None:
    touches = feints = 0
    for i in SUBJECTS:
        _, plan, ep = session(i)
        contact = ep["contact"]
        touched = np.zeros_like(contact)
        for it in plan:
            window = slice(_step(it.t_reach), _step(it.t_back) + 2)
            if it.feint:
                feints += 1
                assert not contact[_step(it.t0) : _step(it.t_end) + 1].any(), (i, it.t_contact)
            else:
                touches += 1
                assert contact[window].any(), (i, it.t_contact)
                # the contact begins near the planned time, not mid-reach
                first = np.flatnonzero(contact[window])[0] + window.start
                assert abs(first * CONTROL_DT - it.t_contact) < 0.6
                touched[window] = True
        assert not (contact & ~touched).any()  # no contact outside a touch
    assert touches >= 3 and feints >= 3


def test_feint_and_its_touch_identical_until_they_diverge() -> None:
    params = tiny_params()
    for i in SUBJECTS:
        subject, plan, _ = session(i)
        k = next((j for j, it in enumerate(plan) if it.feint), None)
        if k is not None:
            break
    assert k is not None
    feint = plan[k]
    steps = _step(feint.t_contact) + 4
    a = run_session(subject, plan[:k] + [feint], params, nominal(), steps)
    b = run_session(subject, plan[:k] + [feint.as_touch()], params, nominal(), steps)
    same = _step(feint.t_div) + 1  # s_t and frame t for t * 0.2 <= t_div
    for key in ("states", "depth", "frame", "contact"):
        assert np.array_equal(a[key][:same], b[key][:same]), key
    assert not np.array_equal(a["frame"][same:], b["frame"][same:])
    assert b["contact"][same:].any() and not a["contact"][_step(feint.t0) :].any()


def test_arm_follows_nominal_until_a_touch_and_leaves_it_during_one() -> None:
    for i in SUBJECTS:
        _, plan, ep = session(i)
        touches = [it for it in plan if not it.feint]
        if touches:
            break
    states = ep["states"]
    nominal_states, _ = nominal_rollout(len(states))
    first = int(np.flatnonzero(ep["contact"])[0])
    before = np.abs(states[: first + 1, :7] - nominal_states[: first + 1, :7]).max()
    assert before < 1e-9  # identical up to rounding while nobody touches the arm
    touch = touches[0]
    during = slice(first + 1, _step(touch.t_release) + 2)
    dev = np.abs(states[during, :7] - nominal_states[during, :7]).max()
    assert dev > 5e-3  # rad: pushed off its path


def test_peak_forces_in_the_configured_range() -> None:
    lo, hi = tiny_params()["force_range"]
    peaks = []
    for i in SUBJECTS:
        _, plan, ep = session(i)
        for it in plan:
            if not it.feint:
                window = slice(_step(it.t_reach), _step(it.t_back) + 2)
                peaks.append(float(ep["contact_force"][window].max()))
    assert peaks and lo <= min(peaks) and max(peaks) <= hi, peaks
    assert hi <= 50.0 and max(peaks) < 50.0  # soft: far below the bars' 60-430 N


def test_no_planned_palm_sinks_deeper_than_its_push() -> None:
    """Every touch of the quick profile's subjects (8 of 500 steps): from APPROACH_S before
    contact until the palm hangs again, the planned palm is never deeper in the nominal arm
    than its push depth (+ SINK_SLACK), so the push, not the arm sweeping through a reaching
    hand, sets the peak force (a sweep once pressed 8.5 cm in and peaked at 92 N)."""
    from dpm.hri.plan import APPROACH_S, SINK_SLACK, Person

    params = yaml.safe_load((ROOT / "config.yaml").read_text())["hri"]
    touches = 0
    for i in range(params["subjects"]):
        subject, plan = subject_plan(params, 0, i, nominal())
        person = Person(subject, plan, nominal())
        for it in plan:
            if it.feint:
                continue
            t = np.arange(it.t_contact - APPROACH_S, it.t_back, 0.01)
            assert nominal().clearance(person.hand(it, t), t).min() >= -(it.depth + SINK_SLACK)
            touches += 1
    assert touches >= 40


def test_same_config_same_bytes_and_noise_is_configurable() -> None:
    params = copy.deepcopy(tiny_params())
    params["steps"] = 60
    a = simulate_subject(params, 0, 1)
    b = simulate_subject(params, 0, 1)
    assert json.dumps(sorted(a)) == json.dumps(sorted(b))
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    assert a["depth"].shape == (1, 60, params["resolution"], params["resolution"])
    params["state_noise"] = 0.01
    c = simulate_subject(params, 0, 1, render=False)
    diff = c["states"] - a["states"]
    assert 0.005 < diff.std() < 0.02
    assert np.array_equal(c["contact"], a["contact"])


@pytest.mark.parametrize("bad", ["S00", "S4", "X01", "S1x"])
def test_bad_subject_name_exits_2(bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    from dpm.cli import main

    rc = main(
        [
            "simulate-hri",
            "--params",
            json.dumps(tiny_params()),
            "--seed",
            "0",
            "--subject",
            bad,
            "--out",
            "/nonexistent/x.npz",
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--subject" in err[0]


# sha256 over every bar scenario's MJCF and the bare arm's, as the bar experiment builds them
BAR_SCENES_SHA = "e6a57c70ac0f7272480c061c2a02695f0d7352ee30dd173e6deaf3246e2d1205"


def test_bar_experiment_untouched() -> None:
    """The HRI hooks (extra bodies, per-substep callback) leave the bar scenes' model text and
    physics exactly as they are, so the bar data, labels, models and tables keep their bytes."""
    import hashlib

    from dpm.config import defaults
    from dpm.robot import Arm
    from dpm.simulate.policy import policy_actions
    from dpm.simulate.scene import scenario_arm

    h = hashlib.sha256()
    scenarios = defaults()["scenarios"]
    for s in scenarios:
        h.update(scenario_arm(scenarios[s])[0].xml.encode())
    h.update(Arm().xml.encode())
    assert h.hexdigest() == BAR_SCENES_SHA
    arms = [scenario_arm(scenarios["bar1_cw"])[0] for _ in range(2)]
    out = []
    for arm, hook in zip(arms, (None, lambda k: None), strict=True):
        arm.reset(bar_angles=np.array([1.0]), bar_speeds=np.array([-1.2]))
        out.append(np.array([arm.step(a, substep=hook) for a in policy_actions(30)]))
    assert np.array_equal(out[0], out[1])


def test_heldout_subjects_drawn_outside_the_training_ranges() -> None:
    from dpm.hri.stage import session_params, subject_index
    from dpm.hri.subjects import draw_subject

    params = tiny_params()
    for kind, ranges in params["heldout"].items():
        p = session_params(params, kind)
        s = draw_subject(p["people"], 0, subject_index(kind, params))
        assert p["steps"] == params["heldout_steps"]
        if "stature" in ranges:
            lo, hi = ranges["stature"]
            assert lo <= s.build.stature <= hi < params["people"]["stature"][0]
    assert session_params(params, "S01") is params


def test_curve_epochs_show_every_model_about_the_same_samples() -> None:
    from dpm.hri.curve_points import points
    from dpm.params import curve_epochs as epochs_for

    curve = {"subjects": [4, 36], "steps": 500, "long": {"subjects": 9, "steps": [500, 3000]},
             "samples": 27000, "max_epochs": 30}  # fmt: skip
    assert points(curve) == [(4, 500), (9, 500), (9, 3000), (36, 500)]
    seen = {p: epochs_for(curve, *p, 9, 10) * p[0] * (p[1] - 19) for p in points(curve)}
    assert all(27000 <= v < 27000 + p[0] * (p[1] - 19) for p, v in seen.items())
    assert epochs_for({**curve, "max_epochs": 5}, 4, 500, 9, 10) == 5


def test_touch_times_spread_over_the_arms_phase() -> None:
    """Contact times fall in every fifth of the policy period (state and action alone cannot
    tell when a touch comes), and feints are about the configured fraction."""
    from dpm.simulate.policy import PERIOD

    params = copy.deepcopy(tiny_params())
    params["steps"] = 1500
    phases, feints = [], []
    for i in range(8):
        _, plan = subject_plan(params, 0, i, nominal())
        phases += [(it.t_contact / CONTROL_DT) % PERIOD / PERIOD for it in plan if not it.feint]
        feints += [it.feint for it in plan]
    counts = np.histogram(phases, bins=5, range=(0, 1))[0]
    assert len(phases) >= 50 and counts.min() >= 0.1 * len(phases), counts
    assert abs(np.mean(feints) - params["feint_fraction"]) < 0.12
