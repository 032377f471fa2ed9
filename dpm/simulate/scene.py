"""The scenarios' geometry (§4.1, Fig. 4.1 / 4.4): where the bars stand and where the camera is.

Bar 1 (nearer the robot) stands in front of the arm's right side; its rod sweeps the wrist and
hand at 1.2 m. Bar 2 stands further out with a longer rod at 1.0 m, so it reaches the hand
when the policy lowers it. Bars never collide with each other (mjcf.py's collision filter),
only with the arm. Clockwise is seen from above: a negative angular velocity about +z.
"""

from __future__ import annotations

from dpm.errors import InputError
from dpm.robot import Arm, BarSpec, CameraSpec
from dpm.scenarios import SCENARIOS, bar_directions

# nearest bar first
BAR_SLOTS: tuple[BarSpec, ...] = (
    BarSpec(pivot=(1.4, -1.1), height=1.2, length=1.0),
    BarSpec(pivot=(1.0, -1.9), height=1.0, length=1.35),
)
# Fixed camera behind and above the robot's right shoulder: the whole arm, both bars' sweeps.
CAMERA = CameraSpec(eye=(-0.35, 0.35, 3.4), target=(0.95, -1.3, 0.9), fovy=62.0)


def scenario_arm(scenario: str) -> tuple[Arm, list[int]]:
    """The arm with the scenario's bars and the camera; also each bar's direction (+1 = cw)."""
    if scenario not in SCENARIOS:
        raise InputError(f"--scenario: unknown scenario '{scenario}' (one of {sorted(SCENARIOS)})")
    dirs = bar_directions(scenario)
    return Arm(bars=BAR_SLOTS[: len(dirs)], camera=CAMERA), dirs
