"""A simulated person, built in code: capsule segments on mocap bodies (thesis §4.2's subjects).

Twelve segments (torso, head, and per side thigh, shin, upper arm, forearm, hand) are mocap
bodies: MuJoCo moves them exactly where `pose()` puts them before every physics step, so the
person is kinematic and the arm's position servos are what gives way in a push. Only the two
hands collide (contype 0 / conaffinity 1, like the bars in dpm/robot/mjcf.py), so every contact
MuJoCo makes is an arm-palm contact and `Arm.contact` stays the simulator's contact truth. The
reaching palm is soft twice over: a compliant contact (`solref` / `solimp`) on a sprung palm
(`_palm`), a hand and a human arm rather than a steel rod, so peak forces stay at a push's
tens of newtons (the bars, dpm/robot/mjcf.py, reach hundreds).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SEGMENTS: tuple[str, ...] = (
    "torso",
    "head",
    "thigh_l",
    "thigh_r",
    "shin_l",
    "shin_r",
    "upper_arm_l",
    "upper_arm_r",
    "forearm_l",
    "forearm_r",
    "hand_l",
    "hand_r",
)
HANDS = ("hand_l", "hand_r")
HAND_RADIUS = 0.045  # m: a palm-sized sphere
PALM_MASS = 0.4  # kg


@dataclass(frozen=True)
class Build:
    """A subject's body dimensions (m) and clothing grey levels (0 black .. 1 white)."""

    stature: float
    girth: float  # torso radius
    hip_height: float
    thigh: float
    shin: float
    shoulder_height: float
    shoulder_half_width: float
    upper_arm: float
    forearm: float
    head_radius: float
    shirt: float
    trousers: float
    skin: float

    @property
    def reach(self) -> float:
        """Shoulder to hand centre with the arm straight."""
        return self.upper_arm + self.forearm


def _grey(g: float) -> str:
    return f"{g:.4g} {g:.4g} {g:.4g} 1"


def _palm(build: Build, contact: dict) -> str:
    """The reaching palm: a 0.4 kg sphere on three critically damped slide springs under its
    mocap target, so it is exactly where the plan puts it until the arm pushes back, and the arm
    meets a compliant human arm (`palm_stiffness`, N/m) rather than an immovable one."""
    k = float(contact["palm_stiffness"])
    b = 2.0 * np.sqrt(k * PALM_MASS)
    sr = " ".join(f"{x:.4g}" for x in contact["solref"])
    si = " ".join(f"{x:.4g}" for x in contact["solimp"])
    joints = "".join(
        f'<joint name="person_palm_{a}" type="slide" axis="{ax}" stiffness="{k:.6g}"'
        f' damping="{b:.6g}"/>'
        for a, ax in (("x", "1 0 0"), ("y", "0 1 0"), ("z", "0 0 1"))
    )
    return (
        f'<body name="person_palm" gravcomp="1">{joints}'
        f'<geom name="person_palm" type="sphere" size="{HAND_RADIUS}" mass="{PALM_MASS}"'
        f' rgba="{_grey(build.skin)}" contype="0" conaffinity="1" group="2" solref="{sr}"'
        f' solimp="{si}" condim="3" friction="0.6 0.005 0.0001"/></body>'
    )


def body_xml(build: Build, side: str, contact: dict) -> str:
    """The person's mocap bodies as MJCF worldbody elements (for `Arm(extra_bodies=...)`);
    only the reaching (`side`) palm collides."""
    radius = {
        "torso": build.girth,
        "thigh": 0.075 * build.stature / 1.75,
        "shin": 0.055 * build.stature / 1.75,
        "upper_arm": 0.045 * build.stature / 1.75,
        "forearm": 0.038 * build.stature / 1.75,
    }
    half = {
        "torso": 0.5 * (build.shoulder_height - build.hip_height),
        "thigh": 0.5 * build.thigh,
        "shin": 0.5 * build.shin,
        "upper_arm": 0.5 * build.upper_arm,
        "forearm": 0.5 * (build.forearm - HAND_RADIUS),
    }
    colour = {
        "torso": build.shirt,
        "upper_arm": build.shirt,
        "forearm": build.skin,
        "thigh": build.trousers,
        "shin": build.trousers,
    }
    ghost = 'contype="0" conaffinity="0" group="2"'
    parts = []
    for name in SEGMENTS:
        kind = name.rsplit("_", 1)[0] if name[-2:] in ("_l", "_r") else name
        open_ = f'<body name="person_{name}" mocap="true" pos="0 0 -5">'
        if kind == "head":
            geom = (
                f'<geom type="sphere" size="{build.head_radius:.4g}" rgba="{_grey(build.skin)}"'
                f" {ghost}/>"
            )
        elif name == f"hand_{side}":
            geom = _palm(build, contact)
        elif kind == "hand":
            geom = f'<geom type="sphere" size="{HAND_RADIUS}" rgba="{_grey(build.skin)}" {ghost}/>'
        else:
            geom = (
                f'<geom type="capsule" size="{radius[kind]:.4g} {half[kind]:.4g}"'
                f' rgba="{_grey(colour[kind])}" {ghost}/>'
            )
        parts.append(open_ + geom + "</body>")
    return "\n" + "\n".join(parts)


