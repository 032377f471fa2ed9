"""Stage simulate (§4.1): contacts, frames, depth, determinism, the CLI. Real MuJoCo and EGL."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dpm import cli
from dpm.config import defaults
from dpm.io import load_npz
from dpm.robot.mjcf import CAMERA_FAR, CAMERA_NEAR
from dpm.simulate import nominal_rollout, policy_actions, simulate
from dpm.simulate.episode import Camera
from dpm.simulate.scene import scenario_arm

SPEED = {"mean": 1.2, "std": 0.35, "corr": 0.9}


def params(res: int = 16, steps: int = 30, test: int = 1, scenario: str = "bar1_cw") -> dict:
    """`dpm simulate`'s params: the simulate keys and one scenario of config.yaml."""
    return {
        "resolution": res,
        "steps": steps,
        "episodes": {"train": 1, "val": 1, "test": test},
        "bar_speed": SPEED,
        "scenario": {"slug": scenario, **defaults()["scenarios"][scenario]},
    }


@pytest.fixture(scope="module")
def physics() -> dict[str, np.ndarray]:
    """bar1_cw at the quick profile's episode length, physics only (no frames): fast."""
    return simulate(params(steps=200, test=3), "bar1_cw", "test", seed=0, render=False)


def test_contacts_on_3_to_30_percent_of_steps_in_distinct_events(physics) -> None:
    c = physics["contact"]
    assert 0.03 <= c.mean() <= 0.30
    onsets = np.diff(c.astype(int), axis=1) == 1
    assert np.all(onsets.sum(1) >= 2)  # several separate hits per 40 s episode
    assert np.all(physics["contact_force"][c] > 0) and np.all(physics["contact_force"][~c] == 0)


def test_contact_steps_show_in_the_states(physics) -> None:
    nominal, actions = nominal_rollout(200)
    np.testing.assert_allclose(physics["actions"][0], actions, atol=1e-6)
    c = physics["contact"]
    # velocity deviation from the undisturbed policy in s_t+1, for each step t
    dev = np.linalg.norm(physics["states"][:, 1:, 7:14] - nominal[None, 1:200, 7:14], axis=-1)
    before = np.cumsum(c, axis=1)[:, :-1] == 0  # steps before the first contact of an episode
    assert dev[before].max() < 1e-3  # without contact the arm follows the policy exactly
    assert np.median(dev[c[:, :-1]]) > 0.3  # rad/s: a push, clearly beyond that


def test_bars_turn_in_their_direction_at_a_varying_speed() -> None:
    for scenario, signs in (("bar1_cw", [-1]), ("bar2_ccw_cw", [1, -1])):
        out = simulate(params(steps=40, scenario=scenario), scenario, "test", seed=3, render=False)
        w = out["bar_speed"][0]
        assert w.shape == (40, len(signs))
        np.testing.assert_array_equal(np.sign(w), np.broadcast_to(signs, w.shape))
        assert np.all(w.std(0) > 0.05)  # not a constant angular velocity


def test_frames_change_arm_and_bar_visible_depth_in_metres() -> None:
    import mujoco  # after dpm, which selects headless EGL before mujoco loads

    out = simulate(params(res=32, steps=25, scenario="bar2_cw_ccw"), "bar2_cw_ccw", "test", seed=0)
    depth, frame = out["depth"][0], out["frame"][0]
    assert depth.shape == (25, 32, 32) and depth.dtype == np.float16
    assert frame.shape == (25, 32, 32) and frame.dtype == np.uint8
    assert np.all(depth >= CAMERA_NEAR) and np.all(depth <= CAMERA_FAR)
    assert 1.5 < float(depth.min()) < 3.5  # the arm, about 2-3 m below the camera
    assert np.mean(frame[0] != frame[10]) > 0.01 and np.mean(depth[0] != depth[10]) > 0.01
    # segmentation: every frame shows pixels of the arm and of each bar
    arm, _ = scenario_arm(defaults()["scenarios"]["bar2_cw_ccw"])
    cam = Camera(arm, 32)
    arm_geoms = set(np.flatnonzero(arm.model.geom_contype == 1))
    bar_bodies = {arm.body_id("bar1"), arm.body_id("bar2")}
    cam.renderer.enable_segmentation_rendering()
    arm.reset(bar_angles=np.array([0.5, 2.0]))
    for t, a in enumerate(policy_actions(25)):
        cam.renderer.update_scene(arm.data, camera="scene")
        seg = cam.renderer.render()
        ids = seg[..., 0][seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM]
        assert np.isin(ids, list(arm_geoms)).sum() >= 5, t
        for b in bar_bodies:
            assert (arm.model.geom_bodyid[ids] == b).sum() >= 2, (t, b)
        arm.set_bar_speeds(np.array([-1.2, 1.2]))
        arm.step(a)
    cam.close()


