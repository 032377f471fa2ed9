"""The closed loop's candidate plans and the arm's progress on its task.

The task is the periodic policy run by its clock (dpm/simulate/maneuvers.py). Each control step
a controller chooses among candidate plans that start where the arm is now (its task clock and
joint targets):

- task:    carry on; off the task's loop (after a hold or mid-retract) the plan first moves back
           to the task's targets at the clock where it stopped (a straight leg), then runs on;
- hold:    the targets stay where they are;
- retract: a leg to the retract pose (the hand above both bars' sweeps), held, and back;
- reverse: the loop backwards (only on the loop: from a hold or a retract it is not offered).

A plan's actions a_t, a_t+1, ... are what the plan-conditioned PAM reads (`pam.plan_steps`);
the executed step is always a plan's first (receding horizon: the next step chooses again).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dpm.simulate.maneuvers import (
    CODES,
    RETRACT_POSE,
    Maneuver,
    Step,
    maneuver_steps,
    task_target,
)

KINDS: tuple[str, ...] = ("task", "hold", "reverse", "retract")  # ties go to the earlier one
ON_TASK_TOL = 1e-9  # rad: targets this close to the task's are on its loop


@dataclass(frozen=True)
class Plan:
    """A candidate: its kind, its steps (targets, task clock, actions) from now on, and how many
    of them a controller that takes it commits to: a maneuver's own part (a retract's way up to
    the pose; then the next choice holds it there, retracts on, or takes the task plan's leg
    back once carrying on is safe)."""

    kind: str
    steps: tuple[Step, ...]
    commit: int = 1

    def actions(self, m: int) -> np.ndarray:
        """The plan's first m actions [m, 7]; past its end the arm holds (zero actions)."""
        out = np.zeros((m, 7))
        for i, step in enumerate(self.steps[:m]):
            out[i] = step.action
        return out


@dataclass
class Progress:
    """Where the arm is on its task: the clock (control steps of the task done, net of
    reversing) and the joint targets, advanced by the steps it executes."""

    phase: float = 0.0
    target: np.ndarray = field(default_factory=lambda: task_target(0.0))

    @property
    def on_task(self) -> bool:
        return bool(np.max(np.abs(self.target - task_target(self.phase))) <= ON_TASK_TOL)

    def advance(self, step: Step) -> None:
        self.phase, self.target = step.phase, step.target


def plan(kind: str, duration: int, at: Progress, length: int) -> Plan | None:
    """The candidate `kind` from `at`, at least `length` steps long where the kind allows (task:
    the return leg, then the loop); None where the kind is not offered (reverse off the loop)."""
    if kind == "reverse" and not at.on_task:
        return None
    if kind == "task":
        # a retract of zero steps held at the current targets is exactly the leg back
        back = maneuver_steps(Maneuver("retract", 0), at.phase, at.target, pose=at.target)
        steps = list(back)
        phase = steps[-1].phase if steps else at.phase
        steps += list(maneuver_steps(Maneuver("task", max(length - len(steps), 1)), phase))
        return Plan(kind, tuple(steps))
    steps = tuple(maneuver_steps(Maneuver(kind, duration), at.phase, at.target))
    commit = len(steps)
    if kind == "retract":  # its way up to the pose (then the next choice: stay, or go back)
        at_pose = [i for i, s in enumerate(steps) if np.allclose(s.target, RETRACT_POSE)]
        commit = at_pose[0] + 1 if at_pose else len(steps)
    return Plan(kind, steps, commit)


def candidates(durations: dict[str, int], at: Progress, length: int) -> list[Plan]:
    """Every candidate offered at `at`, the task first: `durations` maps the maneuver kinds
    to their durations (avoid.candidates)."""
    out = [plan("task", 0, at, length)]
    out += [plan(kind, durations[kind], at, length) for kind in KINDS[1:] if kind in durations]
    return [p for p in out if p is not None and p.steps]


def code(kind: str) -> int:
    """The episode file's `maneuver` code of a plan's kind (maneuvers.CODES; 0 = the task)."""
    return CODES[kind]
