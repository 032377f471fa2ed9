"""Maneuvers that interrupt the periodic task: `simulate.policy: varied`, and the moves a
closed-loop controller (`dpm avoid`, thesis ch. 5: the robot acts on its anticipation) plans.

The task is the periodic policy (policy.py) run by its clock `phase` (control steps): its joint
targets are HOME + policy_offsets(phase), one step of the task advances the clock by 1. A
maneuver replaces the task for a while:

- hold:    the targets stay where they are (the task's clock stops) for `duration` steps;
- retract: the targets move in a straight line to RETRACT_POSE (the hand raised above both bars'
           sweeps), stay there `duration` steps, and move back to the task's targets at the
           clock where it stopped; the legs take as many steps as MAX_STEP needs;
- reverse: the task loop runs backwards, the clock going down by 1 per step, `duration` steps.

A hold or retract step changes every joint target by at most MAX_STEP (0.1 rad), the babbling's
scale (babble.mu); a reverse step is a task step backwards, at most STEP_LIMIT (0.1003 rad, the
policy's largest, on s0). So the robot's own motion stays inside what the DDM learnt from
babbling and is not labelled a perturbation.

`maneuver_steps` runs one maneuver step by step (a generator: a controller can take a step,
look, and drop the rest); `varied_steps` strings random maneuvers together, without end, and
`varied_plan` takes a whole episode of them. Targets are checked against the arm's joint limits
less its margin (the range Arm.step clips to), so a planned maneuver is never silently clipped.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dpm.errors import InputError
from dpm.robot import HOME, JOINT_NAMES, TARGET_HIGH, TARGET_LOW
from dpm.simulate.policy import AMPLITUDE, PERIOD, policy_offsets

# The episode file's `maneuver` codes; 0 is the task itself.
CODES: dict[str, int] = {"task": 0, "hold": 1, "retract": 2, "reverse": 3}
KINDS: tuple[str, ...] = ("hold", "retract", "reverse")
MAX_STEP = 0.1  # rad per joint per control step: the legs of a retract
STEP_LIMIT = float(2 * AMPLITUDE.max() * np.sin(np.pi / PERIOD))  # the policy's largest step
# Shoulder (s1) and elbow (e1) up, wrist (w1) back: the hand at 1.78 m, above both bars' rods
# (1.2 and 1.0 m); at least 0.41 m from every rod and post at any bar angle in every scenario of
# config.yaml (tests/test_maneuvers.py). Inside the babbling box HOME +- 0.7 (babble.range).
RETRACT_OFFSET = np.array([0.0, -0.5, 0.0, -0.5, 0.0, -0.4, 0.0])
RETRACT_POSE = HOME + RETRACT_OFFSET


@dataclass(frozen=True)
class Maneuver:
    """One maneuver: its kind ("task" too: a plan can say "carry on") and its duration in
    control steps (retract: the steps held at the pose, its two legs come on top)."""

    kind: str
    duration: int


@dataclass(frozen=True)
class Step:
    """One control step of a maneuver: the task clock and the joint targets after it, and the
    action a_t that gets there (the change of targets; computed on the offsets from HOME, so a
    task step's action is the policy's, up to rounding)."""

    phase: float
    target: np.ndarray
    action: np.ndarray


@dataclass(frozen=True)
class ManeuverSpec:
    """`simulate.maneuvers`: the kinds drawn from, the probability a task step starts one, and
    the range of durations (steps, both ends included)."""

    kinds: tuple[str, ...]
    rate: float
    duration: tuple[int, int]


def task_offset(phase: float) -> np.ndarray:
    """The task's target offsets from HOME at clock `phase`."""
    return policy_offsets(np.array([phase]))[0]


def task_target(phase: float) -> np.ndarray:
    """The task's joint targets at clock `phase` (rad)."""
    return HOME + task_offset(phase)


def check_path(
    kind: str, offsets: np.ndarray, start: np.ndarray, limit: float = STEP_LIMIT
) -> None:
    """InputError naming the maneuver when a target of its path (offsets from HOME, [n, 7])
    leaves the joint limits less their margin, or a step from `start` on is above `limit`
    (STEP_LIMIT; a closed-loop catch-up's r x STEP_LIMIT, dpm/avoid/plans.py)."""
    targets = HOME + offsets
    out = (targets < TARGET_LOW - 1e-12) | (targets > TARGET_HIGH + 1e-12)
    if out.any():
        t, j = (int(i[0]) for i in np.nonzero(out))
        raise InputError(
            f"maneuver '{kind}': step {t + 1}'s target of joint {JOINT_NAMES[j]}, "
            f"{targets[t, j]:.4f} rad, leaves the arm's range [{TARGET_LOW[j]:.4f}, "
            f"{TARGET_HIGH[j]:.4f}] (dpm/robot's limits less their margin)"
        )
    steps = np.abs(np.diff(np.vstack([start, offsets]), axis=0))
    if steps.size and steps.max() > limit + 1e-9:
        t, j = np.unravel_index(int(np.argmax(steps)), steps.shape)
        raise InputError(
            f"maneuver '{kind}': step {t + 1} moves joint {JOINT_NAMES[j]} by "
            f"{steps[t, j]:.4f} rad, more than {limit:.4f} (does it start off the task?)"
        )


