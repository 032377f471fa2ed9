"""`ssm`: speed and separation monitoring, the baseline practitioners use (ISO/TS 15066).

A safety sensor gives each bar's pose and angular velocity now (no future: the bar is assumed
to keep its speed, as SSM assumes of a person). The region a bar's rod sweeps over the next
`horizon` control steps at that speed (a sector about its post) is compared with the arm's
collision geometry now (its capsules, sampled along their axes; the hand's boxes as spheres):

- separation < d:        the task's clock stops (the offered hold: a protective stop);
- d <= separation < 2d:  the clock runs at the slowest offered rate below 1 (reduced speed);
- otherwise:             the task at its own speed (the lost time is not made up: ISO/TS
                         15066's monitoring resumes the path, it does not speed it up).

It re-decides every step (nothing committed). d is swept on validation (`avoid.ssm_distances`,
m) and chosen as the learned controllers' tau is (dpm/avoid/report.py: the most contacts avoided
at a task cost <= avoid.max_cost).
"""

from __future__ import annotations

import numpy as np

from dpm.avoid.controllers import Task
from dpm.avoid.episode import Decision, Observation, World
from dpm.avoid.plans import Plan
from dpm.errors import InputError
from dpm.robot import CONTROL_DT

MAX_DISTANCE = 1.0  # m: the largest d offered (the arm's reach is about 1.2 m)
SWEEP_STEP = 0.05  # rad between the sampled rod positions of a sweep
POINTS = 5  # samples along each arm capsule


def check_distance(d: float) -> float:
    if not (np.isfinite(d) and 0.0 < d <= MAX_DISTANCE):
        raise InputError(
            f"config key 'avoid.ssm_distances': {d} is outside (0, {MAX_DISTANCE:g}] m"
        )
    return float(d)


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances [n, m] of points p [n, 3] to segments a -> b [m, 3]."""
    ab = b - a
    ap = p[:, None, :] - a[None]
    u = np.clip((ap * ab[None]).sum(-1) / np.maximum((ab * ab).sum(-1)[None], 1e-12), 0, 1)
    return np.linalg.norm(ap - u[..., None] * ab[None], axis=-1)


def arm_points(world: World) -> tuple[np.ndarray, np.ndarray]:
    """The arm's collision geometry now: sample points [n, 3] and their radii [n]."""
    m, d = world.arm.model, world.arm.data
    pts, radii = [], []
    for g in np.flatnonzero(m.geom_contype == 1):
        centre, size = d.geom_xpos[g], m.geom_size[g]
        if m.geom_type[g] == 3:  # capsule: along its z axis, half-length size[1]
            axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
            for s in np.linspace(-1.0, 1.0, POINTS):
                pts.append(centre + s * size[1] * axis)
                radii.append(size[0])
        else:  # a box of the hand: its bounding sphere
            pts.append(centre.copy())
            radii.append(float(np.linalg.norm(size)))
    return np.asarray(pts), np.asarray(radii)


def separation(world: World, horizon: int) -> float:
    """The smallest distance (m) between the arm's surface and the region every bar's rod sweeps
    in the next `horizon` steps at its angular velocity now."""
    assert world.bars is not None
    pts, radii = arm_points(world)
    angles = world.arm.bar_angles()
    omega = world.bars.omega[min(world.t, len(world.bars.omega) - 1)]
    best = np.inf
    for bar, angle, w in zip(world.arm.bars, angles, omega, strict=True):
        span = float(w) * horizon * CONTROL_DT
        n = max(2, int(np.ceil(abs(span) / SWEEP_STEP)) + 1)
        phi = angle + np.linspace(0.0, span, n)
        a = np.repeat([[bar.pivot[0], bar.pivot[1], bar.height]], n, axis=0)
        b = a + bar.length * np.stack([np.cos(phi), np.sin(phi), np.zeros(n)], axis=1)
        dist = _point_segment(pts, a, b) - radii[:, None] - bar.radius
        best = min(best, float(dist.min()))
    return best


def _advance(p: Plan, phase: float) -> float:
    return p.steps[0].phase - phase


class SSM(Task):
    """Speed and separation monitoring at distance d (module docstring)."""

    needs_frames = False

    def __init__(self, distance: float, horizon: int) -> None:
        self.d, self.horizon = check_distance(distance), horizon

    def reset(self, episode: int, world: World) -> None:
        self.world = world

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        gap = separation(self.world, self.horizon)
        phase = obs.progress.phase
        if gap < self.d:
            stop = [p for p in options if _advance(p, phase) == 0 and not p.steps[0].action.any()]
            return Decision(stop[0] if stop else options[0])
        if gap < 2 * self.d:
            slow = [p for p in options if p.kind == "scale" and 0 < _advance(p, phase) < 1]
            if slow:
                return Decision(min(slow, key=lambda p: _advance(p, phase)))
            return Decision(options[0])
        return Decision(options[0])


def check_offers(names: list[str]) -> None:
    """The SSM needs a stop among the candidates offered (hold or wait)."""
    if not any(n == "hold" or n.startswith("wait") for n in names):
        raise InputError(
            "config key 'avoid.candidates': the 'ssm' controller needs a hold or wait to stop"
        )
