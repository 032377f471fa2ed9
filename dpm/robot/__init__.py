"""The 7-DOF arm (Baxter's right arm kinematics) used by babble and simulate."""

from dpm.robot.arm import (
    ACTION_DIM,
    CONTROL_DT,
    HOME,
    PHYSICS_DT,
    STATE_DIM,
    SUBSTEPS,
    TARGET_HIGH,
    TARGET_LOW,
    Arm,
)
from dpm.robot.mjcf import (
    JOINT_LIMITS,
    JOINT_NAMES,
    BarSpec,
    CameraSpec,
    build_mjcf,
)

__all__ = [
    "ACTION_DIM",
    "CONTROL_DT",
    "HOME",
    "JOINT_LIMITS",
    "JOINT_NAMES",
    "PHYSICS_DT",
    "STATE_DIM",
    "SUBSTEPS",
    "TARGET_HIGH",
    "TARGET_LOW",
    "Arm",
    "BarSpec",
    "CameraSpec",
    "build_mjcf",
]
