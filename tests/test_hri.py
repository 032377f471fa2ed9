"""The HRI experiment (thesis §4.2) in simulation: folds, contacts, feints, forces, real MuJoCo."""

from __future__ import annotations

import copy
import functools
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from workflow_helpers import RESULTS

from dpm.hri.episode import run_session, simulate_subject, subject_plan
from dpm.hri.folds import SPLITS, assign
from dpm.hri.nominal import NominalArm
from dpm.robot import CONTROL_DT
from dpm.simulate.policy import nominal_rollout

ROOT = Path(__file__).resolve().parent.parent
SUBJECTS = range(6)  # enough draws for touches and feints of both hands' kind


def _merge(into: dict, new: dict) -> dict:
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(into.get(k), dict):
            _merge(into[k], v)
        else:
            into[k] = v
    return into


@functools.cache
def tiny_params() -> dict:
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    tiny = yaml.safe_load((ROOT / "configs" / "tiny.yaml").read_text())
    return _merge(config, tiny)["hri"]


@functools.cache
def nominal() -> NominalArm:
    return NominalArm()


@functools.cache
def session(index: int) -> tuple:
    """(subject, plan, episode) of tiny-profile subject `index`, frames not rendered."""
    params = tiny_params()
    subject, plan = subject_plan(params, 0, index, nominal())
    ep = run_session(subject, plan, params, nominal(), params["steps"], render=False)
    return subject, plan, ep


def _step(t: float) -> int:
    return int(math.floor(t / CONTROL_DT + 1e-9))


def test_folds_disjoint_and_cover_every_subject() -> None:
    for n, sizes in ((13, (9, 1, 3)), (6, (4, 1, 1)), (3, (1, 1, 1))):
        for rotate in range(3):
            params = {
                "subjects": n,
                "folds": dict(zip(SPLITS, sizes, strict=True)),
                "rotate": rotate,
            }
            folds = assign(params, 0)
            names = [s for split in SPLITS for s in folds[split]]
            assert sorted(names) == [f"S{i + 1:02d}" for i in range(n)]
            assert [len(folds[s]) for s in SPLITS] == list(sizes)
    a = assign({"subjects": 13, "folds": {"train": 9, "val": 1, "test": 3}, "rotate": 0}, 0)
    b = assign({"subjects": 13, "folds": {"train": 9, "val": 1, "test": 3}, "rotate": 1}, 0)
    assert a["test"] != b["test"]  # rotating folds move the test subjects


def test_every_touch_makes_contact_and_no_feint_does() -> None:
    touches = feints = 0
    for i in SUBJECTS:
        _, plan, ep = session(i)
        contact = ep["contact"]
        touched = np.zeros_like(contact)
        for it in plan:
            window = slice(_step(it.t_reach), _step(it.t_back) + 2)
            if it.feint:
                feints += 1
                assert not contact[_step(it.t0) : _step(it.t_end) + 1].any(), (i, it.t_contact)
            else:
                touches += 1
                assert contact[window].any(), (i, it.t_contact)
                # the contact begins near the planned time, not mid-reach
                first = np.flatnonzero(contact[window])[0] + window.start
                assert abs(first * CONTROL_DT - it.t_contact) < 0.6
                touched[window] = True
        assert not (contact & ~touched).any()  # no contact outside a touch
    assert touches >= 3 and feints >= 3


def test_feint_and_its_touch_identical_until_they_diverge() -> None:
    params = tiny_params()
    for i in SUBJECTS:
        subject, plan, _ = session(i)
        k = next((j for j, it in enumerate(plan) if it.feint), None)
        if k is not None:
            break
    assert k is not None
    feint = plan[k]
    steps = _step(feint.t_contact) + 4
    a = run_session(subject, plan[:k] + [feint], params, nominal(), steps)
    b = run_session(subject, plan[:k] + [feint.as_touch()], params, nominal(), steps)
    same = _step(feint.t_div) + 1  # s_t and frame t for t * 0.2 <= t_div
    for key in ("states", "depth", "frame", "contact"):
        assert np.array_equal(a[key][:same], b[key][:same]), key
    assert not np.array_equal(a["frame"][same:], b["frame"][same:])
    assert b["contact"][same:].any() and not a["contact"][_step(feint.t0) :].any()


