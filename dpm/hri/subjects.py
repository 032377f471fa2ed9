"""Simulated subjects (thesis §4.2: 13 participants): body, clothing and habits drawn per subject.

Every quantity is drawn uniformly from its `hri.people` range with the subject's own seed,
derive_seed(seed, "hri", "subject", i), so a subject is the same whatever the number of
subjects or their folds. Segment proportions follow the usual anthropometric fractions of
stature (hip 0.53, shoulder 0.82, upper arm 0.186, forearm-to-palm 0.146 + 0.05), scaled by
the subject's drawn arm and leg ratios.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from dpm.config import derive_seed
from dpm.hri.body import Build


@dataclass(frozen=True)
class Subject:
    index: int
    build: Build
    walk_speed: float  # m/s
    sector: tuple[float, float]  # rad: azimuths (seen from the touched point) they come from
    side: str  # reaching hand, "r" or "l"
    reach_s: float  # s: mean duration of a reach
    push_depth: float  # m: how far the palm is planned to press into the arm's surface

    @property
    def name(self) -> str:
        return f"S{self.index + 1:02d}"


def _u(rng: np.random.Generator, lo_hi: list[float]) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi))


def draw_subject(people: dict[str, Any], seed: int, index: int) -> Subject:
    """Subject `index` of the config's population (`hri.people`)."""
    rng = np.random.default_rng(derive_seed(seed, "hri", "subject", index))
    h = _u(rng, people["stature"])
    arm = _u(rng, people["arm_ratio"]) / 0.332  # 1 = the mean proportion
    leg = _u(rng, people["leg_ratio"]) / 0.53
    girth = _u(rng, people["girth"])
    grey = people["grey"]
    build = Build(
        stature=h,
        girth=girth,
        hip_height=0.53 * leg * h,
        thigh=0.245 * leg * h,
        shin=0.285 * leg * h - 0.02,
        shoulder_height=0.82 * h,
        shoulder_half_width=0.5 * girth + 0.06,
        upper_arm=0.186 * arm * h,
        forearm=0.146 * arm * h + 0.05,
        head_radius=0.065 * h / 1.75,
        shirt=_u(rng, grey),
        trousers=_u(rng, grey),
        skin=_u(rng, people["skin"]),
    )
    centre = np.deg2rad(_u(rng, people["sector"]))
    half = np.deg2rad(people["sector_width"]) / 2
    return Subject(
        index=index,
        build=build,
        walk_speed=_u(rng, people["walk_speed"]),
        sector=(float(centre - half), float(centre + half)),
        side="r" if rng.uniform() < people["right_handed"] else "l",
        reach_s=_u(rng, people["reach_s"]),
        push_depth=_u(rng, people["push_depth"]),
    )


def subject_row(s: Subject) -> dict[str, Any]:
    """The subject's drawn values, for the subjects table and the episode file."""
    b = s.build
    return {
        "subject": s.name,
        "stature_m": b.stature,
        "reach_m": b.reach,
        "girth_m": b.girth,
        "walk_speed_ms": s.walk_speed,
        "sector_deg": float(np.rad2deg(np.mean(s.sector))),
        "hand": "right" if s.side == "r" else "left",
        "reach_s": s.reach_s,
        "push_depth_m": s.push_depth,
        "shirt_grey": b.shirt,
        "trousers_grey": b.trousers,
    }