def _quat_z_to(v: np.ndarray) -> np.ndarray:
    """[..., 4] unit quaternions (w, x, y, z) turning +z onto the unit vectors v [..., 3]."""
    z = np.array([0.0, 0.0, 1.0])
    w = 1.0 + v[..., 2]
    axis = np.cross(np.broadcast_to(z, v.shape), v)
    q = np.concatenate([w[..., None], axis], axis=-1)
    flip = w < 1e-9  # v = -z: half a turn about x
    q[flip] = np.array([0.0, 1.0, 0.0, 0.0])
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def segment_pose(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mocap position and quaternion of a capsule from a to b ([..., 3] each)."""
    d = b - a
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.where(n > 1e-9, d / np.maximum(n, 1e-9), np.array([0.0, 0.0, 1.0]))
    return 0.5 * (a + b), _quat_z_to(u)


def elbow(shoulder: np.ndarray, hand: np.ndarray, l1: float, l2: float, out: np.ndarray):
    """Two-link inverse kinematics: the elbow for shoulder -> hand, bending down and `out`."""
    d = hand - shoulder
    dist = np.linalg.norm(d, axis=-1, keepdims=True)
    u = d / np.maximum(dist, 1e-9)
    dist = np.clip(dist, abs(l1 - l2) + 1e-6, l1 + l2 - 1e-6)
    a = (l1**2 - l2**2 + dist**2) / (2 * dist)
    h = np.sqrt(np.maximum(l1**2 - a**2, 0.0))
    bend = np.array([0.0, 0.0, -1.0]) + 0.5 * out
    w = bend - np.sum(bend * u, axis=-1, keepdims=True) * u
    w /= np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), 1e-9)
    return shoulder + a * u + h * w


def shoulder_point(build: Build, root: np.ndarray, heading: np.ndarray, side: str) -> np.ndarray:
    """The `side` ("l" / "r") shoulder [N, 3] of a person at root [N, 2] facing `heading`."""
    sign = 1.0 if side == "l" else -1.0
    left = np.stack([-np.sin(heading), np.cos(heading), np.zeros(len(root))], -1)
    base = np.concatenate([root, np.full((len(root), 1), build.shoulder_height - 0.04)], -1)
    return base + sign * build.shoulder_half_width * left


def rest_hand(build: Build, root: np.ndarray, heading: np.ndarray, side: str) -> np.ndarray:
    """Where the `side` hand hangs [N, 3] when the person stands still."""
    sign = 1.0 if side == "l" else -1.0
    left = np.stack([-np.sin(heading), np.cos(heading), np.zeros(len(root))], -1)
    arm_dir = np.array([0.0, 0.0, -1.0]) + 0.08 * sign * left
    arm_dir /= np.linalg.norm(arm_dir, axis=-1, keepdims=True)
    return shoulder_point(build, root, heading, side) + 0.97 * build.reach * arm_dir


def pose(
    build: Build,
    root: np.ndarray,
    heading: np.ndarray,
    swing: np.ndarray,
    side: str,
    palm: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Mocap positions [N, 12, 3] and quaternions [N, 12, 4] at N instants.

    root [N, 2]: the point between the feet on the floor; heading [N]: facing angle (rad);
    swing [N] in [-1, 1]: the gait's leg and free-arm swing; palm [N, 3]: the `side` hand's
    centre where the person reaches, NaN where it hangs and swings.
    """
    n = len(root)
    fwd = np.stack([np.cos(heading), np.sin(heading), np.zeros(n)], -1)
    left = np.stack([-np.sin(heading), np.cos(heading), np.zeros(n)], -1)
    up = np.array([0.0, 0.0, 1.0])
    base = np.concatenate([root, np.zeros((n, 1))], -1)
    swing = swing[:, None]
    pelvis = base + build.hip_height * up
    neck = base + build.shoulder_height * up
    pos, quat = np.empty((n, len(SEGMENTS), 3)), np.empty((n, len(SEGMENTS), 4))
    segs: dict[str, tuple[np.ndarray, np.ndarray]] = {"torso": (pelvis, neck)}
    head = neck + (build.head_radius + 0.06) * up
    for sd, sign in (("l", 1.0), ("r", -1.0)):
        s = sign * swing  # legs and arms of a side swing in opposition
        hip = pelvis + sign * 0.45 * build.girth * left
        thigh_dir = np.sin(0.4 * s) * fwd - np.cos(0.4 * s) * up
        knee = hip + build.thigh * thigh_dir
        flex = 0.5 * np.maximum(s, 0.0)
        shin_dir = np.sin(0.4 * s - flex) * fwd - np.cos(0.4 * s - flex) * up
        segs[f"thigh_{sd}"] = (hip, knee)
        segs[f"shin_{sd}"] = (knee, knee + build.shin * shin_dir)
        shoulder = shoulder_point(build, root, heading, sd)
        arm_dir = -np.sin(0.35 * s) * fwd - np.cos(0.35 * s) * up + 0.08 * sign * left
        arm_dir /= np.linalg.norm(arm_dir, axis=-1, keepdims=True)
        hand = shoulder + 0.97 * build.reach * arm_dir
        if sd == side:
            hand = np.where(np.isnan(palm), hand, palm)
        el = elbow(shoulder, hand, build.upper_arm, build.forearm, sign * left)
        segs[f"upper_arm_{sd}"] = (shoulder, el)
        wrist = hand + HAND_RADIUS * (el - hand) / np.maximum(
            np.linalg.norm(el - hand, axis=-1, keepdims=True), 1e-9
        )
        segs[f"forearm_{sd}"] = (el, wrist)
        segs[f"hand_{sd}"] = (hand, hand + up)
    segs["head"] = (head, head + up)
    for i, name in enumerate(SEGMENTS):
        p, q = segment_pose(*segs[name])
        if name in ("head", *HANDS):
            p = segs[name][0]
        pos[:, i], quat[:, i] = p, q
    return pos, quat
