"""One closed-loop episode: the arm renders, its controller chooses a plan, MuJoCo steps.

The bars' motion is a function of the episode's seed alone, identical whatever the arm does:
their angular speed commands come from simulate's AR(1) process and start angles (the same
draws as `dpm simulate`), and their angle is prescribed at every physics step (the integral of
the command) instead of driven by their velocity servo, so that a contact slows no bar and two
controllers meet the same bars at the same times: every comparison is paired by episode.

Seeds: derive_seed(seed, "avoid", scenario, split, episode) for the bars; a controller's own
randomness (random: when to maneuver; reactive: the DDM's dropout masks) has its own stream.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import mujoco
import numpy as np

from dpm.avoid.plans import Offer, Plan, Progress, candidates, catalogue, code
from dpm.robot import PHYSICS_DT, SUBSTEPS, Arm
from dpm.simulate.episode import Camera, bar_speeds, start_angles
from dpm.simulate.scene import scenario_arm


@dataclass
class Observation:
    """What a controller sees at step t: s_t, (where it renders) the camera's frames, and
    where the arm is on its task."""

    t: int
    state: np.ndarray
    depth: np.ndarray | None
    frame: np.ndarray | None
    progress: Progress


@dataclass
class Decision:
    """The plan whose first step runs now; `keep`: run the rest of its committed part
    (Plan.commit) before choosing again; `risk`: the predicted risk of every option (NaN
    where not computed)."""

    plan: Plan
    keep: bool = False
    risk: np.ndarray | None = None


class Controller(Protocol):
    needs_frames: bool

    def reset(self, episode: int, world: World) -> None: ...

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision: ...

    def after(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None: ...


class Bars:
    """The bars' prescribed motion: angle and speed at every physics step of the episode."""

    def __init__(self, omega: np.ndarray, start: np.ndarray) -> None:
        self.omega = omega  # [T, n_bars] rad/s, the command of each control step
        # angle before physics step k of control step t: start + dt * (sum of earlier commands)
        per_step = np.repeat(omega, SUBSTEPS, axis=0) * PHYSICS_DT
        self.angle = start + np.vstack([np.zeros_like(start), np.cumsum(per_step, axis=0)])

    def place(self, arm: Arm, t: int, k: int) -> None:
        """Put the bars where they are before physics step k of control step t (their servo
        commanded to the speed they have, so it pushes nothing)."""
        i = min(t * SUBSTEPS + k, len(self.angle) - 1)
        t = min(t, len(self.omega) - 1)
        q, v, act = _bar_addresses(arm)
        arm.data.qpos[q] = self.angle[i]
        arm.data.qvel[v] = self.omega[t]
        arm.data.ctrl[act] = self.omega[t]

    def settle(self, arm: Arm, t: int) -> None:
        """After control step t - 1: the bars where control step t starts, positions updated."""
        self.place(arm, t, 0)
        mujoco.mj_forward(arm.model, arm.data)


