"""One subject's session (thesis §4.2: ~3000 steps a person): the arm on its periodic policy,
the person posed before every physics step, the bar experiment's camera and contact truth.

The scene is the bar experiment's arm (dpm/simulate/scene.py) without bars, plus the person's
mocap bodies (dpm/hri/body.py), seen by HRI_CAMERA; frames come from dpm/simulate/episode.py's
Camera, so depth and grayscale are rendered as for the bars. States may carry measurement noise:
N(0, state_noise^2) on every state component, drawn from the subject's own noise seed.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from dpm.config import derive_seed
from dpm.hri.body import SEGMENTS, body_xml, pose
from dpm.hri.nominal import NominalArm
from dpm.hri.plan import Interaction, Person, plan_interactions
from dpm.hri.privileged import Recorder
from dpm.hri.subjects import Subject, draw_subject
from dpm.robot import CONTROL_DT, PHYSICS_DT, SUBSTEPS, Arm, CameraSpec
from dpm.robot.mjcf import CAMERA_FAR, CAMERA_NEAR
from dpm.simulate.episode import Camera
from dpm.simulate.policy import policy_actions


def camera_spec(params: dict[str, Any]) -> CameraSpec:
    """The HRI camera (`hri.camera`): the robot's own view of the space in front of it."""
    cam = params["camera"]
    return CameraSpec(eye=tuple(cam["eye"]), target=tuple(cam["target"]), fovy=float(cam["fovy"]))


PLAN_KEYS = ("t_contact", "t_div", "t_reach", "t_release", "t_back")


def subject_plan(
    params: dict[str, Any], seed: int, index: int, nominal: NominalArm
) -> tuple[Subject, list[Interaction]]:
    subject = draw_subject(params["people"], seed, index)
    rng = np.random.default_rng(derive_seed(seed, "hri", "plan", index))
    duration = params["steps"] * CONTROL_DT
    return subject, plan_interactions(subject, params, duration, nominal, rng)


def run_session(
    subject: Subject,
    plan: list[Interaction],
    params: dict[str, Any],
    nominal: NominalArm,
    steps: int,
    render: bool = True,
) -> dict[str, np.ndarray]:
    """States, actions, frames, contact truth and the privileged state (dpm/hri/privileged.py)
    of `steps` control steps (no leading E axis)."""
    arm = Arm(
        camera=camera_spec(params),
        extra_bodies=body_xml(subject.build, subject.side, params["contact"]),
    )
    m, d = arm.model, arm.data
    if params["arm_grey"] is not None:  # the arm's links and gripper
        m.geom_rgba[m.geom_contype == 1, :3] = params["arm_grey"]
    mocap = np.array([m.body_mocapid[m.body(f"person_{n}").id] for n in SEGMENTS])
    person = Person(subject, plan, nominal)
    camera = Camera(arm, params["resolution"]) if render else None

    def poses(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        root, heading, swing, palm = person.state(t)
        return pose(subject.build, root, heading, swing, subject.side, palm)

    actions = policy_actions(steps)
    state = arm.reset()
    p0, q0 = poses(np.zeros(1))
    d.mocap_pos[mocap], d.mocap_quat[mocap] = p0[0], q0[0]
    mujoco.mj_forward(m, d)
    recorder = Recorder(m, d, params["resolution"])
    out: dict[str, list[Any]] = {k: [] for k in ("states", "depth", "frame", "contact", "force")}
    try:
        for t in range(steps):
            out["states"].append(state)
            recorder.record()
            if camera is not None:
                depth, gray = camera.shoot()
                out["depth"].append(depth)
                out["frame"].append(gray)
            times = (t * SUBSTEPS + np.arange(SUBSTEPS)) * PHYSICS_DT
            pos, quat = poses(times)

            def place(k: int, pos: np.ndarray = pos, quat: np.ndarray = quat) -> None:
                d.mocap_pos[mocap] = pos[k]
                d.mocap_quat[mocap] = quat[k]

            state = arm.step(actions[t], substep=place)
            out["contact"].append(arm.contact)
            out["force"].append(arm.contact_force)
    finally:
        if camera is not None:
            camera.close()
    ep = {
        "states": np.asarray(out["states"], np.float64),
        "actions": actions.astype(np.float32),
        "contact": np.asarray(out["contact"], bool),
        "contact_force": np.asarray(out["force"], np.float32),
    }
    ep.update(recorder.arrays())
    if camera is not None:
        ep["depth"] = np.asarray(out["depth"], np.float16)
        ep["frame"] = np.asarray(out["frame"], np.uint8)
    return ep


def plan_arrays(plan: list[Interaction], size: int) -> dict[str, np.ndarray]:
    """Per-interaction times (s), padded with NaN / False to `size` interactions."""
    out = {f"plan_{k}": np.full(size, np.nan) for k in PLAN_KEYS}
    out["plan_feint"] = np.zeros(size, bool)
    for i, it in enumerate(plan):
        for k in PLAN_KEYS:
            out[f"plan_{k}"][i] = getattr(it, k)
        out["plan_feint"][i] = it.feint
    return out


def simulate_subject(
    params: dict[str, Any], seed: int, index: int, render: bool = True
) -> dict[str, np.ndarray]:
    """Subject `index`'s session as the arrays of results/hri/subjects/{name}.npz ([1, T, ...])."""
    nominal = NominalArm()
    subject, plan = subject_plan(params, seed, index, nominal)
    ep = run_session(subject, plan, params, nominal, params["steps"], render)
    noise = params["state_noise"]
    if noise > 0:
        rng = np.random.default_rng(derive_seed(seed, "hri", "noise", index))
        ep["states"] = ep["states"] + rng.normal(0.0, noise, ep["states"].shape)
    ep["states"] = ep["states"].astype(np.float32)
    arrays = {k: v[None] for k, v in ep.items()}
    arrays.update({k: v[None] for k, v in plan_arrays(plan, max(len(plan), 1)).items()})
    arrays.update(
        subject=np.array([subject.name]),
        scenario=np.array("hri"),
        seed=np.array(seed, np.int64),
        rate_hz=np.array(1.0 / CONTROL_DT),
        camera_near=np.array(CAMERA_NEAR),
        camera_far=np.array(CAMERA_FAR),
    )
    return arrays
