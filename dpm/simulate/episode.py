"""One scenario split: episodes of the periodic policy with rotating bars, frames and contacts.

Bar speed (§4.1: "the rod is not moving in constant angular velocity"): each bar's speed is
mean * clip(1 + x_t, 0.3, 2) with x_t an AR(1) (Ornstein-Uhlenbeck) process per control step,
x_t+1 = rho x_t + sqrt(1 - rho^2) std eps; its sign is the bar's direction. Seeds come from
derive_seed(seed, "simulate", scenario, split, episode), so every episode is reproducible alone.

Policy (`simulate.policy`): `constant` (the default, the key left out) runs the periodic policy
in every episode; `varied` interrupts it with random hold / retract / reverse maneuvers
(maneuvers.py), drawn from derive_seed(seed, "simulate", scenario, split, episode, "maneuvers")
so an episode's bars are the same under both policies. Varied episodes also record `maneuver`
[E, T] int8 (maneuvers.CODES: what produces a_t) and `task_phase` [E, T] float32 (the task's
clock at s_t, in control steps: t under the constant policy; task progress is its share of
that).
"""

from __future__ import annotations

import sys
from typing import Any

import mujoco
import numpy as np
from tqdm import tqdm

from dpm.config import derive_seed
from dpm.robot import CONTROL_DT, Arm
from dpm.robot.mjcf import CAMERA_FAR, CAMERA_NEAR
from dpm.scenarios import episodes as split_episodes
from dpm.simulate.maneuvers import spec_from_params, varied_plan
from dpm.simulate.policy import policy_actions
from dpm.simulate.scene import scenario_arm


class Camera:
    """Depth (metres, float16) and grayscale (uint8) images of the fixed scene camera."""

    def __init__(self, arm: Arm, resolution: int) -> None:
        self.renderer = mujoco.Renderer(arm.model, resolution, resolution)
        flags = self.renderer.scene.flags
        # No shadows or reflections: 10x faster on Mesa's software GL and no cues
        # that a real depth camera would not have.
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        self.option = mujoco.MjvOption()
        self.arm = arm

    def shoot(self) -> tuple[np.ndarray, np.ndarray]:
        r = self.renderer
        r.update_scene(self.arm.data, camera="scene", scene_option=self.option)
        rgb = r.render()
        r.enable_depth_rendering()
        depth = r.render()
        r.disable_depth_rendering()
        # integer luma (ITU-R 601 weights / 256): exact, so reruns give the same bytes
        gray = (rgb.astype(np.uint16) @ np.array([77, 150, 29], np.uint16)) >> 8
        depth = np.clip(depth, CAMERA_NEAR, CAMERA_FAR)
        return depth.astype(np.float16), gray.astype(np.uint8)

    def close(self) -> None:
        self.renderer.close()


def bar_speeds(
    rng: np.random.Generator, steps: int, dirs: list[int], speeds: list[dict]
) -> np.ndarray:
    """[steps, n_bars] angular velocity commands (rad/s about +z): clockwise -> negative.
    Each bar's speed process (mean, std, corr) is its own; their noise is drawn together."""
    rho, std, mean = (np.array([sp[k] for sp in speeds]) for k in ("corr", "std", "mean"))
    x = rng.normal(0.0, std, len(dirs))
    out = np.empty((steps, len(dirs)))
    for t in range(steps):
        out[t] = -np.asarray(dirs) * mean * np.clip(1.0 + x, 0.3, 2.0)
        x = rho * x + np.sqrt(1.0 - rho**2) * std * rng.normal(size=len(dirs))
    return out


def start_angles(arm: Arm, rng: np.random.Generator) -> np.ndarray:
    """Random bar angles that do not start inside the arm."""
    for _ in range(100):
        angles = rng.uniform(-np.pi, np.pi, len(arm.bars))
        arm.reset(bar_angles=angles)
        if arm.data.ncon == 0:
            return angles
    raise RuntimeError("no collision-free start angle for the bars")


def run_episode(
    arm: Arm,
    camera: Camera | None,
    dirs: list[int],
    steps: int,
    speeds: list[dict],
    seed: int,
    actions: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """One episode; `actions` [steps, 7] (default: the periodic policy's) from HOME."""
    rng = np.random.default_rng(seed)
    omega = bar_speeds(rng, steps, dirs, speeds)
    angles = start_angles(arm, rng)
    state = arm.reset(bar_angles=angles, bar_speeds=omega[0])  # at speed: no spin-up
    if actions is None:
        actions = policy_actions(steps)
    out: dict[str, list[Any]] = {k: [] for k in ("states", "depth", "frame", "contact", "force")}
    for t in range(steps):
        out["states"].append(state)
        if camera is not None:
            depth, gray = camera.shoot()
            out["depth"].append(depth)
            out["frame"].append(gray)
        arm.set_bar_speeds(omega[t])
        state = arm.step(actions[t])
        out["contact"].append(arm.contact)
        out["force"].append(arm.contact_force)
    ep = {
        "states": np.asarray(out["states"], np.float32),
        "actions": actions.astype(np.float32),
        "contact": np.asarray(out["contact"], bool),
        "contact_force": np.asarray(out["force"], np.float32),
        "bar_speed": omega.astype(np.float32),
    }
    if camera is not None:
        ep["depth"] = np.asarray(out["depth"], np.float16)
        ep["frame"] = np.asarray(out["frame"], np.uint8)
    return ep


def simulate(
    params: dict, scenario: str, split: str, seed: int, render: bool = True
) -> dict[str, np.ndarray]:
    """All episodes of one scenario split, as the arrays of `{scenario}/{split}.npz`;
    params["scenario"] is its definition (config `scenarios:`)."""
    definition = params["scenario"]
    n_episodes = split_episodes(definition, params["episodes"], split)
    speeds = [b.get("speed", params["bar_speed"]) for b in definition["bars"]]
    varied = params.get("policy", "constant") == "varied"
    spec = spec_from_params(params) if varied else None  # its errors before any episode runs
    arm, dirs = scenario_arm(definition)
    camera = Camera(arm, params["resolution"]) if render else None
    episodes = []
    bar = tqdm(
        range(n_episodes), desc=f"simulate {scenario}/{split}", disable=not sys.stderr.isatty()
    )
    try:
        for e in bar:
            ep_seed = derive_seed(seed, "simulate", scenario, split, e)
            if spec is None:
                episodes.append(run_episode(arm, camera, dirs, params["steps"], speeds, ep_seed))
                continue
            m_seed = derive_seed(seed, "simulate", scenario, split, e, "maneuvers")
            rng = np.random.default_rng(m_seed)
            actions, codes, phases = varied_plan(rng, params["steps"], spec)
            ep = run_episode(arm, camera, dirs, params["steps"], speeds, ep_seed, actions)
            episodes.append({**ep, "maneuver": codes, "task_phase": phases.astype(np.float32)})
    finally:
        if camera is not None:
            camera.close()
    arrays = {k: np.stack([ep[k] for ep in episodes]) for k in episodes[0]}
    arrays.update(
        scenario=np.array(scenario),
        seed=np.array(seed, np.int64),
        rate_hz=np.array(1.0 / CONTROL_DT),
        camera_near=np.array(CAMERA_NEAR),
        camera_far=np.array(CAMERA_FAR),
    )
    return arrays
