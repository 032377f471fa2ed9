"""The arm as a 5 Hz controlled system: s_t in R^28, a_t in R^7 (change of joint targets, rad).

One control step (0.2 s, thesis §4: 5 Hz) is 100 physics steps of 2 ms. Within a step the joint
targets ramp linearly from their old to their new value, as a robot's position interface
interpolates a command; the position servos (Baxter's effort limits) track the ramp.

State (§3.1 "Data Collection"): joint angles, velocities, accelerations (7 each) and the
end-effector pose (position 3 + unit quaternion w, x, y, z). The acceleration is the mean over
the last 10 ms of the step (a filtered finite difference, as a robot would measure it), which
is steadier than MuJoCo's instantaneous qacc but still shows a push while it lasts.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from dpm.robot.mjcf import JOINT_LIMITS, JOINT_NAMES, BarSpec, CameraSpec, build_mjcf

CONTROL_DT = 0.2
PHYSICS_DT = 0.002
SUBSTEPS = round(CONTROL_DT / PHYSICS_DT)
_ACC_WINDOW = 5  # physics steps over which the reported acceleration is averaged
STATE_DIM = 28
ACTION_DIM = 7
# The posture the periodic policy and the babbling circle around (rad): Baxter's "neutral"
# with the elbow bent, hand in front of the body.
HOME = np.array([0.0, -0.55, 0.0, 1.0, 0.0, 1.0, 0.0])
# Targets never come closer than this to a joint limit (no slamming into the end stops).
LIMIT_MARGIN = 0.1
TARGET_LOW = JOINT_LIMITS[:, 0] + LIMIT_MARGIN
TARGET_HIGH = JOINT_LIMITS[:, 1] - LIMIT_MARGIN


class Arm:
    """MuJoCo model + data of the arm (and optional bars), stepped at 5 Hz.

    After each `step`, `contact` says whether any arm-bar contact existed during the step and
    `contact_force` is the largest normal force (N) seen in it.
    """

    def __init__(
        self,
        bars: tuple[BarSpec, ...] = (),
        camera: CameraSpec | None = None,
        extra_bodies: str = "",
    ) -> None:
        self.bars = tuple(bars)
        self.xml = build_mjcf(self.bars, camera, physics_dt=PHYSICS_DT, extra_bodies=extra_bodies)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self._q = np.array([self.model.joint(j).qposadr[0] for j in JOINT_NAMES])
        self._v = np.array([self.model.joint(j).dofadr[0] for j in JOINT_NAMES])
        self._act = np.array([self.model.actuator(j).id for j in JOINT_NAMES])
        # The arm's ctrl entries as one writable view (mjcf.py declares its actuators first, in
        # JOINT_NAMES order): a slice write per physics step instead of a fancy-index one.
        assert (self._act == np.arange(self._act[0], self._act[0] + len(JOINT_NAMES))).all()
        self._arm_ctrl = self.data.ctrl[self._act[0] : self._act[0] + len(JOINT_NAMES)]
        self._bar_q = np.array(
            [self.model.joint(f"bar{i + 1}").qposadr[0] for i in range(len(self.bars))], int
        )
        self._bar_dof = np.array(
            [self.model.joint(f"bar{i + 1}").dofadr[0] for i in range(len(self.bars))], int
        )
        self._bar_act = np.array(
            [self.model.actuator(f"bar{i + 1}").id for i in range(len(self.bars))], int
        )
        self._ee = self.model.site("ee").id
        self._align_ee_frame()
        self._arm_bodies = {
            self.model.body(n).id
            for n in (
                "upper_shoulder",
                "lower_shoulder",
                "upper_elbow",
                "lower_elbow",
                "upper_forearm",
                "lower_forearm",
                "wrist",
                "hand",
            )
        }
        self._force = np.zeros(6)
        self.target = HOME.copy()
        self.contact = False
        self.contact_force = 0.0

    def _align_ee_frame(self) -> None:
        """Orient the end-effector site so its world orientation at HOME is the identity.

        The pose quaternion then stays near (1, 0, 0, 0) over the workspace, far from the w = 0
        boundary where the q / -q sign convention would flip it discontinuously.
        """
        d = self.data
        d.qpos[self._q] = HOME
        mujoco.mj_kinematics(self.model, d)
        hand = self.model.site_bodyid[self._ee]
        q_hand = np.empty(4)
        mujoco.mju_mat2Quat(q_hand, d.xmat[hand])
        inv = np.empty(4)
        mujoco.mju_negQuat(inv, q_hand)
        self.model.site_quat[self._ee] = inv
        self.model.site_sameframe[self._ee] = 0  # the compiler had marked it "same as body"
        mujoco.mj_resetData(self.model, d)

    def body_id(self, name: str) -> int:
        return int(self.model.body(name).id)

    def reset(
        self,
        qpos: np.ndarray | None = None,
        bar_angles: np.ndarray | None = None,
        bar_speeds: np.ndarray | None = None,
    ) -> np.ndarray:
        """Put the arm at rest at `qpos` (default HOME) with its targets there; return s_0.

        Bars start at `bar_angles` (rad) turning at `bar_speeds` (rad/s, also their command).
        """
        mujoco.mj_resetData(self.model, self.data)
        q = HOME if qpos is None else np.asarray(qpos, float)
        self.target = np.clip(q, TARGET_LOW, TARGET_HIGH)
        self.data.qpos[self._q] = self.target
        self.data.ctrl[self._act] = self.target
        if bar_angles is not None:
            self.data.qpos[self._bar_q] = bar_angles
        if bar_speeds is not None:
            self.data.qvel[self._bar_dof] = bar_speeds
            self.data.ctrl[self._bar_act] = bar_speeds
        mujoco.mj_forward(self.model, self.data)
        self._acc = np.zeros(7)
        self.contact = False
        self.contact_force = 0.0
        return self.state()

    def set_bar_speeds(self, omega: np.ndarray) -> None:
        """Angular velocity commands of the bars (rad/s about +z; clockwise from above is < 0)."""
        self.data.ctrl[self._bar_act] = omega

    def bar_angles(self) -> np.ndarray:
        return self.data.qpos[self._bar_q].copy()

    def step(
        self, action: np.ndarray, substep: Callable[[int], None] | None = None
    ) -> np.ndarray:
        """Apply a_t (change of joint targets, rad) over 0.2 s; return s_t+1.

        Targets are clipped to the limits less LIMIT_MARGIN; `self.applied` is the action that
        was actually applied after clipping. `substep(k)`, if given, runs before physics step
        k = 0 .. SUBSTEPS-1 (the HRI experiment poses its mocap person there).
        """
        a = np.asarray(action, float).reshape(7)
        old = self.target
        new = np.clip(old + a, TARGET_LOW, TARGET_HIGH)
        self.applied = new - old
        self.target = new
        m, d = self.model, self.data
        contact, fmax = False, 0.0
        v_hist = None
        # The targets ramp linearly over the control step: the same float ops per element as
        # old + (new - old) * (k / SUBSTEPS) step by step, so the same bytes, computed at once.
        ramp = old + (new - old) * (np.arange(1, SUBSTEPS + 1) / SUBSTEPS)[:, None]
        for k in range(1, SUBSTEPS + 1):
            self._arm_ctrl[:] = ramp[k - 1]
            if substep is not None:
                substep(k - 1)
            if k == SUBSTEPS - _ACC_WINDOW + 1:
                v_hist = d.qvel[self._v].copy()
            mujoco.mj_step(m, d)
            if d.ncon:  # only arm-bar (or arm-hand) pairs collide (mjcf.py's collision filter)
                contact = True
                for i in range(d.ncon):
                    mujoco.mj_contactForce(m, d, i, self._force)
                    fmax = max(fmax, float(self._force[0]))
        assert v_hist is not None
        self._acc = (d.qvel[self._v] - v_hist) / (_ACC_WINDOW * PHYSICS_DT)
        self.contact = contact
        self.contact_force = fmax
        return self.state()

    def state(self) -> np.ndarray:
        """s_t = [theta, theta_dot, theta_ddot, ee position, ee quaternion (w >= 0)]."""
        d = self.data
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[self._ee])
        quat /= np.linalg.norm(quat)
        if quat[0] < 0:  # q and -q are the same rotation: keep one hemisphere
            quat = -quat
        return np.concatenate(
            [d.qpos[self._q], d.qvel[self._v], self._acc, d.site_xpos[self._ee], quat]
        ).astype(np.float64)
