"""simulate.policy: varied (dpm/simulate/maneuvers.py): the maneuvers step by step and in whole
episodes, their step size and joint limits, the constant policy's bytes, the config's errors.
Real MuJoCo."""

from __future__ import annotations

import json
from typing import Any

import mujoco
import numpy as np
import pytest

from dpm import cli
from dpm.config import defaults, derive_seed
from dpm.errors import InputError
from dpm.robot import HOME, TARGET_HIGH, TARGET_LOW, Arm
from dpm.simulate import policy_actions, simulate
from dpm.simulate.episode import Camera, bar_speeds, start_angles
from dpm.simulate.maneuvers import (
    CODES,
    MAX_STEP,
    RETRACT_POSE,
    STEP_LIMIT,
    Maneuver,
    ManeuverSpec,
    draw,
    maneuver_steps,
    plan_targets,
    task_target,
    varied_plan,
)
from dpm.simulate.policy import PERIOD
from dpm.simulate.scene import scenario_arm

SPEED = {"mean": 1.2, "std": 0.35, "corr": 0.9}
MANEUVERS = {"kinds": ["hold", "retract", "reverse"], "rate": 0.05, "duration": [3, 12]}
SPEC = ManeuverSpec(("hold", "retract", "reverse"), 0.05, (3, 12))


def params(steps: int = 30, policy: str | None = None, **extra: Any) -> dict:
    out = {
        "resolution": 16,
        "steps": steps,
        "episodes": {"train": 2, "val": 1, "test": 1},
        "bar_speed": SPEED,
        "scenario": {"slug": "bar1_cw", **defaults()["scenarios"]["bar1_cw"]},
        **extra,
    }
    if policy is not None:
        out["policy"] = policy
    return out


def old_run_episode(arm, camera, dirs, steps, speeds, seed) -> dict[str, np.ndarray]:
    """run_episode as it was before simulate.policy existed (the constant policy's reference)."""
    rng = np.random.default_rng(seed)
    omega = bar_speeds(rng, steps, dirs, speeds)
    angles = start_angles(arm, rng)
    state = arm.reset(bar_angles=angles, bar_speeds=omega[0])
    actions = policy_actions(steps)
    out: dict[str, list[Any]] = {k: [] for k in ("states", "depth", "frame", "contact", "force")}
    for t in range(steps):
        out["states"].append(state)
        if camera is not None:
            depth, gray = camera.shoot()
            out["depth"].append(depth)
            out["frame"].append(gray)
        arm.set_bar_speeds(omega[t])
        state = arm.step(actions[t])
        out["contact"].append(arm.contact)
        out["force"].append(arm.contact_force)
    ep = {
        "states": np.asarray(out["states"], np.float32),
        "actions": actions.astype(np.float32),
        "contact": np.asarray(out["contact"], bool),
        "contact_force": np.asarray(out["force"], np.float32),
        "bar_speed": omega.astype(np.float32),
    }
    if camera is not None:
        ep["depth"] = np.asarray(out["depth"], np.float16)
        ep["frame"] = np.asarray(out["frame"], np.uint8)
    return ep


def test_constant_policy_bytes_unchanged(tmp_path) -> None:
    definition = params()["scenario"]
    arm, dirs = scenario_arm(definition)
    for split, steps, render in (("train", 60, False), ("val", 10, True)):
        new = simulate(params(steps=steps), "bar1_cw", split, seed=5, render=render)
        cam = Camera(arm, 16) if render else None
        old = [
            old_run_episode(
                arm, cam, dirs, steps, [SPEED], derive_seed(5, "simulate", "bar1_cw", split, e)
            )
            for e in range(len(new["states"]))
        ]
        if cam is not None:
            cam.close()
        scalars = {"scenario", "seed", "rate_hz", "camera_near", "camera_far"}
        assert set(new) == set(old[0]) | scalars
        for key in old[0]:
            assert np.stack([ep[key] for ep in old]).tobytes() == new[key].tobytes(), key
    # the key left out and `policy: constant` write the same file
    files = []
    for i, p in enumerate((params(steps=10), params(steps=10, policy="constant"))):
        out = tmp_path / f"{i}.npz"
        argv = ["simulate", "--params", json.dumps(p), "--seed", "0", "--scenario", "bar1_cw"]
        assert cli.main([*argv, "--split", "val", "--out", str(out)]) == 0
        files.append(out.read_bytes())
    assert files[0] == files[1]