def test_same_seed_same_bytes_other_seed_other_episodes(tmp_path) -> None:
    def run(seed: int, name: str) -> bytes:
        out = tmp_path / name
        argv = [
            "simulate",
            "--params",
            json.dumps(params(steps=15)),
            "--seed",
            str(seed),
            "--scenario",
            "bar1_cw",
            "--split",
            "val",
            "--out",
            str(out),
        ]
        assert cli.main(argv) == 0
        return out.read_bytes()

    a, b, c = run(0, "a.npz"), run(0, "b.npz"), run(1, "c.npz")
    assert a == b and a != c
    fig = tmp_path / "scene.png"
    argv = [
        "simulate",
        "--params",
        json.dumps(params(steps=15)),
        "--seed",
        "0",
        "--scenario",
        "bar1_cw",
        "--split",
        "test",
        "--out",
        str(tmp_path / "t.npz"),
        "--figure",
        str(fig),
    ]
    assert cli.main(argv) == 0
    assert fig.stat().st_size > 1000 and (tmp_path / "scene.png.prov.json").is_file()
    data = load_npz(
        tmp_path / "a.npz",
        {
            "states": ("E", "T", 28),
            "actions": ("E", "T", 7),
            "depth": ("E", "T", 16, 16),
            "frame": ("E", "T", 16, 16),
            "contact": ("E", "T"),
            "contact_force": ("E", "T"),
        },
    )
    assert str(data["scenario"]) == "bar1_cw" and float(data["rate_hz"]) == 5.0
    assert data["states"].dtype == np.float32 and data["contact"].dtype == bool
    other = load_npz(tmp_path / "c.npz")
    assert not np.array_equal(data["bar_speed"], other["bar_speed"])
    prov = json.loads((tmp_path / "a.npz.prov.json").read_text())
    assert prov["stage"] == "simulate" and prov["seeds"] == {"seed": 0}


def test_help_and_bad_input_fail_with_one_line(tmp_path, capsys) -> None:
    res = subprocess.run(
        [sys.executable, "-m", "dpm.cli", "simulate", "--help"], capture_output=True, text=True
    )
    assert res.returncode == 0 and "--scenario" in res.stdout
    base = ["--seed", "0", "--out", str(tmp_path / "x.npz")]
    cases = [
        (
            ["--params", json.dumps(params(res=8)), "--scenario", "bar1_cw", "--split", "test"],
            "simulate.resolution",
        ),
        (
            [
                "--params",
                json.dumps({**params(), "bar_speed": {**SPEED, "corr": 1.0}}),
                "--scenario",
                "bar1_cw",
                "--split",
                "test",
            ],
            "simulate.bar_speed.corr",
        ),
        (["--params", json.dumps(params()), "--scenario", "bar3", "--split", "test"], "--scenario"),
        (
            [
                "--params",
                json.dumps(params(scenario="bar1_ccw")),
                "--scenario",
                "bar1_ccw",
                "--split",
                "train",
            ],
            "--split",
        ),
    ]
    for extra, key in cases:
        assert cli.main(["simulate", *extra, *base]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and key in err[0], err
    assert not (tmp_path / "x.npz").exists()