def _bar_addresses(arm: Arm) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bars' qpos, qvel and ctrl indices in the arm's MuJoCo model (cached on the arm)."""
    cached = getattr(arm, "_avoid_bars", None)
    if cached is None:
        names = [f"bar{b + 1}" for b in range(len(arm.bars))]
        cached = (
            np.array([arm.model.joint(n).qposadr[0] for n in names], int),
            np.array([arm.model.joint(n).dofadr[0] for n in names], int),
            np.array([arm.model.actuator(n).id for n in names], int),
        )
        arm._avoid_bars = cached  # type: ignore[attr-defined]
    return cached


class World:
    """The scene of one scenario: the arm, its camera, a twin arm for what-if rollouts, and the
    current episode's bars."""

    def __init__(self, definition: Mapping[str, Any], resolution: int | None) -> None:
        self.arm, self.dirs = scenario_arm(definition)
        self.twin, _ = scenario_arm(definition)  # the oracle's rollouts run here
        self.camera = Camera(self.arm, resolution) if resolution else None
        self.bars: Bars | None = None
        self.t = 0
        self._pool: list[Any] = []  # the twin's MuJoCo copies of rollout_contacts

    def start(self, steps: int, speeds: list[dict], seed: int) -> np.ndarray:
        """Reset for an episode of `steps` with seed `seed`; returns s_0."""
        rng = np.random.default_rng(seed)
        omega = bar_speeds(rng, steps, self.dirs, speeds)
        angles = start_angles(self.arm, rng)
        self.bars = Bars(omega, angles)
        self.t = 0
        return self.arm.reset(bar_angles=angles, bar_speeds=omega[0])

    def step(self, action: np.ndarray) -> np.ndarray:
        assert self.bars is not None
        bars, t = self.bars, self.t
        self.arm.step(action, substep=lambda k: bars.place(self.arm, t, k))
        self.t += 1
        # the last physics step moved the bars by their (contact-touched) velocity: put them
        # where the prescription says, so the next frame and every controller see the same
        bars.settle(self.arm, self.t)
        return self.arm.state()

    def rollout(
        self, actions: np.ndarray, stop_at_contact: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What `actions` would do from the arm's current state (MuJoCo on a copy of it, in the
        twin arm; the bars as prescribed): the states after each step [n, 28], contact [n] and
        peak contact force [n]; `stop_at_contact`: end after the first step that touches."""
        assert self.bars is not None
        bars, twin = self.bars, self.twin
        mujoco.mj_copyData(twin.data, twin.model, self.arm.data)
        twin.target = self.arm.target.copy()
        states, contact, force = [], [], []
        for i, action in enumerate(actions):
            t = self.t + i
            twin.step(action, substep=lambda k, t=t: bars.place(twin, t, k))
            bars.settle(twin, t + 1)
            states.append(twin.state())
            contact.append(twin.contact)
            force.append(twin.contact_force)
            if stop_at_contact and twin.contact:
                break
        return np.asarray(states), np.asarray(contact, bool), np.asarray(force)

    def rollout_contact(self, actions: np.ndarray) -> bool:
        """Whether `actions` from the arm's current state would touch a bar (the perfect
        predictor)."""
        return bool(self.rollout(actions, stop_at_contact=True)[1].any())

    def rollout_contacts(self, plans: list[np.ndarray]) -> list[bool]:
        """rollout_contact of each action sequence [n, 7], the sequences that begin with the
        same actions sharing those steps' rollout (taken in byte order, so a shared prefix is
        simulated once; a MuJoCo copy of the twin after each step resumes it: the same steps
        as a fresh rollout, so the same answers, tests/test_avoid_escapes.py)."""
        assert self.bars is not None
        bars, twin = self.bars, self.twin
        out = [False] * len(plans)
        prev: np.ndarray | None = None
        touched_at = -1  # the step of the previous sequence's first contact (-1: none)
        snaps: list[tuple[Any, np.ndarray]] = []  # after step k: (MjData copy, targets)
        for i in sorted(range(len(plans)), key=lambda i: plans[i].tobytes()):
            actions = plans[i]
            k = 0
            if prev is not None:
                n = min(len(prev), len(actions))
                while k < n and np.array_equal(prev[k], actions[k]):
                    k += 1
            if 0 <= touched_at < k:  # the shared part already touches
                out[i] = True
                prev = actions
                continue
            k = min(k, len(snaps))
            del snaps[k:]
            if k == 0:
                mujoco.mj_copyData(twin.data, twin.model, self.arm.data)
                twin.target = self.arm.target.copy()
            else:
                mujoco.mj_copyData(twin.data, twin.model, snaps[k - 1][0])
                twin.target = snaps[k - 1][1].copy()
            touched_at = -1
            for j in range(k, len(actions)):
                t = self.t + j
                twin.step(actions[j], substep=lambda kk, t=t: bars.place(twin, t, kk))
                bars.settle(twin, t + 1)
                if twin.contact:
                    touched_at = j
                    break
                while len(self._pool) <= len(snaps):
                    self._pool.append(mujoco.MjData(twin.model))
                snap = self._pool[len(snaps)]
                mujoco.mj_copyData(snap, twin.model, twin.data)
                snaps.append((snap, twin.target.copy()))
            out[i] = touched_at >= 0
            prev = actions
        return out

    def close(self) -> None:
        if self.camera is not None:
            self.camera.close()


FIELDS = ("states", "actions", "contact", "contact_force", "maneuver", "task_phase")


def run(
    world: World,
    controller: Controller,
    episode: int,
    steps: int,
    speeds: list[dict],
    seed: int,
    durations: Mapping[str, Any] | list[Offer],
    length: int,
) -> tuple[dict[str, np.ndarray], list[float]]:
    """One closed-loop episode -> its arrays ([T, ...] each) and the decision latency of each
    step (s: rendering and deciding; not an artifact: timings differ run to run). `durations`:
    the candidates offered (avoid.candidates); `risk` [T, C] and `chosen` [T] refer to their
    catalogue (plans.catalogue: the task, then the offers; chosen -1: a plan of none of them)."""
    names = catalogue(durations)
    state = world.start(steps, speeds, seed)
    controller.reset(episode, world)
    progress, running, last = Progress(), None, 0
    rec: dict[str, list[Any]] = {
        k: [] for k in (*FIELDS, "risk", "chosen", "bar_angle", "depth", "frame")
    }
    latency = []
    for t in range(steps):
        t0 = time.perf_counter()
        depth = frame = None
        if controller.needs_frames and world.camera is not None:
            depth, frame = world.camera.shoot()
        options = [running] if running is not None else candidates(durations, progress, length)
        obs = Observation(t, state, depth, frame, progress)
        decision = controller.decide(obs, options, running is not None)
        latency.append(time.perf_counter() - t0)
        chosen = decision.plan
        step = chosen.steps[0]
        # a plan taken with `keep` runs its committed part to the end, whatever comes
        keep = (decision.keep or running is not None) and chosen.commit > 1
        rest = Plan(chosen.kind, chosen.steps[1:], chosen.commit - 1, chosen.name, chosen.cost)
        running = rest if keep else None
        # a task plan's leg back to the loop still belongs to the maneuver it ends
        on_loop = chosen.kind == "task" and step.phase == progress.phase + 1.0
        last = 0 if on_loop else (last if chosen.kind == "task" else code(chosen.kind))
        rec["states"].append(state)
        rec["actions"].append(step.action)
        rec["maneuver"].append(last)
        rec["task_phase"].append(progress.phase)
        rec["risk"].append(_risk_row(options, decision.risk, names))
        rec["chosen"].append(names.index(chosen.name) if chosen.name in names else -1)
        rec["depth"].append(depth)
        rec["frame"].append(frame)
        next_state = world.step(step.action)
        controller.after(state, step.action, next_state)
        progress.advance(step)
        rec["contact"].append(world.arm.contact)
        rec["contact_force"].append(world.arm.contact_force)
        rec["bar_angle"].append(world.arm.bar_angles())
        state = next_state
    out = {
        "states": np.asarray(rec["states"], np.float32),
        "actions": np.asarray(rec["actions"], np.float32),
        "contact": np.asarray(rec["contact"], bool),
        "contact_force": np.asarray(rec["contact_force"], np.float32),
        "maneuver": np.asarray(rec["maneuver"], np.int8),
        "task_phase": np.asarray(rec["task_phase"], np.float32),
        "final_phase": np.float32(progress.phase),
        "risk": np.asarray(rec["risk"], np.float32),
        "chosen": np.asarray(rec["chosen"], np.int8),
        "bar_angle": np.asarray(rec["bar_angle"], np.float64),
        "bar_speed": world.bars.omega.astype(np.float32),
    }
    if rec["depth"][0] is not None:
        out["depth"] = np.asarray(rec["depth"], np.float16)
        out["frame"] = np.asarray(rec["frame"], np.uint8)
    return out, latency


def _risk_row(options: list[Plan], risk: np.ndarray | None, names: list[str]) -> np.ndarray:
    """The options' risks in catalogue order (the task, then the offers), NaN where none."""
    row = np.full(len(names), np.nan)
    if risk is not None:
        for p, r in zip(options[: len(risk)], risk, strict=True):  # vision scores the task alone
            if p.name in names:
                row[names.index(p.name)] = r
    return row
