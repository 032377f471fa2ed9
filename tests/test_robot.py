"""The arm model: real MuJoCo, Baxter's kinematics, limits, state layout."""

from __future__ import annotations

import numpy as np
import pytest

from dpm.config import defaults
from dpm.robot import (
    CONTROL_DT,
    HOME,
    JOINT_LIMITS,
    JOINT_NAMES,
    PHYSICS_DT,
    SUBSTEPS,
    Arm,
    build_mjcf,
)
from dpm.simulate.scene import CAMERA, scenario_arm


def test_mjcf_compiles_with_and_without_bars() -> None:
    import mujoco  # after dpm, which selects headless EGL before mujoco loads

    two_bars = scenario_arm(defaults()["scenarios"]["bar2_cw_cw"])[0].bars
    for bars in ((), two_bars[:1], two_bars):
        model = mujoco.MjModel.from_xml_string(build_mjcf(bars, CAMERA))
        assert model.nu == 7 + len(bars)
        assert model.opt.timestep == pytest.approx(PHYSICS_DT)
    arm = Arm()
    assert [arm.model.joint(j).name for j in JOINT_NAMES] == list(JOINT_NAMES)
    np.testing.assert_allclose(arm.model.jnt_range[:7], JOINT_LIMITS)
    assert CONTROL_DT == pytest.approx(SUBSTEPS * PHYSICS_DT) and SUBSTEPS == 100


def test_link_lengths_are_baxters() -> None:
    arm = Arm()
    arm.reset()
    pos = {n: arm.data.xpos[arm.body_id(n)] for n in ("lower_shoulder", "lower_elbow")}
    pos["lower_forearm"] = arm.data.xpos[arm.body_id("lower_forearm")]
    pos["hand"] = arm.data.xpos[arm.body_id("hand")]
    dist = lambda a, b: float(np.linalg.norm(pos[a] - pos[b]))  # noqa: E731
    assert dist("lower_shoulder", "lower_elbow") == pytest.approx(0.37, abs=0.01)  # upper arm
    assert dist("lower_elbow", "lower_forearm") == pytest.approx(0.37, abs=0.01)  # forearm
    assert dist("lower_forearm", "hand") == pytest.approx(0.23, abs=0.01)  # wrist to hand


def test_state_and_action_dimensions_and_unit_quaternion() -> None:
    arm = Arm()
    s = arm.reset()
    assert s.shape == (28,)
    np.testing.assert_allclose(s[:7], HOME)
    np.testing.assert_allclose(s[24:], [1, 0, 0, 0], atol=1e-9)  # tool frame = identity at HOME
    rng = np.random.default_rng(0)
    for _ in range(10):
        s = arm.step(rng.normal(0, 0.1, 7))
        assert s.shape == (28,)
        assert np.linalg.norm(s[24:]) == pytest.approx(1.0, abs=1e-9)
        assert s[24] >= 0
    with pytest.raises(ValueError):
        arm.step(np.zeros(6))


def test_joints_stay_within_limits_under_large_actions() -> None:
    arm = Arm()
    arm.reset()
    rng = np.random.default_rng(1)
    lo, hi = JOINT_LIMITS[:, 0], JOINT_LIMITS[:, 1]
    for t in range(60):  # 0.4 rad a step (4x babbling's mu), driven into both end stops
        a = np.sign(rng.normal(size=7)) if t % 20 < 10 else np.ones(7) * (1 if t < 30 else -1)
        s = arm.step(0.4 * a)
        assert np.all(s[:7] >= lo) and np.all(s[:7] <= hi)


def test_servos_track_the_targets() -> None:
    arm = Arm()
    arm.reset()
    a = np.array([0.1, -0.1, 0.05, 0.1, -0.05, 0.1, 0.05])
    s = arm.step(a)
    moved = s[:7] - HOME
    assert np.all(np.sign(moved) == np.sign(a))
    assert np.all(np.abs(moved) > 0.15 * np.abs(a))  # it follows the ramp (with lag) ...
    for _ in range(5):
        s = arm.step(np.zeros(7))
    np.testing.assert_allclose(s[:7], HOME + a, atol=5e-3)  # ... and settles on the target
    np.testing.assert_allclose(s[7:14], 0, atol=0.05)


def test_a_push_moves_the_arm_and_the_servos_resist() -> None:
    free, pushed = Arm(), Arm()
    free.reset(), pushed.reset()
    hand = pushed.body_id("hand")
    pushed.data.xfrc_applied[hand, :3] = [0, 60.0, 0]  # 60 N sideways on the hand
    s_free, s_push = free.step(np.zeros(7)), pushed.step(np.zeros(7))
    assert np.linalg.norm(s_push[7:14] - s_free[7:14]) > 0.05
    assert np.linalg.norm(s_push[:7] - s_free[:7]) > 0.01
    pushed.data.xfrc_applied[hand] = 0
    for _ in range(5):
        s_push = pushed.step(np.zeros(7))
    np.testing.assert_allclose(s_push[:7], HOME, atol=5e-3)  # back on target once released
