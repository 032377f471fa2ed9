"""Precise reruns on the finished tiny run (conftest's `project`): a change to one config key
plans exactly the jobs whose command reads it and the jobs downstream of their outputs; a
scenario declared in an overlay runs through simulate, label, evaluate and gets its row."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pandas as pd
import pytest
import yaml
from workflow_helpers import RESULTS, planned_jobs, snakemake, tiny_config

from dpm.config import pam_configurations

pytestmark = pytest.mark.slow

# Everything downstream of the labels of the bar scenarios and of the HRI sessions.
AFTER_PREDICTIONS = {"tables", "figures", "results_page", "video_hri"}
AFTER_LABELS = {"train_pam", "evaluate"} | AFTER_PREDICTIONS
HRI_AFTER_LABELS = {"hri_label", "hri_train_pam", "hri_evaluate", "hri_tables", "hri_figures"}
HRI_AFTER_LABELS |= {"hri_ceiling"}  # the ideal observer is fitted to the labels too
# the closed loop from its models on (its runs of learned controllers read them)
AVOID_AFTER_MODELS = {"avoid_evaluate", "avoid_models", "avoid_val", "avoid_tau", "avoid_test"}
AVOID_AFTER_MODELS |= {"avoid_report", "avoid_video"}
# the tiny profile's DAgger-style round: it branches under the plan controller, so it follows it
AVOID_AFTER_MODELS |= {"avoid_branch_round", "avoid_tau_round", "avoid_keep"}
AVOID_AFTER_LABELS = {"avoid_label", "avoid_train_pam"} | AVOID_AFTER_MODELS


def _videos(project: Path) -> set[str]:
    """One video rule per scenario: each reads its scenario's predictions."""
    return {f"video_{s}" for s in tiny_config(project)["scenarios"]}


def _models(config: dict) -> int:
    """Models the tiny profile trains and evaluates: the configurations and the baselines."""
    return len(pam_configurations(config["pam"])) + len(config["pam"].get("baselines", []))


def _plan(project: Path, overlay: dict) -> dict[str, int]:
    path = project / "overlay.yaml"
    path.write_text(yaml.safe_dump(overlay))
    try:
        return planned_jobs(project, overlays=(str(path),))
    finally:
        path.unlink()


def test_a_report_only_key_reruns_the_report(project):
    tolerance = tiny_config(project)["label"]["tolerance"]
    # results_page prints the whole config it ran with, so every key reruns that one page
    assert set(_plan(project, {"label": {"tolerance": tolerance + 1}})) == {
        "label_report",
        "results_page",
    }


def test_a_figure_only_key_reruns_the_figures(project):
    assert set(_plan(project, {"evaluate": {"saliency_horizon": 2}})) == {"figures", "results_page"}


def test_an_evaluate_key_reruns_evaluation_onward(project):
    batch = tiny_config(project)["evaluate"]["batch_size"]
    assert set(_plan(project, {"evaluate": {"batch_size": batch + 1}})) == {
        "evaluate",
        "hri_evaluate",
        "hri_tables",
        "hri_figures",
        "avoid_evaluate",
        "avoid_models",
    } | AFTER_PREDICTIONS | _videos(project)


def test_a_label_key_reruns_labels_onward(project):
    # the HRI labels take their quantile from hri.label: the bar experiment's alone reruns
    jobs = _plan(project, {"label": {"quantile": 0.99}})
    assert (
        set(jobs)
        == {"label_threshold", "label", "label_report"}
        | (AFTER_LABELS - {"video_hri"})
        | _videos(project)
        | AVOID_AFTER_LABELS
    )
    jobs = _plan(project, {"label": {"mc_passes": 11}})
    assert set(jobs) == {"label_threshold", "label", "label_report", "hri_label_threshold"} | (
        AFTER_LABELS | HRI_AFTER_LABELS | _videos(project) | AVOID_AFTER_LABELS
    )


def test_an_hri_label_key_reruns_the_hri_from_its_labels(project):
    jobs = _plan(project, {"hri": {"label": {"quantile": 0.99}}})
    assert {"hri_label_threshold", "video_hri"} | HRI_AFTER_LABELS <= set(jobs)
    assert not {"label_threshold", "label", "train_pam", "evaluate", "tables"} & set(jobs)
    assert not {"simulate_hri", "hri_folds", "hri_split"} & set(jobs)


