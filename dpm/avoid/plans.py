"""The closed loop's candidate plans, their task cost, and the arm's progress on its task.

The task is the periodic policy run by its clock (dpm/simulate/maneuvers.py). Each control step
a controller chooses among candidate plans that start where the arm is now (its task clock and
joint targets):

- task:    carry on; off the task's loop (after a hold or mid-retract) the plan first moves back
           to the task's targets at the clock where it stopped (a straight leg), then runs on;
- hold:    the targets stay where they are;
- retract: a leg to the retract pose (the hand above both bars' sweeps), held, and back;
- reverse: the loop backwards (only on the loop: from a hold or a retract it is not offered);

and the cheap escapes of safe human-robot interaction (trajectory scaling, as speed and
separation monitoring in ISO/TS 15066 slows or stops a robot's path and resumes it):

- wait d:       hold d steps, then carry on: one plan (its risk is scored with the task resumed);
- scale r x d:  the task's clock at rate r for d steps (0 <= r < 1: slowed, r = 0 paused), then
                at rate 1; r > 1 (at most 2) is a catch-up, offered only while the arm is behind
                its schedule (the clock behind the control steps done) and never past it;
- lift f x d:   a retract a fraction f of the way to the retract pose, held d steps, and back.

**Task cost**, known before a plan is taken (Plan.cost): the task's progress the plan loses, in
control steps of the periodic policy: its steps minus the clock's advance over them, plus the
leg back to the loop where the plan ends off it (a step of the task advances the clock by 1 and
costs 0; a hold step costs 1; a reverse step 2; a step at rate r, 1 - r; a catch-up step gains
r - 1). Taken whole and followed by the task, a plan leaves the episode's clock exactly `cost`
behind the task's (tests/test_avoid_escapes.py); as a share of the episode it is cost / steps,
the measure dpm/avoid/report.py's task cost pools.

A plan's actions a_t, a_t+1, ... are what the plan-conditioned PAM reads (`pam.plan_steps`);
the executed step is always a plan's first (receding horizon: the next step chooses again).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dpm.errors import InputError
from dpm.simulate.maneuvers import (
    CODES,
    MAX_STEP,
    RETRACT_POSE,
    STEP_LIMIT,
    Maneuver,
    Step,
    check_path,
    maneuver_steps,
    task_offset,
    task_target,
)

# the kinds, in the order the config offers them (ties go to the earlier one)
KINDS: tuple[str, ...] = ("task", "hold", "reverse", "retract", "wait", "scale", "lift")
ON_TASK_TOL = 1e-9  # rad: targets this close to the task's are on its loop
MAX_RATE = 2.0  # the fastest catch-up: twice the task's speed
# The episode file's `maneuver` codes: simulate's (0 task, 1 hold, 2 retract, 3 reverse; varied
# episodes draw only those) and the cheap escapes'
ESCAPE_CODES: dict[str, int] = {**CODES, "wait": 4, "scale": 5, "lift": 6}


@dataclass(frozen=True)
class Plan:
    """A candidate: its kind, its steps (targets, task clock, actions) from now on, and how many
    of them a controller that takes it commits to: a maneuver's own part (a retract's way up to
    the pose; then the next choice holds it there, retracts on, or takes the task plan's leg
    back once carrying on is safe); `name` (the offer it comes from: avoid.candidates) and
    `cost` (the task steps it loses, computed ahead: the module docstring)."""

    kind: str
    steps: tuple[Step, ...]
    commit: int = 1
    name: str = ""
    cost: float = 0.0

    def actions(self, m: int) -> np.ndarray:
        """The plan's first m actions [m, 7]; past its end the arm holds (zero actions)."""
        out = np.zeros((m, 7))
        for i, step in enumerate(self.steps[:m]):
            out[i] = step.action
        return out