def _leg(start: np.ndarray, end: np.ndarray) -> list[np.ndarray]:
    """Offsets of a straight move start -> end, end included, at most MAX_STEP a joint a step."""
    n = math.ceil(float(np.max(np.abs(end - start))) / MAX_STEP - 1e-9)
    return [start + (end - start) * (k / n) for k in range(1, n)] + [end] if n > 0 else []


def maneuver_steps(
    maneuver: Maneuver,
    phase: float,
    target: np.ndarray | None = None,
    pose: np.ndarray = RETRACT_POSE,
) -> Iterator[Step]:
    """Run `maneuver` from task clock `phase`, step by step; `target`: the joint targets now
    (default: the task's at `phase`, where a maneuver starts from the task; task and reverse
    steps follow the loop, so they need targets on it); `pose`: a retract's joint targets.
    The whole path is checked (check_path) before its first step is yielded."""
    kind, n = maneuver.kind, maneuver.duration
    if kind not in CODES:
        raise InputError(f"maneuver '{kind}': not one of {', '.join(CODES)}")
    offset = task_offset(phase) if target is None else np.asarray(target, float) - HOME
    phases: list[float] = []
    offsets: list[np.ndarray] = []
    if kind in ("task", "reverse"):
        for _ in range(n):
            phase += 1.0 if kind == "task" else -1.0
            phases.append(phase)
            offsets.append(task_offset(phase))
    else:
        offsets = [offset] * n
        if kind == "retract":  # out, held at the pose, back to where the task stopped
            held = np.asarray(pose, float) - HOME
            out = _leg(offset, held) + [held] * n
            offsets = out + _leg(out[-1] if out else offset, task_offset(phase))
        phases = [phase] * len(offsets)
    check_path(kind, np.reshape(offsets, (-1, 7)), offset)
    for phase_next, nxt in zip(phases, offsets, strict=True):
        yield Step(phase_next, HOME + nxt, nxt - offset)
        offset = nxt


def spec_from_params(params: Mapping[str, Any]) -> ManeuverSpec:
    """`simulate.maneuvers` (schema-checked) with the one rule the schema cannot say."""
    m = params["maneuvers"]
    lo, hi = m["duration"]
    if lo > hi:
        raise InputError(
            f"config key 'simulate.maneuvers.duration': [{lo}, {hi}] is not a range (lo <= hi)"
        )
    return ManeuverSpec(tuple(m["kinds"]), float(m["rate"]), (int(lo), int(hi)))


def draw(rng: np.random.Generator, spec: ManeuverSpec) -> Maneuver | None:
    """At a task step: the maneuver that starts now, or None (the task goes on)."""
    if rng.random() >= spec.rate:
        return None
    kind = spec.kinds[int(rng.integers(len(spec.kinds)))]
    return Maneuver(kind, int(rng.integers(spec.duration[0], spec.duration[1] + 1)))


def varied_steps(rng: np.random.Generator, spec: ManeuverSpec) -> Iterator[tuple[Step, int]]:
    """The task with random maneuvers, step by step from clock 0 and the task's targets there:
    each step and the code of what produces it (maneuvers.CODES), without end.

    At each task step `draw` decides whether a maneuver starts; it then runs to its end and the
    task resumes at the clock it left."""
    phase, target = 0.0, task_target(0.0)
    running: Iterator[Step] | None = None
    code = 0
    while True:
        step = next(running, None) if running is not None else None
        if step is None:
            m = draw(rng, spec) or Maneuver("task", 1)
            code = CODES[m.kind]
            running = maneuver_steps(m, phase, target)
            step = next(running, None)
            if step is None:  # a 0-step maneuver (a retract already at the pose, held 0 steps)
                m, code = Maneuver("task", 1), 0
                running = maneuver_steps(m, phase, target)
                step = next(running)
        yield step, code
        phase, target = step.phase, step.target


def varied_plan(
    rng: np.random.Generator, steps: int, spec: ManeuverSpec
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One episode of `varied_steps`: actions [steps, 7] (a_t), `maneuver` [steps] int8 (the
    code of what produces a_t) and `task_phase` [steps] (the clock at s_t). The plan needs no
    physics: the targets are what the actions change (Arm.step), so it is known before the
    episode runs."""
    actions = np.empty((steps, 7))
    codes = np.zeros(steps, np.int8)
    phases = np.empty(steps)
    phase = 0.0
    for t, (step, code) in zip(range(steps), varied_steps(rng, spec), strict=False):
        phases[t] = phase
        actions[t], codes[t] = step.action, code
        phase = step.phase
    return actions, codes, phases


def plan_targets(
    plan: Sequence[Maneuver], phase: float, target: np.ndarray | None = None
) -> Iterator[Step]:
    """A controller's candidate plan (maneuvers one after the other) as its steps."""
    for m in plan:
        for step in maneuver_steps(m, phase, target):
            phase, target = step.phase, step.target
            yield step