def test_arm_follows_nominal_until_a_touch_and_leaves_it_during_one() -> None:
    for i in SUBJECTS:
        _, plan, ep = session(i)
        touches = [it for it in plan if not it.feint]
        if touches:
            break
    states = ep["states"]
    nominal_states, _ = nominal_rollout(len(states))
    first = int(np.flatnonzero(ep["contact"])[0])
    before = np.abs(states[: first + 1, :7] - nominal_states[: first + 1, :7]).max()
    assert before < 1e-9  # identical up to rounding while nobody touches the arm
    touch = touches[0]
    during = slice(first + 1, _step(touch.t_release) + 2)
    dev = np.abs(states[during, :7] - nominal_states[during, :7]).max()
    assert dev > 5e-3  # rad: pushed off its path


def test_peak_forces_in_the_configured_range() -> None:
    lo, hi = tiny_params()["force_range"]
    peaks = []
    for i in SUBJECTS:
        _, plan, ep = session(i)
        for it in plan:
            if not it.feint:
                window = slice(_step(it.t_reach), _step(it.t_back) + 2)
                peaks.append(float(ep["contact_force"][window].max()))
    assert peaks and lo <= min(peaks) and max(peaks) <= hi, peaks
    assert hi <= 50.0 and max(peaks) < 50.0  # soft: far below the bars' 60-430 N


def test_no_planned_palm_sinks_deeper_than_its_push() -> None:
    """Every touch of the quick profile's subjects (8 of 500 steps): from APPROACH_S before
    contact until the palm hangs again, the planned palm is never deeper in the nominal arm
    than its push depth (+ SINK_SLACK), so the push, not the arm sweeping through a reaching
    hand, sets the peak force (a sweep once pressed 8.5 cm in and peaked at 92 N)."""
    from dpm.hri.plan import APPROACH_S, SINK_SLACK, Person

    params = yaml.safe_load((ROOT / "config.yaml").read_text())["hri"]
    touches = 0
    for i in range(params["subjects"]):
        subject, plan = subject_plan(params, 0, i, nominal())
        person = Person(subject, plan, nominal())
        for it in plan:
            if it.feint:
                continue
            t = np.arange(it.t_contact - APPROACH_S, it.t_back, 0.01)
            assert nominal().clearance(person.hand(it, t), t).min() >= -(it.depth + SINK_SLACK)
            touches += 1
    assert touches >= 40


def test_same_config_same_bytes_and_noise_is_configurable() -> None:
    params = copy.deepcopy(tiny_params())
    params["steps"] = 60
    a = simulate_subject(params, 0, 1)
    b = simulate_subject(params, 0, 1)
    assert json.dumps(sorted(a)) == json.dumps(sorted(b))
    for key in a:
        assert np.array_equal(a[key], b[key]), key
    assert a["depth"].shape == (1, 60, params["resolution"], params["resolution"])
    params["state_noise"] = 0.01
    c = simulate_subject(params, 0, 1, render=False)
    diff = c["states"] - a["states"]
    assert 0.005 < diff.std() < 0.02
    assert np.array_equal(c["contact"], a["contact"])


@pytest.mark.parametrize("bad", ["S00", "S4", "X01", "S1x"])
def test_bad_subject_name_exits_2(bad: str, capsys: pytest.CaptureFixture[str]) -> None:
    from dpm.cli import main

    rc = main(
        [
            "simulate-hri",
            "--params",
            json.dumps(tiny_params()),
            "--seed",
            "0",
            "--subject",
            bad,
            "--out",
            "/nonexistent/x.npz",
        ]
    )
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--subject" in err[0]


# sha256 over every bar scenario's MJCF and the bare arm's, as the bar experiment builds them
BAR_SCENES_SHA = "e6a57c70ac0f7272480c061c2a02695f0d7352ee30dd173e6deaf3246e2d1205"


