"""The HRI part of the workflow (thesis §4.2) on the tiny profile, in a throwaway copy of the
project: the tables' shapes, intervals, held-out kinds, and that no test subject reaches a choice
or a model's inputs (the learning curve's too)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from test_hri import tiny_params
from workflow_helpers import RESULTS

from dpm.hri.folds import SPLITS

ROOT = Path(__file__).resolve().parent.parent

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
    n_cfg += len(params["baselines"])  # the floor: SA-only, the PAM without frames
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
    # every row against the floor, paired: SA-only against itself is 0 with a 0-wide interval
    floor = test[test["config"] == "SA-only"].iloc[0]
    assert (floor["vs_SA_val"], floor["vs_SA_val_lo"], floor["vs_SA_val_hi"]) == (0, 0, 0)
    for name in ("vs_SA", "vs_SA_val"):
        ok = (test[f"{name}_lo"] <= test[name] + 1e-9) & (test[name] <= test[f"{name}_hi"] + 1e-9)
        assert ok.all(), name
    assert np.allclose(test["vs_SA"], test["MCC"] - floor["MCC"])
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