def test_an_hri_pam_key_reruns_the_hri_training_onward(project):
    jobs = _plan(project, {"hri": {"pam": {"lr": 0.002}}})
    assert {"hri_train_pam", "hri_evaluate", "hri_tables", "hri_figures"} <= set(jobs)
    assert not {"simulate_hri", "hri_folds", "hri_split", "hri_label"} & set(jobs)
    assert not {"train_pam", "evaluate", "tables"} & set(jobs)


def test_a_ddm_key_reruns_the_ddm_onward(project):
    epochs = tiny_config(project)["ddm"]["epochs"]
    jobs = _plan(project, {"ddm": {"epochs": epochs + 1}})
    assert (
        set(jobs)
        == {"train_ddm", "label_threshold", "label", "label_report"}
        | ({"hri_label_threshold"} | AFTER_LABELS | HRI_AFTER_LABELS | _videos(project))
        | AVOID_AFTER_LABELS
    )


def test_one_scenarios_definition_reruns_that_scenario_onward(project):
    config = tiny_config(project)
    bars = [dict(b) for b in config["scenarios"]["bar2_cw_cw"]["bars"]]
    bars[1]["length"] = 1.3
    jobs = _plan(project, {"scenarios": {"bar2_cw_cw": {"bars": bars}}})
    # one scenario's simulation and labels; every model scores every scenario (one job each);
    # every scenario's video reruns too (evaluate rewrites every scenario's predictions)
    assert jobs == {
        "simulate_test": 1,
        "label": 1,
        "label_report": 1,
        "evaluate": _models(config),
        "tables": 1,
        "figures": 1,
        "results_page": 1,
        **{v: 1 for v in _videos(project)},
    }


def test_a_controllers_key_reruns_that_controllers_runs_onward(project):
    """avoid.taus steers the learned controllers only: their runs, the choice, the test runs
    that read it (random's rate matches plan's cost; ssm's test run reads its d from the same
    choice file) and the report rerun, not the uncontrolled, reactive or oracle runs, and
    nothing upstream."""
    jobs = _plan(project, {"avoid": {"taus": [0.4, 1.0]}})
    controllers = set(tiny_config(project)["avoid"]["controllers"])
    learned = len({"vision", "sa", "plan"} & controllers)
    chosen = learned + ("random" in controllers)  # random's rate follows plan's choice
    chosen += "ssm" in controllers  # its test run reads choice.json
    # the DAgger-style rounds branch under the plan controller at its tau: each round's
    # branches, labels, model, validation run and tau follow, then the keep
    rounds = tiny_config(project)["avoid"]["dagger"]["rounds"]
    assert jobs == {
        "avoid_val": learned + rounds,
        "avoid_branch_round": rounds,
        "avoid_label": rounds,
        "avoid_train_pam": rounds,
        "avoid_tau_round": rounds,
        "avoid_keep": 1,
        "avoid_tau": 1,
        "avoid_test": chosen * len(tiny_config(project)["avoid"]["test_scenarios"]),
        "avoid_report": 1,
        "avoid_video": 1,
        "results_page": 1,
    }


def test_plan_steps_retrains_the_plan_model_alone(project):
    m = tiny_config(project)["avoid"]["pam"]["plan"]["plan_steps"]
    jobs = _plan(project, {"avoid": {"pam": {"plan": {"plan_steps": m + 1}}}})
    rounds = tiny_config(project)["avoid"]["dagger"]["rounds"]
    # the plan model and each DAgger-style round's (which reads its branches) retrain
    assert jobs["avoid_train_pam"] == 1 + rounds and jobs["avoid_evaluate"] == 1
    assert jobs["avoid_val"] == 1 + rounds  # the plan controller's own runs
    assert jobs["avoid_label"] == rounds  # the rounds' branches only: they follow the model
    upstream = {"simulate", "avoid_simulate", "avoid_branch", "train_pam"}
    assert not upstream & set(jobs)