def test_bar_experiment_untouched() -> None:
    """The HRI hooks (extra bodies, per-substep callback) leave the bar scenes' model text and
    physics exactly as they are, so the bar data, labels, models and tables keep their bytes."""
    import hashlib

    from dpm.config import defaults
    from dpm.robot import Arm
    from dpm.simulate.policy import policy_actions
    from dpm.simulate.scene import scenario_arm

    h = hashlib.sha256()
    scenarios = defaults()["scenarios"]
    for s in scenarios:
        h.update(scenario_arm(scenarios[s])[0].xml.encode())
    h.update(Arm().xml.encode())
    assert h.hexdigest() == BAR_SCENES_SHA
    arms = [scenario_arm(scenarios["bar1_cw"])[0] for _ in range(2)]
    out = []
    for arm, hook in zip(arms, (None, lambda k: None), strict=True):
        arm.reset(bar_angles=np.array([1.0]), bar_speeds=np.array([-1.2]))
        out.append(np.array([arm.step(a, substep=hook) for a in policy_actions(30)]))
    assert np.array_equal(out[0], out[1])


# --- the HRI part of the workflow on the tiny profile, in a throwaway copy of the project ---

HRI_TABLE_NAMES = (
    "train", "test", "horizons_D", "horizons_F", "subjects", "labels", "heldout", "feints"
)  # fmt: skip
HRI_FIGURE_NAMES = ("approach", "ddm_score", "predictions", "ahead", "feint_alarms", "feint_curve")
HRI_TARGETS = [
    *(f"{RESULTS}/tables/hri_{t}.csv" for t in HRI_TABLE_NAMES),
    *(f"{RESULTS}/figures/hri_{f}.png" for f in HRI_FIGURE_NAMES),
]


CURVE_TARGETS = [f"{RESULTS}/tables/hri_curve.csv", f"{RESULTS}/figures/hri_curve.png"]