@dataclass
class Progress:
    """Where the arm is on its task: the clock (control steps of the task done, net of
    reversing), the joint targets, and the control steps done (`t`), advanced by the steps it
    executes; `lag`: how far the clock is behind the steps done."""

    phase: float = 0.0
    target: np.ndarray = field(default_factory=lambda: task_target(0.0))
    t: int = 0

    @property
    def on_task(self) -> bool:
        return bool(np.max(np.abs(self.target - task_target(self.phase))) <= ON_TASK_TOL)

    @property
    def lag(self) -> float:
        return float(self.t - self.phase)

    def advance(self, step: Step) -> None:
        self.phase, self.target, self.t = step.phase, step.target, self.t + 1


@dataclass(frozen=True)
class Offer:
    """One candidate of avoid.candidates: its kind, duration (steps) and value (scale: the
    clock's rate; lift: the fraction of the way to the retract pose)."""

    kind: str
    duration: int
    value: float = 1.0

    @property
    def name(self) -> str:
        if self.kind in ("task", "hold", "reverse", "retract"):
            return self.kind
        if self.kind == "wait":
            return f"wait{self.duration}"
        return f"{self.kind}{self.value:g}x{self.duration}"


def offers(spec: Mapping[str, Any] | Sequence[Offer]) -> list[Offer]:
    """avoid.candidates as its offers, in KINDS order (a list passes through); InputError
    naming the key for an unknown kind or a value out of range (the schema says the same)."""
    if not isinstance(spec, Mapping):
        return list(spec)
    out: list[Offer] = []
    for kind in spec:
        if kind not in KINDS[1:]:
            raise InputError(
                f"config key 'avoid.candidates.{kind}': not a candidate kind "
                f"({', '.join(KINDS[1:])})"
            )
    for kind in KINDS[1:]:
        if kind not in spec:
            continue
        value = spec[kind]
        key = f"config key 'avoid.candidates.{kind}'"
        if kind in ("hold", "retract", "reverse"):
            out.append(Offer(kind, _count(value, key, 1 if kind != "retract" else 0)))
        elif kind == "wait":
            out += [Offer(kind, _count(d, key, 1)) for d in _items(value, key)]
        else:
            for pair in _items(value, key):
                if not isinstance(pair, Sequence) or len(pair) != 2:
                    raise InputError(f"{key}: {pair!r} is not a pair [value, steps]")
                v = _number(pair[0], key)
                ok = (0.0 <= v < 1.0 or 1.0 < v <= MAX_RATE) if kind == "scale" else 0 < v <= 1
                if not ok:
                    want = f"[0, 1) or (1, {MAX_RATE:g}]" if kind == "scale" else "(0, 1]"
                    raise InputError(f"{key}: {v:g} is outside {want}")
                out.append(Offer(kind, _count(pair[1], key, 1 if kind == "scale" else 0), v))
    names = [o.name for o in out]
    if len(set(names)) != len(names):
        raise InputError("config key 'avoid.candidates': a candidate is offered twice")
    return out


def _items(value: Any, key: str) -> list:
    if not isinstance(value, Sequence) or isinstance(value, str) or not value:
        raise InputError(f"{key}: {value!r} is not a non-empty list")
    return list(value)


