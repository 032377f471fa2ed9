"""The arm's MJCF, written by code: Baxter's right arm on a fixed pedestal, optional rotating bars.

Kinematics follow Baxter's published URDF (baxter_description, right arm): each joint frame is
the URDF `origin` (xyz, rpy) of that joint in its parent link, and every joint turns about its
local z axis. MuJoCo's extrinsic `eulerseq="XYZ"` is exactly URDF's rpy convention
(R = Rz(yaw) Ry(pitch) Rx(roll)), so the numbers are copied unchanged. Collision shapes are
capsules from each joint to the next and boxes for the hand; masses are Baxter's link masses.

Collision filter: arm geoms have contype=1/conaffinity=0, bars contype=0/conaffinity=1, so the
only contacts MuJoCo can ever generate are arm-bar contacts (no self-collision, no floor). That
makes `data.ncon > 0` the simulator's contact truth without a pair search.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JOINT_NAMES: tuple[str, ...] = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")

# Baxter's joint limits (rad), URDF right arm.
JOINT_LIMITS = np.array(
    [
        [-1.70167993878, 1.70167993878],
        [-2.147, 1.047],
        [-3.05417993878, 3.05417993878],
        [-0.05, 2.618],
        [-3.059, 3.059],
        [-1.57079632679, 2.094],
        [-3.059, 3.059],
    ]
)
# Baxter's joint effort limits (N m): 50 on shoulder/elbow, 15 on the wrist.
EFFORT = (50.0, 50.0, 50.0, 50.0, 15.0, 15.0, 15.0)
# Position-servo stiffness (N m / rad), critically damped (dampratio=1); the wrist is softer
# because its links are light (same bandwidth, lower torque).
KP = (300.0, 300.0, 150.0, 150.0, 40.0, 40.0, 20.0)

_H = 1.57079632679
# (link body, joint origin xyz in the parent, rpy, mass kg, capsule radius, next joint xyz)
_LINKS = (
    ("upper_shoulder", (0.055695, 0, 0.011038), (0, 0, 0), 5.70, 0.065, (0.069, 0, 0.27035)),
    ("lower_shoulder", (0.069, 0, 0.27035), (-_H, 0, 0), 3.23, 0.060, (0.102, 0, 0)),
    ("upper_elbow", (0.102, 0, 0), (_H, 0, _H), 4.31, 0.055, (0.069, 0, 0.26242)),
    ("lower_elbow", (0.069, 0, 0.26242), (-_H, -_H, 0), 2.07, 0.050, (0.10359, 0, 0)),
    ("upper_forearm", (0.10359, 0, 0), (_H, 0, _H), 2.25, 0.045, (0.01, 0, 0.2707)),
    ("lower_forearm", (0.01, 0, 0.2707), (-_H, -_H, 0), 1.61, 0.040, (0.115975, 0, 0)),
    ("wrist", (0.115975, 0, 0), (_H, 0, _H), 0.35, 0.040, (0, 0, 0.11355)),
)
# Clipping planes in metres: <map> scales them by the model extent, fixed to 1 below.
CAMERA_NEAR = 0.1
CAMERA_FAR = 8.0
TORSO_HEIGHT = 0.93  # pedestal top (m); Baxter's torso frame sits about this high
# URDF right_arm_mount in the torso frame
_MOUNT_XYZ = (0.024645, -0.219645, 0.118588)
_MOUNT_YAW = -0.7854


@dataclass(frozen=True)
class BarSpec:
    """One bar: a vertical post at `pivot` (x, y) with a horizontal rod of `length` at `height`,
    turning about the vertical through the post. Driven by a velocity servo (§4.1: the rod
    rotates with non-constant angular velocity; here it is heavy and driven, so it pushes)."""

    pivot: tuple[float, float]
    height: float
    length: float
    radius: float = 0.04
    mass: float = 15.0
    drive_gain: float = 400.0  # N m per rad/s of speed error
    max_torque: float = 600.0  # N m: far above what the arm's 50 N m servos can resist


@dataclass(frozen=True)
class CameraSpec:
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fovy: float = 60.0


def _f(v: tuple[float, ...] | np.ndarray) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def _xyaxes(eye: tuple[float, ...], target: tuple[float, ...]) -> str:
    """MuJoCo camera frame looking from `eye` at `target` with world z up."""
    fwd = np.asarray(target, float) - np.asarray(eye, float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return _f(np.concatenate([right, up]))


def _arm_xml() -> tuple[str, str]:
    """Body tree of the arm and its actuators."""
    arm_geom = 'contype="1" conaffinity="0" group="1"'
    body, close = [], []
    for i, (link, xyz, rpy, mass, rad, nxt) in enumerate(_LINKS):
        j = JOINT_NAMES[i]
        lo, hi = JOINT_LIMITS[i]
        body.append(f'<body name="{link}" pos="{_f(xyz)}" euler="{_f(rpy)}" gravcomp="1">')
        body.append(
            f'<joint name="{j}" axis="0 0 1" range="{lo:.12g} {hi:.12g}" armature="0.05"'
            ' damping="0.5"/>'
        )
        body.append(
            f'<geom type="capsule" fromto="0 0 0 {_f(nxt)}" size="{rad}" mass="{mass}"'
            f' rgba="0.95 0.7 0.35 1" {arm_geom}/>'
        )
        close.append("</body>")
    # Hand and gripper at the wrist flange (URDF right_hand, 0.11355 m past w2), plus the
    # end-effector site between the fingers.
    body.append('<body name="hand" pos="0 0 0.11355" gravcomp="1">')
    body.append(
        f'<geom type="box" size="0.04 0.06 0.02" mass="0.2" rgba="0.3 0.3 0.3 1" {arm_geom}/>'
    )
    for y in (-0.045, 0.045):
        body.append(
            f'<geom type="box" pos="0 {y} 0.06" size="0.01 0.01 0.04" mass="0.02"'
            f' rgba="0.3 0.3 0.3 1" {arm_geom}/>'
        )
    body.append('<site name="ee" pos="0 0 0.09" size="0.01"/>')
    body.append("</body>")
    tree = "\n".join(body + close)
    acts = "\n".join(
        f'<position name="{j}" joint="{j}" kp="{kp}" dampratio="1" ctrlrange="{lo:.12g} {hi:.12g}"'
        f' forcerange="{-e} {e}"/>'
        for j, (lo, hi), e, kp in zip(JOINT_NAMES, JOINT_LIMITS, EFFORT, KP, strict=True)
    )
    return tree, acts


def _bar_xml(i: int, bar: BarSpec) -> tuple[str, str]:
    bar_geom = 'contype="0" conaffinity="1" group="2" rgba="0.08 0.12 0.45 1"'
    px, py = bar.pivot
    tree = (
        f'<body name="bar{i}" pos="{px:.6g} {py:.6g} 0">'
        f'<joint name="bar{i}" type="hinge" axis="0 0 1" damping="2"/>'
        f'<geom type="cylinder" fromto="0 0 0 0 0 {bar.height + 0.05:.6g}" size="0.035"'
        f' mass="1" {bar_geom}/>'
        f'<geom type="capsule" fromto="0 0 {bar.height:.6g} {bar.length:.6g} 0 {bar.height:.6g}"'
        f' size="{bar.radius:.6g}" mass="{bar.mass:.6g}" {bar_geom}/>'
        "</body>"
    )
    act = (
        f'<velocity name="bar{i}" joint="bar{i}" kv="{bar.drive_gain:.6g}"'
        f' forcerange="{-bar.max_torque:.6g} {bar.max_torque:.6g}"/>'
    )
    return tree, act


def build_mjcf(
    bars: tuple[BarSpec, ...] = (),
    camera: CameraSpec | None = None,
    physics_dt: float = 0.002,
    extra_bodies: str = "",
) -> str:
    """The whole scene as an MJCF string (compiles with mujoco.MjModel.from_xml_string).

    `extra_bodies`: further worldbody elements (the HRI experiment's mocap person, dpm/hri).
    """
    arm_tree, arm_acts = _arm_xml()
    bar_parts = [_bar_xml(i + 1, b) for i, b in enumerate(bars)]
    cam = ""
    if camera is not None:
        cam = (
            f'<camera name="scene" pos="{_f(camera.eye)}"'
            f' xyaxes="{_xyaxes(camera.eye, camera.target)}" fovy="{camera.fovy:.6g}"/>'
        )
    mx, my, mz = _MOUNT_XYZ
    return f"""<mujoco model="baxter_right_arm">
<compiler angle="radian" eulerseq="XYZ" autolimits="true"/>
<option timestep="{physics_dt}" integrator="implicitfast" gravity="0 0 -9.81"/>
<statistic extent="1" center="0.8 -1 1"/>
<visual><quality shadowsize="0"/><global offwidth="256" offheight="256"/>
<map znear="{CAMERA_NEAR}" zfar="{CAMERA_FAR}"/></visual>
<worldbody>
<light name="top" pos="0 0 4" dir="0 0 -1" directional="true" castshadow="false"
 diffuse="0.8 0.8 0.8" ambient="0.3 0.3 0.3"/>
<geom name="floor" type="plane" size="8 8 0.1" rgba="0.4 0.4 0.38 1" contype="0"
 conaffinity="0"/>
<geom name="pedestal" type="box" pos="0 0 {TORSO_HEIGHT / 2:.6g}"
 size="0.18 0.18 {TORSO_HEIGHT / 2:.6g}" rgba="0.25 0.25 0.25 1" contype="0" conaffinity="0"/>
{cam}
<body name="torso" pos="0 0 {TORSO_HEIGHT}" gravcomp="1">
<geom type="box" size="0.15 0.2 0.1" pos="0 0 0.05" rgba="0.25 0.25 0.25 1" contype="0"
 conaffinity="0" mass="10"/>
<body name="right_arm_mount" pos="{mx} {my} {mz}" euler="0 0 {_MOUNT_YAW}" gravcomp="1">
{arm_tree}
</body>
</body>
{"".join(t for t, _ in bar_parts)}{extra_bodies}
</worldbody>
<actuator>
{arm_acts}
{"".join(a for _, a in bar_parts)}
</actuator>
</mujoco>
"""
