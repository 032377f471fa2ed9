"""A scenario's scene (§4.1, Fig. 4.1 / 4.4): its bars, from the config's `scenarios:` section,
and the fixed camera.

The thesis' bar 1 (nearer the robot) stands in front of the arm's right side; its rod sweeps the
wrist and hand at 1.2 m. Bar 2 stands further out with a longer rod at 1.0 m, so it reaches the
hand when the policy lowers it (config.yaml). Bars never collide with each other (mjcf.py's
collision filter), only with the arm. Clockwise is seen from above: a negative angular velocity
about +z.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dpm.robot import Arm, BarSpec, CameraSpec
from dpm.scenarios import bar_directions

# Fixed camera behind and above the robot's right shoulder: the whole arm, both bars' sweeps.
CAMERA = CameraSpec(eye=(-0.35, 0.35, 3.4), target=(0.95, -1.3, 0.9), fovy=62.0)


def scenario_arm(definition: Mapping[str, Any]) -> tuple[Arm, list[int]]:
    """The arm with the scenario's bars and the camera; also each bar's direction (+1 = cw)."""
    bars = tuple(
        BarSpec(pivot=tuple(b["pivot"]), height=b["height"], length=b["length"])
        for b in definition["bars"]
    )
    return Arm(bars=bars, camera=CAMERA), bar_directions(definition)
