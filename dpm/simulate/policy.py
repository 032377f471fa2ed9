"""The arm's fixed periodic policy (§4.1: "the robot is performing the constant policy").

Joint targets follow HOME + A sin(2 pi t / P + phi) - A sin(phi): the shoulder swings the arm
sideways while shoulder and elbow raise and lower the hand out of phase, so the hand draws a
loop that passes through the bars' sweep heights. The action is the change of the targets per
control step; with P = 25 steps the largest is 0.1 rad, the babbling's scale (mu = 0.1), so the
policy's states and actions lie inside the babbling distribution (babble.py babbles around HOME).
"""

from __future__ import annotations

import numpy as np

from dpm.robot import Arm

PERIOD = 25  # control steps (5 s)
AMPLITUDE = np.array([0.4, 0.25, 0.0, 0.3, 0.0, 0.0, 0.0])
PHASE = np.array([0.0, 0.0, 0.0, 1.5, 0.0, 0.0, 0.0])


def policy_offsets(t: np.ndarray | int) -> np.ndarray:
    """Target offsets from HOME at control step(s) t; zero at t = 0."""
    tt = np.asarray(t, float)[..., None]
    return AMPLITUDE * (np.sin(2 * np.pi * tt / PERIOD + PHASE) - np.sin(PHASE))


def policy_actions(steps: int) -> np.ndarray:
    """a_0 .. a_{steps-1}, [steps, 7]: the same in every episode and scenario."""
    off = policy_offsets(np.arange(steps + 1))
    return np.diff(off, axis=0)


def nominal_rollout(steps: int) -> tuple[np.ndarray, np.ndarray]:
    """The policy on the obstacle-free arm: states [steps + 1, 28], actions [steps, 7]."""
    arm = Arm()
    actions = policy_actions(steps)
    states = [arm.reset()]
    for a in actions:
        states.append(arm.step(a))
    return np.asarray(states), actions
