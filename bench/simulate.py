"""Simulation throughput: physics + both renders against the physics-only and render-only limits.

The limit of a pipeline that does both in one thread is 1 / (1/physics_fps + 1/render_fps); the
stage's efficiency is its measured fps over that limit (goal: >= 80 %). Render-only
replays the physics run's poses (qpos set + mj_kinematics, microseconds) and shoots both images
(grayscale + depth) exactly as the stage does, so it measures rendering and its conversions.
"""

from __future__ import annotations

import os
import time
from typing import Any

import mujoco
import numpy as np

from dpm.config import defaults, derive_seed
from dpm.robot import Arm
from dpm.simulate.episode import Camera, run_episode
from dpm.simulate.scene import scenario_arm

SPEED = {"mean": 1.2, "std": 0.35, "corr": 0.9}


def _physics(arm: Arm, dirs: list[int], steps: int, seed: int) -> tuple[float, np.ndarray]:
    """fps of the physics alone (one episode, no camera) and the qpos of every step."""
    qpos = []
    step = arm.step

    def recording_step(action: np.ndarray) -> np.ndarray:
        qpos.append(arm.data.qpos.copy())
        return step(action)

    arm.step = recording_step  # type: ignore[method-assign]
    try:
        clock = _Clock()
        run_episode(arm, None, dirs, steps, [SPEED] * len(dirs), seed)
        return clock.fps(steps), np.asarray(qpos)
    finally:
        del arm.step


def _render(arm: Arm, cam: Camera, qpos: np.ndarray) -> tuple[float, float]:
    clock = _Clock()
    for q in qpos:
        arm.data.qpos[:] = q
        mujoco.mj_kinematics(arm.model, arm.data)
        cam.shoot()
    return clock.fps(len(qpos))


def _full(arm: Arm, cam: Camera, dirs: list[int], steps: int, seed: int) -> tuple[float, float]:
    clock = _Clock()
    run_episode(arm, cam, dirs, steps, [SPEED] * len(dirs), seed)
    return clock.fps(steps)


class _Clock:
    """Wall time and this process's CPU time (all its threads: Mesa's llvmpipe renders in
    worker threads). On a shared machine CPU time is the steadier measure of the work."""

    def __init__(self) -> None:
        self.wall, self.cpu = time.perf_counter(), time.process_time()

    def fps(self, frames: int) -> tuple[float, float]:
        wall = time.perf_counter() - self.wall
        cpu = time.process_time() - self.cpu
        return frames / wall, frames / cpu


def measure(
    scenario: str = "bar1_cw", resolution: int = 32, steps: int = 100, rounds: int = 3
) -> dict[str, Any]:
    """Interleaved rounds (load from other processes hits all three alike); medians reported."""
    arm, dirs = scenario_arm(defaults()["scenarios"][scenario])
    cam = Camera(arm, resolution)  # one GL context for all (its creation is not measured)
    raw: dict[str, list[tuple[float, float]]] = {"physics": [], "render": [], "simulate": []}
    try:
        for _ in range(5):  # warm-up: the first frames compile shaders / fill caches
            cam.shoot()
        for r in range(rounds):
            seed = derive_seed(0, "bench", "simulate", r)
            p, qpos = _physics(arm, dirs, steps, seed)
            raw["physics"].append(p)
            raw["render"].append(_render(arm, cam, qpos))
            raw["simulate"].append(_full(arm, cam, dirs, steps, seed))
    finally:
        cam.close()
    out: dict[str, Any] = {
        "scenario": scenario,
        "resolution": resolution,
        "steps_per_round": steps,
        "rounds": rounds,
        "llvmpipe_threads": os.environ.get("LP_NUM_THREADS", "default"),
    }
    for i, clock in enumerate(("wall", "cpu")):
        p, q, f = (float(np.median([v[i] for v in raw[k]])) for k in raw)
        limit = 1.0 / (1.0 / p + 1.0 / q)
        out[clock] = {
            "physics_fps": p,
            "render_fps": q,
            "limit_fps": limit,
            "simulate_fps": f,
            "efficiency": f / limit,
        }
    out["raw"] = raw
    return out