def _number(value: Any, key: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{key}: {value!r} is not a number")
    return float(value)


def _count(value: Any, key: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= 200:
        raise InputError(f"{key}: {value!r} is not a whole number of steps in [{low}, 200]")
    return int(value)


def catalogue(spec: Mapping[str, Any] | Sequence[Offer]) -> list[str]:
    """The names a run's risk columns and `chosen` index refer to: the task, then the offers."""
    return ["task", *(o.name for o in offers(spec))]


def leg_steps(target: np.ndarray, phase: float) -> int:
    """The steps of the straight leg from `target` back to the task's targets at `phase`."""
    gap = float(np.max(np.abs(np.asarray(target) - task_target(phase))))
    return 0 if gap <= ON_TASK_TOL else math.ceil(gap / MAX_STEP - 1e-9)


def task_cost(steps: Sequence[Step], at: Progress) -> float:
    """The task steps `steps` lose from `at` (the module docstring): their count minus the
    clock's advance, plus the leg back where they end off the loop."""
    if not steps:
        return float(leg_steps(at.target, at.phase))
    end = steps[-1]
    return len(steps) - (end.phase - at.phase) + leg_steps(end.target, end.phase)


def _scaled(at: Progress, rate: float, duration: int) -> list[Step]:
    """The task at clock rate `rate` for `duration` steps from `at` (on the loop); a catch-up
    (rate > 1) never takes the clock past the steps done."""
    phase, lag = at.phase, at.lag
    start = task_offset(phase)
    phases, offsets = [], []
    for _ in range(duration):
        inc = rate if rate <= 1.0 else min(rate, 1.0 + max(lag, 0.0))
        lag -= inc - 1.0
        phase += inc
        phases.append(phase)
        offsets.append(task_offset(phase))
    check_path("scale", np.reshape(offsets, (-1, 7)), start, max(rate, 1.0) * STEP_LIMIT)
    steps, offset = [], start
    for ph, nxt in zip(phases, offsets, strict=True):
        steps.append(Step(ph, task_target(ph), nxt - offset))
        offset = nxt
    return steps


def _task_on(at: Progress, steps: list[Step], length: int) -> list[Step]:
    """`steps`, then the task (the leg back, then the loop) until `length` steps."""
    here = Progress(steps[-1].phase, steps[-1].target, at.t + len(steps)) if steps else at
    back = maneuver_steps(Maneuver("retract", 0), here.phase, here.target, pose=here.target)
    out = steps + list(back)
    phase = out[-1].phase if out else at.phase
    return out + list(maneuver_steps(Maneuver("task", max(length - len(out), 1)), phase))


def plan(
    kind: str, duration: int, at: Progress, length: int, value: float = 1.0, name: str = ""
) -> Plan | None:
    """The candidate `kind` from `at`, at least `length` steps long where the kind allows (task,
    wait, scale: the task after their own part); None where the kind is not offered there
    (reverse, scale and lift off the loop; a catch-up on schedule)."""
    name = name or Offer(kind, duration, value).name
    if kind in ("reverse", "scale", "lift") and not at.on_task:
        return None
    if kind == "task":
        steps = _task_on(at, [], length)
        return Plan(kind, tuple(steps), 1, name, task_cost([], at))
    if kind == "wait":
        held = list(maneuver_steps(Maneuver("hold", duration), at.phase, at.target))
        return Plan(kind, tuple(_task_on(at, held, length)), duration, name, task_cost(held, at))
    if kind == "scale":
        if value > 1.0 and at.lag <= ON_TASK_TOL:
            return None
        own = _scaled(at, value, duration)
        return Plan(kind, tuple(_task_on(at, own, length)), duration, name, task_cost(own, at))
    pose = RETRACT_POSE
    if kind == "lift":
        pose = at.target + value * (RETRACT_POSE - at.target)
        kind_made = "retract"
    else:
        kind_made = kind
    steps = tuple(maneuver_steps(Maneuver(kind_made, duration), at.phase, at.target, pose=pose))
    commit = len(steps)
    if kind in ("retract", "lift"):  # its way up to the pose (then the next choice)
        at_pose = [i for i, s in enumerate(steps) if np.allclose(s.target, pose)]
        commit = at_pose[0] + 1 if at_pose else len(steps)
    return Plan(kind, steps, commit, name, task_cost(steps, at))


def candidates(spec: Mapping[str, Any] | Sequence[Offer], at: Progress, length: int) -> list[Plan]:
    """Every candidate offered at `at`, the task first, then the offers of `spec`
    (avoid.candidates: kind -> duration, or lists for wait / scale / lift) in KINDS order."""
    out = [plan("task", 0, at, length)]
    out += [plan(o.kind, o.duration, at, length, o.value, o.name) for o in offers(spec)]
    return [p for p in out if p is not None and p.steps]


def code(kind: str) -> int:
    """The episode file's `maneuver` code of a plan's kind (ESCAPE_CODES; 0 = the task)."""
    return ESCAPE_CODES[kind]