def test_varied_episodes_contain_each_kind_and_record_them() -> None:
    out = simulate(
        params(steps=200, policy="varied", maneuvers=MANEUVERS), "bar1_cw", "train", 0, False
    )
    codes, phase = out["maneuver"], out["task_phase"]
    assert codes.shape == phase.shape == (2, 200) and codes.dtype == np.int8
    assert phase.dtype == np.float32 and np.all(phase[:, 0] == 0)
    for e in range(2):
        assert set(np.unique(codes[e])) == set(CODES.values()), e
    # the clock: +1 after a task step, -1 after a reverse step, still during hold and retract
    step = {0: 1.0, 1: 0.0, 2: 0.0, 3: -1.0}
    expect = np.vectorize(step.get)(codes[:, :-1])
    np.testing.assert_array_equal(np.diff(phase, axis=1), expect)
    # a varied episode has the bars of the constant one: same seed, same bar speeds
    const = simulate(params(steps=200), "bar1_cw", "train", 0, False)
    assert const["bar_speed"].tobytes() == out["bar_speed"].tobytes()
    assert not np.array_equal(const["actions"], out["actions"])


def test_actions_within_the_policy_scale_and_never_clipped() -> None:
    rng = np.random.default_rng(1)
    actions, codes, _ = varied_plan(rng, 400, SPEC)
    assert STEP_LIMIT == pytest.approx(np.abs(policy_actions(PERIOD)).max())
    assert np.abs(actions).max() <= STEP_LIMIT + 1e-12
    own = np.isin(codes, [CODES["hold"], CODES["retract"]])
    assert np.abs(actions[own]).max() <= MAX_STEP + 1e-12
    arm = Arm()
    arm.reset()
    for a in actions:  # the targets stay inside the range Arm.step clips to
        arm.step(a)
        np.testing.assert_allclose(arm.applied, a, atol=1e-12)


def test_retract_stays_in_limits_clear_of_the_bars_and_ends_on_the_task() -> None:
    for phase in range(PERIOD):
        steps = list(maneuver_steps(Maneuver("retract", 4), float(phase)))
        targets = np.array([s.target for s in steps])
        assert np.all(targets >= TARGET_LOW) and np.all(targets <= TARGET_HIGH)
        assert np.abs(np.array([s.action for s in steps])).max() <= MAX_STEP + 1e-12
        held = [np.allclose(s.target, RETRACT_POSE) and not s.action.any() for s in steps]
        assert sum(held) == 4  # arrived, then held 4 steps
        np.testing.assert_allclose(targets[-1], task_target(phase), atol=1e-12)
        assert all(s.phase == phase for s in steps)
        # and the task carries on from there with its own step
        nxt = next(maneuver_steps(Maneuver("task", 1), steps[-1].phase, steps[-1].target))
        np.testing.assert_allclose(nxt.action, policy_actions(phase + 1)[phase], atol=1e-12)
    # the pose: clear of every rod and post, at any bar angle, in every scenario of config.yaml
    fromto = np.zeros(6)
    for name, definition in defaults()["scenarios"].items():
        arm, _ = scenario_arm(definition)
        m, d = arm.model, arm.data
        arm_g = np.flatnonzero(m.geom_contype == 1)
        bar_g = [g for g in np.flatnonzero(m.geom_conaffinity == 1) if g not in arm_g]
        grid = np.meshgrid(*[np.linspace(-np.pi, np.pi, 16, endpoint=False)] * len(arm.bars))
        best = np.inf
        for angles in np.stack([g.ravel() for g in grid], axis=1):
            arm.reset(qpos=RETRACT_POSE, bar_angles=angles)
            for g in arm_g:
                for b in bar_g:
                    best = min(best, mujoco.mj_geomDistance(m, d, g, b, 1.0, fromto))
        assert best > 0.3, name


