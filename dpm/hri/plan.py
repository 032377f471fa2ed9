"""Interaction plans (thesis §4.2): wait, walk in, reach for the moving arm, touch or feint,
walk away.

One interaction is one movement, as the thesis' participants made it ("move towards the robot
and touch its arm"): the person waits at their resting spot (`idle_s` plus a uniform offset of
up to one policy period, so contact times spread over the arm's phase), walks in (a
minimum-jerk profile along a straight line, average speed the subject's) and lifts the hand the
moment they arrive (no standing still between arriving and reaching), then either
- touch: the palm's path is a minimum-jerk blend, s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5, from
  where it hangs onto a point on the arm's *nominal* path, PRESS_REST of `push_depth` into the
  link's surface, arriving at the contact time t_c with the point's velocity; it follows that
  point through the hold, pushing in to the whole depth and back (the arm gives way), then
  blends back, and the person steps back to the resting spot; or
- feint: exactly the touch's plan up to t_div = t_c - d control steps (d drawn from
  `hri.divergence_steps`), then it turns back: during the reach, the palm's path under a time
  warp that slows it to rest within STOP_S (C2-continuous) and a minimum-jerk return to the
  hanging pose; during the approach (t_div earlier than STOP_S before arrival: a walk feint),
  the walk under the same warp, stopping short of the stand spot, the hand never lifted. Then
  the person walks away from where they turned.
Then walk back to the resting spot (`walk_m` from the stand spot, in the subject's approach
sector, which the HRI camera faces) and wait (`wait_s`). A feint whose palm would come within
CLEARANCE of the nominal arm is redrawn, so feints never touch; so is one whose touch (a feint's
own paired touch too) would meet the arm more than APPROACH_S early (mid-reach, at speed). The
kind (touch or feint) is drawn once per interaction and kept through redraws, so feints are
`feint_fraction` of the interactions; the contact phase is kept for PHASE_TRIES redraws of the
geometry (target, azimuth, timing), so contact phases stay near uniform.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from dpm.hri.body import HAND_RADIUS, Build, rest_hand, shoulder_point
from dpm.hri.nominal import NominalArm
from dpm.hri.subjects import Subject
from dpm.robot import CONTROL_DT
from dpm.simulate.policy import PERIOD

STOP_S = 0.4  # a feint's palm comes to rest this long after t_div
CLEARANCE = 0.04  # m: a feint's palm stays at least this far from the nominal arm's surface
APPROACH_S = 0.3  # a touch's palm is clear of the nominal arm until this long before t_c
REACH_FRACTION = 0.8  # the palm at contact is this fraction of the straight arm from the shoulder
PHASE_TRIES = 40  # redraws of an interaction's geometry before its contact phase is redrawn
PRESS_REST = 0.6  # share of the push depth the palm presses in on arrival and on leaving
SINK_SLACK = 0.001  # m: rounding; the hold's deepest point is the push depth itself


def minjerk(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10 - 15 * x + 6 * x**2)


def minjerk_rate(x: np.ndarray) -> np.ndarray:
    """ds/dx of minjerk; peak 1.875 at x = 0.5."""
    x = np.clip(x, 0.0, 1.0)
    return 30 * x**2 * (1 - x) ** 2


def _stop_warp(x: np.ndarray) -> np.ndarray:
    """g(x) = x - x^3 + x^4 / 2: g'(0) = 1, g'(1) = 0, g''(0) = g''(1) = 0; g(1) = 1/2."""
    x = np.clip(x, 0.0, 1.0)
    return x - x**3 + 0.5 * x**4


@dataclass(frozen=True)
class Interaction:
    """Times in seconds from the episode's start; positions in world metres."""

    feint: bool
    t0: float
    t_walk: float
    t_arrive: float
    t_reach: float
    t_contact: float  # a touch's contact; a feint's would-be contact
    t_div: float  # where a feint leaves the touch's plan (d steps before t_contact)
    hold_s: float
    p_from: tuple[float, float]
    p_stand: tuple[float, float]
    p_retreat: tuple[float, float]
    h_from: float
    h_face: float
    geom: int  # index into NominalArm.geoms of the touched link
    local: tuple[float, float, float]  # the touched point in that link's frame
    normal: tuple[float, float, float]  # outward surface normal at contact, towards the person
    surface: float  # palm centre from the link axis at touching: link radius + palm radius
    depth: float  # the push's depth (m)
    reach_s: float
    walk_back_s: float
    wait_s: float

    @property
    def walk_feint(self) -> bool:
        """A feint that turns back during the approach, before the hand lifts: it stops
        walking (within STOP_S of t_div, short of its stand spot) and walks away."""
        return self.feint and self.t_div < self.t_arrive - STOP_S

    @property
    def t_release(self) -> float:
        return self.t_contact + self.hold_s

    @property
    def t_stop(self) -> float:
        return self.t_div + STOP_S

    @property
    def t_back(self) -> float:
        """The palm hangs again (a walk feint's hand never lifted: where it stops walking)."""
        if self.walk_feint:
            return self.t_stop
        return (self.t_stop if self.feint else self.t_release) + self.reach_s

    @property
    def t_away(self) -> float:
        return self.t_back + self.walk_back_s

    @property
    def t_end(self) -> float:
        return self.t_away + self.wait_s

    @property
    def h_away(self) -> float:
        d = np.subtract(self.p_retreat, self.p_stand)
        return float(np.arctan2(d[1], d[0]))

    def walk_clock(self, t: np.ndarray) -> np.ndarray:
        """The approach's clock: t itself, or a walk feint's slowed to rest within STOP_S of
        t_div (C2-continuous, as the feint's palm in Person.hand)."""
        t = np.asarray(t, float)
        if not self.walk_feint:
            return t
        warped = self.t_div + STOP_S * _stop_warp((t - self.t_div) / STOP_S)
        return np.where(t < self.t_div, t, warped)

    @property
    def p_turn(self) -> tuple[float, float]:
        """Where the person turns to walk away: the stand spot, or where a walk feint stopped."""
        if not self.walk_feint:
            return self.p_stand
        x = (self.walk_clock(np.array([self.t_stop]))[0] - self.t_walk) / (
            self.t_arrive - self.t_walk
        )
        s = float(minjerk(np.array([x]))[0])
        a, b = np.asarray(self.p_from), np.asarray(self.p_stand)
        return tuple(map(float, a + s * (b - a)))

    def as_touch(self) -> Interaction:
        """The touch a feint shares its plan with until t_div."""
        return replace(self, feint=False)