@pytest.fixture(scope="module")
def hri_project(project: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the finished tiny run (its HRI part built with everything else) with the
    learning curve added: only the curve's jobs run."""
    import shutil

    from workflow_helpers import snakemake

    proj = tmp_path_factory.mktemp("hri") / "copy"
    shutil.copytree(project, proj, symlinks=True)
    snakemake(proj, *HRI_TARGETS, *CURVE_TARGETS)
    return proj


@pytest.mark.slow
def test_hri_tables_have_the_thesis_shapes(hri_project: Path) -> None:
    import pandas as pd

    params = tiny_params()
    grid = params["grid"]
    n_cfg = len(grid["cells"]) * len(grid["conditioning"]) * len(grid["modalities"])
    tables = hri_project / RESULTS / "tables"
    main = ["config", "true+", "pred+", "precision", "recall", "MCC", "threshold", "AUC"]
    train = pd.read_csv(tables / "hri_train.csv")
    test = pd.read_csv(tables / "hri_test.csv")
    assert list(train.columns[:8]) == main and len(train) == n_cfg + 3  # Table 4.7
    # Table 4.8, with the ideal observer's rows beside the models (dpm hri-ceiling)
    ceilings = {"ceiling", "ceiling-body", "ceiling-SA"}
    assert list(test.columns[:8]) == main and len(test) == n_cfg + len(ceilings)
    assert ceilings <= set(test["config"]) and ceilings <= set(train["config"])
    assert {"MCC_val", "threshold_val", "ceiling_share_val"} <= set(test.columns)
    assert train["MCC"].is_monotonic_decreasing and test["MCC"].is_monotonic_decreasing
    k = yaml.safe_load((ROOT / "config.yaml").read_text())["pam"]["horizons"]
    for mod in ("D", "F"):  # Tables 4.9 / 4.10
        hz = pd.read_csv(tables / f"hri_horizons_{mod}.csv")
        assert len(hz) == k + 1 and hz["horizon"].iloc[-1] == "Overall"
        assert hz["config"].iloc[0].endswith(f"-{mod}")
    subjects = pd.read_csv(tables / "hri_subjects.csv")
    folds = json.loads((hri_project / RESULTS / "hri" / "folds.json").read_text())
    assert sorted(set(subjects["subject"])) == folds["test"]
    assert {"MCC", "all_ahead", "feint_alarm", "label_F1"} <= set(subjects.columns)
    feints = pd.read_csv(tables / "hri_feints.csv")  # per horizon, then the near horizons
    for mod in ("D", "F"):
        rows = feints[feints["modality"] == mod]
        assert list(rows["horizon"]) == [*(f"p_t+{h}" for h in range(1, k + 1)), "p_t+1..p_t+3"]
        assert (
            rows["config"].iloc[0]
            == pd.read_csv(tables / f"hri_horizons_{mod}.csv")["config"].iloc[0]
        )
        shares = rows[["feints_alarmed", "touches_anticipated"]].to_numpy()
        assert np.all(np.isnan(shares) | ((shares >= 0) & (shares <= 1)))
        near = rows.iloc[-1]  # any near predictor alarms: at least the most alarmed of them
        if rows["feints"].iloc[0] > 0:
            assert near["feints_alarmed"] >= rows["feints_alarmed"].iloc[:3].max() - 1e-12
        if rows["touches"].iloc[0] > 0:
            assert near["touches_anticipated"] <= rows["touches_anticipated"].iloc[:3].min() + 1e-12
        assert rows["feints"].nunique() == 1 and rows["touches"].nunique() == 1
    labels = pd.read_csv(tables / "hri_labels.csv")
    assert set(labels["split"]) == {*SPLITS, "heldout"}
    assert set(labels["score"]) == {"thesis", "bound"}
    for fig in HRI_TARGETS[len(HRI_TABLE_NAMES) :]:
        assert (hri_project / fig).stat().st_size > 1000
        assert (hri_project / f"{fig}.prov.json").is_file()


@pytest.mark.slow
def test_every_rate_has_its_interval_and_thresholds_round_trip(hri_project: Path) -> None:
    """Each precision / recall / MCC column of the HRI tables has _lo <= value <= _hi (the
    bootstrap over interactions), and applying a written threshold to the predictions gives
    the table's counts exactly (thresholds at full precision)."""
    import pandas as pd

    from dpm import metrics

    tables = hri_project / RESULTS / "tables"
    for name in ("train", "test", "horizons_D", "horizons_F", "subjects", "heldout"):
        frame = pd.read_csv(tables / f"hri_{name}.csv")
        rates = [c for c in frame.columns if c.startswith(("precision", "recall", "MCC"))]
        rates = [c for c in rates if not c.endswith(("_lo", "_hi"))]
        assert rates, name
        for col in rates:
            lo, hi, v = frame[f"{col}_lo"], frame[f"{col}_hi"], frame[col]
            ok = v.isna() | ((lo <= v + 1e-4) & (v <= hi + 1e-4))
            assert ok.all(), (name, col)
    test = pd.read_csv(tables / "hri_test.csv", dtype={"threshold": str, "threshold_val": str})
    row = test.iloc[0]
    run = np.load(hri_project / RESULTS / "hri" / "predictions" / row["config"] / "test.npz")
    counts = metrics.confusion(run["label"].astype(bool), run["prob"], float(row["threshold"]))
    assert counts.true_pos == row["true+"] and counts.pred_pos == row["pred+"]


@pytest.mark.slow
def test_heldout_kinds_in_their_own_table(hri_project: Path) -> None:
    """Item 6a: every held-out kind (config hri.heldout) with a depth and a grayscale
    row; its session drawn outside the training ranges and in no fold."""
    import pandas as pd

    params = tiny_params()
    kinds = list(params["heldout"])
    frame = pd.read_csv(hri_project / RESULTS / "tables" / "hri_heldout.csv")
    for kind in kinds:
        assert set(frame.loc[frame["subject"] == kind, "modality"]) == {"D", "F"}, kind
    folds = json.loads((hri_project / RESULTS / "hri" / "folds.json").read_text())
    assert not set(kinds) & {s for split in SPLITS for s in folds[split]}
    child = np.load(hri_project / RESULTS / "hri" / "subjects" / "child.npz")
    assert child["states"].shape[1] == params["heldout_steps"]


@pytest.mark.slow
def test_test_subjects_never_reach_a_choice(hri_project: Path) -> None:
    """Every selection of the HRI tables (best configuration of a modality, the validation
    threshold) reads the validation subjects only: scrambling the test subjects' predictions
    changes none of them, scrambling the validation subjects' changes the thresholds."""
    from dpm.hri.scores import load

    base = hri_project / RESULTS / "hri"
    splits = (*SPLITS, "heldout")
    files = ([str(base / "data" / f"{s}.npz") for s in splits],
             [str(base / "labels" / f"{s}.npz") for s in splits])  # fmt: skip
    preds = [str(p) for p in sorted((base / "predictions").glob("*/*.npz"))]

    def choices(split_changed: str | None) -> tuple:
        """The selections with one split's labels and predictions replaced: every tenth sample
        positive, foreseen by a perfect predictor (tiny's splits may hold no positive)."""
        hri = load(*files, preds)
        for (_, split), run in hri.runs.items():
            if split == split_changed:
                run["label"] = np.zeros_like(run["label"])
                run["label"][::10] = 1
                run["prob"] = np.where(run["label"] > 0, 0.9, 0.1).astype(np.float32)
        best = tuple(hri.best(m) for m in ("D", "F"))
        return best, tuple(hri.threshold(c) for c in hri.configs)

    assert choices("test") == choices(None)
    assert choices("val")[1] != choices(None)[1]  # the thresholds do read the val subjects


def test_heldout_subjects_drawn_outside_the_training_ranges() -> None:
    from dpm.hri.stage import session_params, subject_index
    from dpm.hri.subjects import draw_subject

    params = tiny_params()
    for kind, ranges in params["heldout"].items():
        p = session_params(params, kind)
        s = draw_subject(p["people"], 0, subject_index(kind, params))
        assert p["steps"] == params["heldout_steps"]
        if "stature" in ranges:
            lo, hi = ranges["stature"]
            assert lo <= s.build.stature <= hi < params["people"]["stature"][0]
    assert session_params(params, "S01") is params


@pytest.mark.slow
def test_no_test_subject_among_a_models_inputs(hri_project: Path) -> None:
    """Leave-subjects-out: `dpm audit` walks each HRI model's provenance and finds the train and
    val subjects' sessions and the folds, no test subject's session, and nothing out of date."""
    import subprocess

    from workflow_helpers import TINY, env_for

    folds = json.loads((hri_project / RESULTS / "hri" / "folds.json").read_text())
    models = sorted((hri_project / RESULTS / "hri" / "models").glob("*.safetensors"))
    assert models
    for model in models:
        res = subprocess.run(
            ["dpm", "audit", str(model.relative_to(hri_project)), "--json", "--configfile", TINY],
            cwd=hri_project,
            env=env_for(hri_project),
            capture_output=True,
            text=True,
        )
        report = json.loads(res.stdout)
        assert res.returncode == 0 and report["ok"], report["problems"]
        lineage = report["artifacts"]
        sessions = {Path(p).stem for p in lineage if p.startswith(f"{RESULTS}/hri/subjects/")}
        assert sessions == set(folds["train"]) | set(folds["val"]), model.name
        assert not sessions & set(folds["test"])
        assert f"{RESULTS}/hri/folds.json" in lineage


@pytest.mark.slow
def test_learning_curve_table_and_its_models_never_see_a_test_subject(hri_project: Path) -> None:
    """The curve overlay's rules build: one row per configuration x point with the columns the
    reading needs; every point's model trained on the pool's first n subjects (extras beyond
    the train fold simulated for the curve alone), cut to its steps, and on no test subject."""
    import subprocess

    import pandas as pd
    from workflow_helpers import TINY, env_for

    from dpm.hri.curve import COLUMNS
    from dpm.hri.curve_points import point_name, points

    curve = tiny_params()["curve"]
    table = pd.read_csv(hri_project / CURVE_TARGETS[0])
    assert list(table.columns) == COLUMNS
    want = {(c, n, s) for c in curve["configs"] for n, s in points(curve)}
    assert set(zip(table["configuration"], table["subjects"], table["steps"], strict=True)) == want
    ok = table["MCC_test"].isna() | (
        (table["MCC_test_lo"] <= table["MCC_test"] + 1e-4)
        & (table["MCC_test"] <= table["MCC_test_hi"] + 1e-4)
    )
    assert ok.all()
    assert (hri_project / CURVE_TARGETS[1]).stat().st_size > 1000
    folds = json.loads((hri_project / RESULTS / "hri" / "folds.json").read_text())
    base = hri_project / RESULTS / "hri" / "curve"
    for n, s in points(curve):
        data = np.load(base / "data" / f"{point_name(n, s)}.npz")
        assert data["states"].shape[:2] == (n, s)
        assert not set(data["subject"].astype(str)) & {*folds["test"], *folds["val"]}
    model = (
        base
        / "models"
        / curve["configs"][0]
        / f"{point_name(max(curve['subjects']), curve['steps'])}.safetensors"
    )
    res = subprocess.run(
        ["dpm", "audit", str(model.relative_to(hri_project)), "--json", "--configfile", TINY],
        cwd=hri_project, env=env_for(hri_project), capture_output=True, text=True,
    )  # fmt: skip
    report = json.loads(res.stdout)
    assert res.returncode == 0 and report["ok"], report["problems"]
    sessions = {Path(p).stem for p in report["artifacts"] if "subjects/S" in p}
    assert folds["train"][0] in sessions and not sessions & set(folds["test"])
    assert any(p.startswith(f"{RESULTS}/hri/curve/subjects/") for p in report["artifacts"])


@pytest.mark.slow
def test_curve_split_refuses_a_test_subject(hri_project: Path, capsys) -> None:
    from dpm.cli import main

    folds_path = hri_project / RESULTS / "hri" / "folds.json"
    test_subject = json.loads(folds_path.read_text())["test"][0]
    session = hri_project / RESULTS / "hri" / "subjects" / f"{test_subject}.npz"
    out = hri_project / "refused.npz"
    argv = ["hri-curve-split", "--params", "{}", "--folds", str(folds_path), "--steps", "60",
            "--subjects", str(session), "--out", str(out)]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and test_subject in err[0] and not out.exists()


def test_curve_epochs_show_every_model_about_the_same_samples() -> None:
    from dpm.hri.curve_points import points
    from dpm.params import curve_epochs as epochs_for

    curve = {"subjects": [4, 36], "steps": 500, "long": {"subjects": 9, "steps": [500, 3000]},
             "samples": 27000, "max_epochs": 30}  # fmt: skip
    assert points(curve) == [(4, 500), (9, 500), (9, 3000), (36, 500)]
    seen = {p: epochs_for(curve, *p, 9, 10) * p[0] * (p[1] - 19) for p in points(curve)}
    assert all(27000 <= v < 27000 + p[0] * (p[1] - 19) for p, v in seen.items())
    assert epochs_for({**curve, "max_epochs": 5}, 4, 500, 9, 10) == 5


def test_touch_times_spread_over_the_arms_phase() -> None:
    """Contact times fall in every fifth of the policy period (state and action alone cannot
    tell when a touch comes), and feints are about the configured fraction."""
    from dpm.simulate.policy import PERIOD

    params = copy.deepcopy(tiny_params())
    params["steps"] = 1500
    phases, feints = [], []
    for i in range(8):
        _, plan = subject_plan(params, 0, i, nominal())
        phases += [(it.t_contact / CONTROL_DT) % PERIOD / PERIOD for it in plan if not it.feint]
        feints += [it.feint for it in plan]
    counts = np.histogram(phases, bins=5, range=(0, 1))[0]
    assert len(phases) >= 50 and counts.min() >= 0.1 * len(phases), counts
    assert abs(np.mean(feints) - params["feint_fraction"]) < 0.12
