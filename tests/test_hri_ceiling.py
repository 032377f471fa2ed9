"""The HRI experiment's privileged state, protocol, visibility and ideal observer (the ceiling)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
from test_hri import nominal, session, tiny_params

from dpm import metrics
from dpm.hri.ceiling import VARIANTS, fit_predict, samples
from dpm.hri.episode import subject_plan
from dpm.hri.privileged import PRIVILEGED, Recorder
from dpm.hri.visibility import PALM_PX_GOAL, visibility_table
from dpm.io import save_npz
from dpm.robot import CONTROL_DT

SHAPES = {"palm_pos": 3, "palm_vel": 3, "body_pos": 3, "body_vel": 3}


def test_every_subject_file_carries_the_privileged_state() -> None:
    """Named arrays of one value (or 3-vector) a step; the palm's clearance by mj_geomDistance
    is at most its press depth (negative) at contact and positive away from it."""
    subject, _, ep = session(0)
    steps = tiny_params()["steps"]
    for key in PRIVILEGED:
        want = (steps, SHAPES[key]) if key in SHAPES else (steps,)
        assert ep[key].shape == want and ep[key].dtype == np.float32, key
    contact = ep["contact"]
    assert contact.any()
    assert ep["palm_clearance"][contact].min() < 0.005
    assert ep["palm_clearance"][~contact].max() > 0.2
    assert (ep["palm_px"] > 0).all()
    shares = ep["palm_visible"] * 5  # five rays: 0, 1/5, .., 1
    assert np.allclose(shares, np.round(shares), atol=1e-5)
    # the velocities are the positions' backward differences
    d = np.diff(ep["body_pos"], axis=0) / CONTROL_DT
    assert np.allclose(ep["body_vel"][1:], d, atol=1e-4)


def _plans(steps: int = 1500, n: int = 8) -> list:
    params = copy.deepcopy(tiny_params())
    params["steps"] = steps
    return [it for i in range(n) for it in subject_plan(params, 0, i, nominal())[1]]


def test_the_reach_starts_on_arrival_and_the_wait_comes_before_the_walk() -> None:
    """§4.2: one movement, walk in, lift the hand, touch: no standing still between arriving and
    reaching; the random wait (which spreads contacts over the arm's phase) lies between the
    previous interaction's end and this one's walk."""
    idle = tiny_params()["timing"]["idle_s"][0]
    plan = _plans()
    assert len(plan) > 60
    for it in plan:
        assert abs(it.t_reach - it.t_arrive) < 1e-9
        assert it.t_walk - it.t0 >= idle - 1e-9
        assert it.t_arrive > it.t_walk


def test_feints_are_40_to_50_percent_and_turn_back_in_the_approach_or_the_reach() -> None:
    plan = _plans()
    feints = [it for it in plan if it.feint]
    assert 0.35 <= len(feints) / len(plan) <= 0.55
    walk = [it for it in feints if it.walk_feint]
    assert walk and len(walk) < len(feints)  # both kinds occur
    from dpm.hri.plan import Person
    from dpm.hri.subjects import draw_subject

    person = Person(draw_subject(tiny_params()["people"], 0, 0), walk[:1], nominal())
    it = walk[0]
    t = np.array([it.t_stop, it.t_stop + 0.01])
    root, _, _, palm = person.state(t)
    # stops short of its stand spot, the hand never lifted
    assert np.linalg.norm(root[0] - np.asarray(it.p_stand)) > 0.02
    assert np.isnan(palm).all()


def _occluder_scene(blocked: bool) -> tuple[mujoco.MjModel, mujoco.MjData]:
    wall = '<geom type="box" pos="1 0 1" size="0.02 0.3 0.3" contype="1" conaffinity="0"/>'
    xml = f"""<mujoco><worldbody>
    <camera name="scene" pos="0 0 1" xyaxes="0 -1 0 0 0 1" fovy="40"/>
    {wall if blocked else '<geom type="box" pos="1 2 1" size="0.02 0.3 0.3" contype="1"/>'}
    <body name="person_torso" mocap="true" pos="2.5 0 0.9">
      <geom type="capsule" size="0.15 0.25" contype="0" conaffinity="0"/></body>
    <geom name="person_palm" type="sphere" pos="2 0 1" size="0.045" contype="0" conaffinity="1"/>
    </worldbody></mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


@pytest.mark.parametrize("blocked", [False, True])
def test_visibility_is_the_simulators_ray_casts(blocked: bool) -> None:
    """A box between the camera and the palm hides it; the projected size is the pinhole's."""
    m, d = _occluder_scene(blocked)
    rec = Recorder(m, d, 32)
    rec.record()
    out = rec.arrays()
    assert out["palm_visible"][0] == (0.0 if blocked else 1.0)
    focal = 16 / np.tan(np.deg2rad(20))
    assert out["palm_px"][0] == pytest.approx(2 * focal * 0.045 / 2.0, rel=1e-4)
    if blocked:  # the box's face at x = 1.02, the palm's centre at x = 2
        assert out["palm_clearance"][0] == pytest.approx(2.0 - 1.02 - 0.045, abs=1e-3)


def _subject_file(tmp_path: Path, name: str, px: float, visible: float) -> str:
    t = 60
    contact = np.zeros((1, t), bool)
    contact[0, [20, 21, 45]] = True
    arrays = {k: np.zeros((1, t, SHAPES[k]) if k in SHAPES else (1, t), np.float32)
              for k in PRIVILEGED}  # fmt: skip
    arrays["palm_px"][:] = px
    arrays["palm_visible"][:] = visible
    arrays.update(contact=contact, frame=np.zeros((1, t, 32, 32), np.uint8))
    path = tmp_path / f"{name}.npz"
    save_npz(path, arrays)
    return str(path)


def test_visibility_table_shows_who_misses_the_goals(tmp_path: Path) -> None:
    folds = {"train": ["S01"], "val": ["S02"], "test": ["S03"]}
    files = [
        _subject_file(tmp_path, "S01", 3.5, 1.0),
        _subject_file(tmp_path, "S02", 2.0, 1.0),
        _subject_file(tmp_path, "S03", 3.5, 0.4),
    ]
    table = visibility_table(files, folds, 32).set_index("subject")
    assert list(table["meets"]) == [True, False, False, False]
    assert table.loc["S01", "frames"] == 10 and table.loc["S01", "touches"] == 2
    assert table.loc["S02", "palm_px_median"] < PALM_PX_GOAL
    assert not table.loc["S03", "meets_unoccluded"] and table.loc["S03", "meets_px"]


def _synthetic(seed: int, episodes: int = 3, steps: int = 300) -> tuple[dict, np.ndarray]:
    """Sessions where contacts come when the palm's clearance, falling at 0.1 m a step from a
    random start, reaches 0; states and actions are noise."""
    rng = np.random.default_rng(seed)
    clearance = np.full((episodes, steps), 1.0, np.float32)
    label = np.zeros((episodes, steps), np.uint8)
    for e in range(episodes):
        for tc in range(30, steps - 20, 37):
            tc += int(rng.integers(-5, 6))
            clearance[e, tc - 10 : tc] = np.linspace(1.0, 0.1, 10)
            clearance[e, tc : tc + 3] = -0.01
            label[e, tc : tc + 3] = 1
    data = {k: np.zeros((episodes, steps, SHAPES[k]), np.float32) for k in SHAPES}
    data.update(
        palm_clearance=clearance,
        states=rng.normal(size=(episodes, steps, 28)).astype(np.float32),
        actions=rng.normal(size=(episodes, steps, 7)).astype(np.float32),
        contact=label.astype(bool),
    )
    return data, label


def test_the_ceiling_beats_chance_where_the_privileged_state_tells() -> None:
    train, y_train = _synthetic(0)
    test, y_test = _synthetic(1)
    e, t = samples(300, 3, 9, 5)
    from dpm.evaluate.targets import window_targets

    y = window_targets(y_test, e, t, 5, "test").astype(bool)
    auc = {}
    for variant in ("ceiling", "ceiling-SA"):
        prob = fit_predict(train, y_train, [test], variant, 9, 5, 0)[0]
        assert prob.shape == y.shape
        auc[variant] = metrics.summary(y, prob, None)["AUC"]
    assert auc["ceiling"] > 0.95 and auc["ceiling-SA"] < 0.7, auc


def test_the_ceiling_refuses_split_files_without_the_privileged_state(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from dpm.cli import main

    t = 60
    data = tmp_path / "train.npz"
    save_npz(
        data,
        {"states": np.zeros((1, t, 28), np.float32), "actions": np.zeros((1, t, 7), np.float32),
         "contact": np.zeros((1, t), bool), "scenario": np.array("hri_train")},
    )  # fmt: skip
    labels = tmp_path / "labels.npz"
    save_npz(labels, {"label": np.zeros((1, t), np.uint8)})
    out = tmp_path / "ceiling" / "train.npz"
    params = json.dumps({"pam.window": 9, "pam.horizons": 10})
    argv = ["hri-ceiling", "--params", params, "--seed", "0", "--variant", VARIANTS[0]]
    rc = main([*argv, "--data", str(data), "--labels", str(labels), "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(data) in err[0] and "privileged" in err[0]
    assert not out.exists() and not out.parent.exists()