def _blend_angle(a: float, b: float, x: np.ndarray) -> np.ndarray:
    return a + (np.angle(np.exp(1j * (b - a)))) * minjerk(x)


class Person:
    """Root, heading, gait swing and reaching palm of one subject at any instants."""

    def __init__(self, subject: Subject, plan: list[Interaction], nominal: NominalArm) -> None:
        self.subject, self.build, self.plan, self.nominal = subject, subject.build, plan, nominal
        self._t0 = np.array([it.t0 for it in plan])

    def track(self, it: Interaction, t: np.ndarray) -> np.ndarray:
        """The planned palm centre on the moving (nominal) arm at times t: pressed in by
        PRESS_REST of the push depth, and during the hold a push, up to the whole depth and
        back (sin^2, so the force changes every step, as a person's push does)."""
        p = self.nominal.point(it.geom, np.asarray(it.local), t)
        x = np.clip((t - it.t_contact) / it.hold_s, 0.0, 1.0)
        press = PRESS_REST + (1.0 - PRESS_REST) * np.sin(np.pi * x) ** 2
        offset = it.surface - press * it.depth
        return p + offset[:, None] * np.asarray(it.normal)

    def _touch_hand(self, it: Interaction, t: np.ndarray, rest: np.ndarray) -> np.ndarray:
        """The touch's palm at times t >= t_reach (the feint's before t_div)."""
        tau = ((t - it.t_reach) / it.reach_s)[:, None]
        w = minjerk(tau)
        back = minjerk(((t - it.t_release) / it.reach_s)[:, None])
        return (1 - w) * rest + w * ((1 - back) * self.track(it, t) + back * rest)

    def hand(self, it: Interaction, t: np.ndarray) -> np.ndarray:
        """Palm [N, 3] at times t in [t_reach, t_back]."""
        root = np.broadcast_to(it.p_stand, (len(t), 2))
        rest = rest_hand(self.build, root, np.full(len(t), it.h_face), self.subject.side)
        if not it.feint:
            return self._touch_hand(it, t, rest)
        warped = np.where(t < it.t_div, t, it.t_div + STOP_S * _stop_warp((t - it.t_div) / STOP_S))
        h = self._touch_hand(it, warped, rest)
        back = minjerk(((t - it.t_stop) / it.reach_s)[:, None])
        stop = self._touch_hand(it, np.array([it.t_div + 0.5 * STOP_S]), rest[:1])
        return np.where(t[:, None] < it.t_stop, h, (1 - back) * stop + back * rest)

    def state(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """root [N, 2], heading [N], swing [N], palm [N, 3] (NaN where the hand hangs)."""
        n = len(t)
        root, heading = np.empty((n, 2)), np.empty(n)
        swing, palm = np.zeros(n), np.full((n, 3), np.nan)
        which = np.clip(np.searchsorted(self._t0, t, side="right") - 1, 0, len(self.plan) - 1)
        stride = 0.8 * self.build.stature
        for i in np.unique(which):
            it, m = self.plan[i], which == i
            tt = t[m]
            r, h, sw = np.empty((len(tt), 2)), np.empty(len(tt)), np.zeros(len(tt))
            turn = np.subtract(it.p_retreat, it.p_turn)
            h_away = float(np.arctan2(turn[1], turn[0]))
            legs = (
                (it.t_walk, it.t_arrive, it.p_from, it.p_stand, it.h_from, it.h_face, True),
                (it.t_back, it.t_away, it.p_turn, it.p_retreat, it.h_face, h_away, False),
            )
            r[:], h[:] = it.p_from, it.h_from
            for start, end, a, b, ha, hb, approach in legs:
                a, b = np.asarray(a), np.asarray(b)
                clock = it.walk_clock(tt) if approach else tt
                x = (clock - start) / max(end - start, 1e-6)
                walking = (tt >= start) & (clock < end)
                done = clock >= end
                dist = float(np.linalg.norm(b - a))
                hw = float(np.arctan2(*(b - a)[::-1])) if dist > 1e-3 else hb
                s = minjerk(x[walking])
                r[walking] = a + s[:, None] * (b - a)
                turn_in = _blend_angle(ha, hw, x[walking] / 0.3)
                h[walking] = _blend_angle(0.0, hb - hw, (x[walking] - 0.7) / 0.3) + turn_in
                sw[walking] = (
                    minjerk_rate(x[walking]) / 1.875 * np.sin(2 * np.pi * s * dist / stride)
                )
                r[done], h[done] = b, hb
            root[m], heading[m], swing[m] = r, h, sw
            reaching = (tt >= it.t_reach) & (tt < it.t_back)
            if reaching.any() and not it.walk_feint:
                idx = np.flatnonzero(m)[reaching]
                palm[idx] = self.hand(it, tt[reaching])
        return root, heading, swing, palm


def _stand(build: Build, side: str, target: np.ndarray, azimuth: float) -> tuple:
    """Where to stand to reach `target` from `azimuth`: root (x, y), facing, shoulder."""
    d = np.array([np.cos(azimuth), np.sin(azimuth)])
    dz = build.shoulder_height - 0.04 - target[2]
    reach = REACH_FRACTION * build.reach
    dh = float(np.sqrt(max(reach**2 - dz**2, 0.15**2)))
    face = float(np.arctan2(-d[1], -d[0]))
    sign = 1.0 if side == "l" else -1.0
    left = np.array([-np.sin(face), np.cos(face)])
    root = target[:2] + d * dh - sign * build.shoulder_half_width * left
    shoulder = shoulder_point(build, root[None], np.array([face]), side)[0]
    return root, face, shoulder


def plan_interactions(
    subject: Subject,
    params: dict[str, Any],
    duration: float,
    nominal: NominalArm,
    rng: np.random.Generator,
) -> list[Interaction]:
    """Interactions that fit in `duration` seconds, in order; feints at `feint_fraction`."""
    timing, b = params["timing"], subject.build
    plan: list[Interaction] = []
    t0, p_from, h_from = 0.0, None, 0.0
    lo_d, hi_d = params["divergence_steps"]
    feint = bool(rng.uniform() < params["feint_fraction"])
    phase = float(rng.uniform(0.0, PERIOD * CONTROL_DT))
    for attempt in range(1, 2000):
        idle = float(rng.uniform(*timing["idle_s"]))
        reach_s = subject.reach_s * float(rng.uniform(0.85, 1.15))
        azimuth = float(rng.uniform(*subject.sector))
        geom = int(rng.integers(len(nominal.targets)))
        along = float(rng.uniform(-0.6, 0.6))
        walk_m = float(rng.uniform(*timing["walk_m"]))
        hold_s = float(rng.uniform(*timing["hold_s"]))
        wait_s = float(rng.uniform(*timing["wait_s"]))
        d_steps = int(rng.integers(lo_d, hi_d + 1))
        g = nominal.targets[geom]
        local = np.array([0.0, 0.0, along * nominal.half[g]])
        tc = t0 + idle + phase + reach_s
        for _ in range(200):  # the stand spot depends on t_c, the walk time on the spot
            target = nominal.point(g, local, np.array([tc]))[0]
            root, face, shoulder = _stand(b, subject.side, target, azimuth)
            start = root + walk_m * np.array([np.cos(azimuth), np.sin(azimuth)])
            src = start if p_from is None else p_from
            walk_s = float(np.linalg.norm(root - src)) / subject.walk_speed
            need = t0 + idle + phase + walk_s + reach_s
            if need <= tc + 1e-3:
                break
            tc = need
        axis = nominal.axis(g, np.array([tc]))[0]
        v = shoulder - target
        n = v - (v @ axis) * axis
        n /= np.linalg.norm(n)
        retreat = root + walk_m * np.array([np.cos(azimuth), np.sin(azimuth)])
        it = Interaction(
            feint=feint,
            t0=t0,
            t_walk=tc - reach_s - walk_s,
            t_arrive=tc - reach_s,
            t_reach=tc - reach_s,
            t_contact=tc,
            t_div=tc - d_steps * CONTROL_DT,
            hold_s=hold_s,
            p_from=tuple(map(float, src)),
            p_stand=tuple(map(float, root)),
            p_retreat=tuple(map(float, retreat)),
            h_from=h_from if p_from is not None else face,
            h_face=face,
            geom=g,
            local=tuple(map(float, local)),
            normal=tuple(map(float, n)),
            surface=float(nominal.radius[g] + HAND_RADIUS),
            depth=subject.push_depth,
            reach_s=reach_s,
            walk_back_s=walk_m / subject.walk_speed,
            wait_s=wait_s,
        )
        if it.t_end > duration:
            break
        person = Person(subject, [it], nominal)
        if not (_clear(person, it.as_touch()) and (not feint or _clear(person, it))):
            if attempt % PHASE_TRIES == 0:  # no geometry fits this phase: another phase
                phase = float(rng.uniform(0.0, PERIOD * CONTROL_DT))
            continue  # redraw the geometry and timing, keep the kind (and the phase a while)
        plan.append(it)
        t0, p_from, h_from = it.t_end, np.asarray(it.p_retreat), it.h_away
        feint = bool(rng.uniform() < params["feint_fraction"])
        phase = float(rng.uniform(0.0, PERIOD * CONTROL_DT))
    return plan


def _clear(person: Person, it: Interaction) -> bool:
    """A touch's palm meets the nominal arm no earlier than APPROACH_S before t_c (so the two
    meet at a walking hand's speed, not mid-reach) and never sinks deeper into it than its push
    depth; a feint's palm stays CLEARANCE away from the reach to its return."""
    nominal = person.nominal
    if it.walk_feint:  # the hand never lifts
        return True
    end = it.t_back if it.feint else it.t_contact - APPROACH_S
    margin = CLEARANCE if it.feint else 0.0
    t = np.arange(it.t_reach, end, 0.01)
    if nominal.clearance(person.hand(it, t), t).min() <= margin:
        return False
    if it.feint:
        return True
    # Where the arm sweeps into a reaching palm, the blend from the hanging hand to the tracked
    # point cuts through the link: 8-9 cm deep and ~2 m/s, a 70-92 N hit rather than a push.
    t = np.arange(end, it.t_back, 0.01)
    return bool(nominal.clearance(person.hand(it, t), t).min() >= -(it.depth + SINK_SLACK))