def test_a_second_training_scenario_simulates_and_branches_it_and_retrains_the_pams(
    project, tmp_path
):
    """avoid.train_scenarios: the other direction's varied episodes (train, val) and branches
    (the varied policy's and each DAgger-style round's) join every PAM's training data; the
    development scenario's runs follow the new models, its own simulation does not rerun."""
    from dpm.errors import InputError
    from dpm.params import avoid_stage_params
    from dpm.workflow import Plan

    avoid = tiny_config(project)["avoid"]
    overlay = {"avoid": {"train_scenarios": [avoid["scenario"], "bar1_ccw"]}}
    jobs = _plan(project, overlay)
    rounds = avoid["dagger"]["rounds"]
    used = len({"vision", "sa", "plan"} & set(avoid["controllers"]))
    assert jobs["avoid_simulate"] == 2  # bar1_ccw's train and val, not bar1_cw's again
    # each round's branches of both: bar1_cw's too follow the retrained models
    assert jobs["avoid_branch"] == 1 and jobs["avoid_branch_round"] == 2 * rounds
    assert jobs["avoid_train_pam"] == used + rounds
    assert jobs["avoid_label"] == 2 + 1 + 2 * rounds  # ccw's splits and branches; the rounds
    assert "simulate" not in jobs and "train_ddm" not in jobs
    config = tiny_config(project)
    config["avoid"].update(overlay["avoid"])
    plan = Plan(config)
    assert [Path(f).parts[-2] for f in plan.avoid_training("train")] == ["bar1_cw", "bar1_ccw"]
    names = [Path(f).parts[-2:] for f in plan.avoid_branches("plan-r1")["branches"]]
    assert names == [("bar1_cw", "branches.npz"), ("bar1_ccw", "branches.npz"),
                     ("bar1_cw", "branches-r1.npz"), ("bar1_ccw", "branches-r1.npz")]  # fmt: skip
    # bar1_ccw, a test-only scenario of the bar experiment, has the closed loop's val split
    params = json.dumps(avoid_stage_params(config, "simulate", "bar1_ccw"))
    out = tmp_path / "val.npz"
    argv = ["dpm", "simulate", "--params", params, "--seed", "0", "--scenario", "bar1_ccw"]
    res = subprocess.run([*argv, "--split", "val", "--out", str(out)], capture_output=True)
    assert res.returncode == 0 and out.exists(), res.stderr[-500:]
    config["avoid"]["train_scenarios"] = ["bar1_cw", "bar9"]
    with pytest.raises(InputError, match="scenario 'bar9' is not in scenarios"):
        Plan(config)


def test_warm_start_retrains_each_round_from_the_last_ones_model(project):
    """avoid.dagger.warm_start: round r's model reads round r-1's (--init), so the rounds'
    trainings and what follows them rerun; round 0 and the branches before it do not."""
    from dpm.workflow import Plan

    config = tiny_config(project)
    dagger = {**config["avoid"]["dagger"], "warm_start": True}
    jobs = _plan(project, {"avoid": {"dagger": dagger}})
    rounds = dagger["rounds"]
    assert jobs["avoid_train_pam"] == rounds and jobs["avoid_keep"] == 1
    assert not {"avoid_simulate", "avoid_branch", "avoid_tau"} & set(jobs)
    config["avoid"]["dagger"] = dagger
    plan = Plan(config)
    assert plan.avoid_pam_inputs("plan-r1")["init"] == plan.avoid_round(0, "model")
    assert "init" not in plan.avoid_pam_inputs("plan")


def test_a_seventh_scenario_declared_in_an_overlay_gets_its_row(project, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(project, copy, symlinks=True)
    overlay = copy / "bar_fast.yaml"
    overlay.write_text(
        yaml.safe_dump(
            {
                "scenarios": {
                    "bar1_fast": {
                        "name": "1-Bar Clockwise, fast",
                        "episodes": {"test": 1},
                        "bars": [
                            {
                                "pivot": [1.4, -1.1],
                                "height": 1.2,
                                "length": 1.0,
                                "direction": "cw",
                                "speed": {"mean": 2.0, "std": 0.35, "corr": 0.9},
                            }
                        ],
                    }
                }
            }
        )
    )
    jobs = planned_jobs(copy, overlays=(str(overlay),))
    assert jobs["simulate_test"] == 1 and jobs["label"] == 1
    assert not {"babble", "train_ddm", "train_pam", "simulate"} & set(jobs)
    checked = ("tables/generalization.csv", "tables/labels.csv", "figures/scene_bar1_fast.png")
    snakemake(copy, *(f"{RESULTS}/{t}" for t in checked), overlays=(str(overlay),))
    table = pd.read_csv(copy / RESULTS / "tables" / "generalization.csv")
    assert "1-Bar Clockwise, fast" in set(table["scenario"])
    labels = pd.read_csv(copy / RESULTS / "tables" / "labels.csv")
    assert "1-Bar Clockwise, fast" in set(labels["scenario"])
    assert (copy / RESULTS / "figures" / "scene_bar1_fast.png").is_file()