def test_a_maneuver_that_leaves_the_limits_or_the_task_raises_naming_it() -> None:
    beyond = RETRACT_POSE.copy()
    beyond[3] = TARGET_LOW[3] - 0.05
    with pytest.raises(InputError, match="maneuver 'retract'.*e1"):
        next(maneuver_steps(Maneuver("retract", 2), 0.0, pose=beyond))
    off_task = task_target(3.0) + np.array([0.3, 0, 0, 0, 0, 0, 0])
    with pytest.raises(InputError, match="maneuver 'reverse'.*s0"):
        list(plan_targets([Maneuver("reverse", 3)], 3.0, off_task))
    # a retract from there is fine: its legs bring the arm back onto the task
    steps = list(plan_targets([Maneuver("retract", 1), Maneuver("reverse", 3)], 3.0, off_task))
    np.testing.assert_allclose(steps[-1].target, task_target(0.0), atol=1e-12)


def test_same_seed_same_bytes(tmp_path) -> None:
    def run(seed: int, name: str) -> bytes:
        out = tmp_path / name
        p = json.dumps(params(steps=40, policy="varied", maneuvers={**MANEUVERS, "rate": 0.2}))
        argv = ["simulate", "--params", p, "--seed", str(seed), "--scenario", "bar1_cw"]
        assert cli.main([*argv, "--split", "val", "--out", str(out)]) == 0
        return out.read_bytes()

    a, b, c = run(0, "a.npz"), run(0, "b.npz"), run(1, "c.npz")
    assert a == b and a != c


@pytest.mark.parametrize(
    ("change", "key"),
    [
        ({"maneuvers": None}, "'simulate.maneuvers': missing"),
        ({"policy": "sometimes"}, "simulate.policy"),
        ({"maneuvers": {**MANEUVERS, "kinds": ["hold", "jump"]}}, "simulate.maneuvers.kinds.1"),
        ({"maneuvers": {**MANEUVERS, "rate": 1.5}}, "simulate.maneuvers.rate"),
        ({"maneuvers": {**MANEUVERS, "duration": [8, 2]}}, "simulate.maneuvers.duration"),
        ({"maneuvers": {**MANEUVERS, "duration": [0, 2]}}, "simulate.maneuvers.duration.0"),
        ({"maneuvers": {**MANEUVERS, "rte": 0.1}}, "simulate.maneuvers.rte"),
    ],
)
def test_bad_config_key_exit_2_one_line(tmp_path, capsys, change, key) -> None:
    p = {**params(), "policy": "varied", "maneuvers": MANEUVERS, **change}
    p = {k: v for k, v in p.items() if v is not None}
    out = tmp_path / "x.npz"
    argv = ["simulate", "--params", json.dumps(p), "--seed", "0", "--scenario", "bar1_cw"]
    assert cli.main([*argv, "--split", "test", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and key in err[0], err
    assert not out.exists()


def test_step_by_step_agrees_with_the_whole_episode() -> None:
    """A controller's use: draw, then next() one step at a time, as varied_plan does it."""
    actions, codes, phases = varied_plan(np.random.default_rng(7), 300, SPEC)
    rng = np.random.default_rng(7)
    phase, target, running, t = 0.0, HOME.copy(), None, 0
    segments: list[tuple[int, Maneuver]] = []
    while t < 300:
        step = next(running, None) if running is not None else None
        if step is None:
            m = draw(rng, SPEC) or Maneuver("task", 1)
            if m.kind != "task":
                segments.append((t, m))
            running = maneuver_steps(m, phase, target)
            continue
        assert phases[t] == phase and codes[t] == CODES[m.kind], t
        np.testing.assert_array_equal(step.action, actions[t])
        phase, target, t = step.phase, step.target, t + 1
    assert len(segments) >= 6
    # and each maneuver as a whole plan from where it started gives the episode's targets
    targets = HOME + np.cumsum(actions, axis=0)
    for start, m in segments:
        plan = list(plan_targets([m], float(phases[start])))
        end = min(start + len(plan), 300)
        got = np.array([s.target for s in plan])[: end - start]
        np.testing.assert_allclose(got, targets[start:end], atol=1e-9)
