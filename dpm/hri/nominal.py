"""The arm's nominal path (the periodic policy on the unperturbed arm), at physics resolution.

Subjects plan against it (thesis §4.2: they reach for the *moving* arm): where a link will be at
a contact time, and how far a feint's palm stays from the arm. The policy is periodic (PERIOD
control steps) and the servoed arm settles onto its limit cycle within one period from rest
(measured: the second and third periods agree to 1e-11 m), so two periods are simulated and
later times fold onto the second one.
"""

from __future__ import annotations

import numpy as np

from dpm.hri.body import HAND_RADIUS
from dpm.robot import PHYSICS_DT, SUBSTEPS, Arm
from dpm.simulate.policy import PERIOD, policy_actions

# links a palm may touch (the forearm and wrist: the part of the arm a person reaches)
TOUCHABLE = ("lower_elbow", "upper_forearm", "lower_forearm", "wrist")


class NominalArm:
    def __init__(self) -> None:
        arm = Arm()
        m = arm.model
        self.geoms = [g for g in range(m.ngeom) if m.geom_contype[g] == 1]
        names = [m.body(int(m.geom_bodyid[g])).name for g in self.geoms]
        capsule = [int(m.geom_type[g]) == 3 for g in self.geoms]  # mjGEOM_CAPSULE
        self.targets = [i for i, n in enumerate(names) if n in TOUCHABLE and capsule[i]]
        size = m.geom_size[self.geoms]
        self.capsule = np.array(capsule)
        self.radius = np.where(self.capsule, size[:, 0], np.linalg.norm(size, axis=1))
        self.half = np.where(self.capsule, size[:, 1], 0.0)
        n = 2 * PERIOD * SUBSTEPS
        self.pos = np.empty((n, len(self.geoms), 3))
        self.rot = np.empty((n, len(self.geoms), 3, 3))
        arm.reset()
        k = 0

        def record(_sub: int) -> None:
            nonlocal k
            self.pos[k] = arm.data.geom_xpos[self.geoms]
            self.rot[k] = arm.data.geom_xmat[self.geoms].reshape(-1, 3, 3)
            k += 1

        for a in policy_actions(2 * PERIOD):
            arm.step(a, substep=record)

    def _index(self, t: np.ndarray) -> np.ndarray:
        j = np.rint(np.asarray(t) / PHYSICS_DT).astype(np.int64)
        j = np.maximum(j, 0)
        p = PERIOD * SUBSTEPS
        return np.where(j < 2 * p, j, p + (j - p) % p)

    def point(self, g: int, local: np.ndarray, t: np.ndarray) -> np.ndarray:
        """World position [N, 3] of the point `local` (geom frame) of geom g at times t."""
        j = self._index(t)
        return self.pos[j, g] + self.rot[j, g] @ local

    def axis(self, g: int, t: np.ndarray) -> np.ndarray:
        """The capsule's axis direction [N, 3] (its local z) at times t."""
        return self.rot[self._index(t), g, :, 2]

    def clearance(self, points: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Gap [N] between a palm at points [N, 3] and the nearest arm surface at times t."""
        j = self._index(t)
        c = self.pos[j]  # [N, G, 3]
        z = self.rot[j][..., 2]
        rel = points[:, None, :] - c
        s = np.clip(np.sum(rel * z, -1), -self.half, self.half)
        d = np.linalg.norm(rel - s[..., None] * z, axis=-1) - self.radius
        return d.min(axis=1) - HAND_RADIUS
