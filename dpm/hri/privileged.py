"""The simulator's privileged state of one subject's session: what an ideal observer knows.

Recorded by `dpm simulate-hri` at every control step t, at the instant the step's frames are
shot (before the arm's action), into the subject file ([1, T, ...] like every other array):

palm_pos [T, 3]        the reaching (`side`) palm's centre, world metres (the sprung palm body)
palm_vel [T, 3]        its velocity, m/s: the backward difference
                       (palm_pos[t] - palm_pos[t-1]) / dt, 0 at t = 0 (causal, as an
                       observer would measure it)
body_pos [T, 3]        the person's pelvis (the torso segment's lower end), world metres
body_vel [T, 3]        its velocity, m/s, the same backward difference
palm_clearance [T]     the palm's surface distance to the nearest arm link (MuJoCo's
                       mj_geomDistance over every colliding arm geom; negative while it presses
                       in; capped at CLEARANCE_MAX)
palm_px [T]            the palm's projected diameter in pixels at hri.resolution
palm_visible [T]       the share of RAYS rays from the camera to points of the palm's visible disc
                       (its centre and four points at 0.6 radius) whose first hit is the palm
                       (mj_ray); 0 where the palm's centre lies outside the frame

They feed the ideal observer (`dpm hri-ceiling`, dpm/hri/ceiling.py) and the visibility report
(`dpm hri-visibility`, dpm/hri/visibility.py); no model sees them.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dpm.hri.body import HAND_RADIUS
from dpm.robot import CONTROL_DT

PRIVILEGED = (
    "palm_pos", "palm_vel", "body_pos", "body_vel", "palm_clearance", "palm_px", "palm_visible"
)  # fmt: skip
PRIVILEGED_SHAPES = {
    "palm_pos": (1, "T", 3),
    "palm_vel": (1, "T", 3),
    "body_pos": (1, "T", 3),
    "body_vel": (1, "T", 3),
    "palm_clearance": (1, "T"),
    "palm_px": (1, "T"),
    "palm_visible": (1, "T"),
}
CLEARANCE_MAX = 5.0  # m
RAY_OFFSET = 0.6  # share of the palm's radius the four off-centre rays aim at


class Recorder:
    """Privileged state of the arm-and-person scene, one call a control step."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, resolution: int) -> None:
        self.m, self.d, self.resolution = model, data, resolution
        self.palm = model.geom("person_palm").id
        self.arm = [g for g in range(model.ngeom) if model.geom_contype[g] == 1]
        self.torso = model.body("person_torso").id
        self.torso_geom = int(np.flatnonzero(model.geom_bodyid == self.torso)[0])
        self.cam = model.camera("scene").id
        self.focal = 0.5 * resolution / np.tan(np.deg2rad(model.cam_fovy[self.cam]) / 2)
        self.rows: dict[str, list] = {k: [] for k in PRIVILEGED}
        self._geomid = np.zeros(1, np.int32)

    def _pelvis(self) -> np.ndarray:
        """The torso capsule's lower end (the pelvis)."""
        d, g = self.d, self.torso_geom
        axis = d.geom_xmat[g].reshape(3, 3)[:, 2]
        return d.geom_xpos[g] - self.m.geom_size[g, 1] * axis * np.sign(axis[2] or 1.0)

    def _clearance(self) -> float:
        return min(
            mujoco.mj_geomDistance(self.m, self.d, self.palm, g, CLEARANCE_MAX, None)
            for g in self.arm
        )

    def _view(self, p: np.ndarray) -> tuple[float, float]:
        """(projected diameter in pixels, unoccluded share of the palm's rays)."""
        d = self.d
        eye = d.cam_xpos[self.cam].copy()
        rot = d.cam_xmat[self.cam].reshape(3, 3)  # columns: camera x (right), y (up), z (back)
        local = rot.T @ (p - eye)
        depth = -local[2]
        if depth <= HAND_RADIUS:
            return 0.0, 0.0
        px = 2.0 * self.focal * HAND_RADIUS / depth
        u, v = self.focal * local[0] / depth, self.focal * local[1] / depth
        if max(abs(u), abs(v)) > 0.5 * self.resolution:
            return float(px), 0.0
        offsets = [np.zeros(3)] + [
            RAY_OFFSET * HAND_RADIUS * s * rot[:, a] for a in (0, 1) for s in (-1.0, 1.0)
        ]
        hits = 0
        for off in offsets:
            vec = p + off - eye
            mujoco.mj_ray(self.m, d, eye, vec, None, 1, -1, self._geomid)
            hits += int(self._geomid[0] == self.palm)
        return float(px), hits / len(offsets)

    def record(self) -> None:
        d, rows = self.d, self.rows
        palm = d.geom_xpos[self.palm].copy()
        pelvis = self._pelvis()
        for key, now in (("palm", palm), ("body", pelvis)):
            prev = rows[f"{key}_pos"][-1] if rows[f"{key}_pos"] else now
            rows[f"{key}_pos"].append(now)
            rows[f"{key}_vel"].append((now - prev) / CONTROL_DT)
        rows["palm_clearance"].append(self._clearance())
        px, visible = self._view(palm)
        rows["palm_px"].append(px)
        rows["palm_visible"].append(visible)

    def arrays(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, np.float32) for k, v in self.rows.items()}
