"""The closed loop on the finished tiny run (conftest's `project`): every controller ran, the
runs are paired, a controller that never deviates is the uncontrolled arm in bytes, the tables
have their columns, the audit walks back, and bad input is refused naming what is wrong."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from workflow_helpers import RESULTS, audit, tiny_config

pytestmark = pytest.mark.slow

TRAJECTORY = (
    "states",
    "actions",
    "contact",
    "contact_force",
    "maneuver",
    "task_phase",
    "final_phase",
    "bar_angle",
)


def _run(project, controller: str, split: str = "val") -> dict[str, np.ndarray]:
    scenario = tiny_config(project)["avoid"]["scenario"]
    path = project / RESULTS / "avoid" / "runs" / controller / scenario / f"{split}.npz"
    with np.load(path) as npz:
        return {k: npz[k] for k in npz.files}


def test_every_controller_ran_on_the_same_bars(project):
    controllers = tiny_config(project)["avoid"]["controllers"]
    runs = {c: _run(project, c, "test") for c in controllers}
    bars = runs["none"]["bar_angle"]
    for name, run in runs.items():
        assert run["states"].shape[:2] == (1, tiny_config(project)["avoid"]["episodes"]["test"])
        assert np.array_equal(run["bar_angle"], bars), f"{name}'s bars moved otherwise"
    moved = [c for c, r in runs.items() if not np.array_equal(r["states"], runs["none"]["states"])]
    assert "oracle" in moved or not runs["none"]["contact"].any()


def test_a_controller_that_never_deviates_is_the_uncontrolled_arm_in_bytes(project):
    """At tau 1 no risk exceeds tau: the plan controller carries on with the task every step."""
    plan, none = _run(project, "plan"), _run(project, "none")
    taus = list(plan["setting"])
    assert 1.0 in taus
    at_one = taus.index(1.0)
    for key in TRAJECTORY:
        assert plan[key][at_one].tobytes() == none[key][0].tobytes(), key


def test_the_closed_loop_tables_have_their_columns(project):
    tables = project / RESULTS / "tables"
    avoid = pd.read_csv(tables / "avoid.csv")
    config = tiny_config(project)["avoid"]
    assert set(avoid["controller"]) == set(config["controllers"])
    for col in (
        "contacts_per_min",
        "avoided",
        "avoided_lo",
        "avoided_hi",
        "task_cost",
        "task_cost_lo",
        "task_cost_hi",
        "maneuvers",
        "peak_force",
        "summed_force",
        "vs_plan",
        "vs_plan_lo",
        "vs_plan_hi",
        "of_oracle",
        "of_oracle_lo",
        "of_oracle_hi",
        "cost_vs_oracle",
        "cost_vs_oracle_lo",
        "cost_vs_oracle_hi",
    ):
        assert col in avoid.columns, col
    none = avoid[avoid["controller"] == "none"].iloc[0]
    assert none["task_cost"] == 0.0 and none["maneuvers"] == 0.0
    models = pd.read_csv(tables / "avoid_models.csv")
    used = {"vision", "sa", "plan"} & set(config["controllers"])
    assert used <= set(models["model"]) and any(models["trained_on"] == "constant")
    m = config["pam"]["plan"]["plan_steps"]  # the role overlay, as the model header records it
    assert (models.loc[models["model"] == "plan", "plan_steps"] == m).all()
    choice = json.loads((project / RESULTS / "avoid" / "choice.json").read_text())
    assert choice["plan"] in config["taus"]  # chosen among the validation sweep's taus
    assert choice["ssm"] in config["ssm_distances"]  # ssm's d, chosen the same way
    oracle = avoid[avoid["controller"] == "oracle"].iloc[0]
    assert oracle["cost_vs_oracle"] == 0.0
    assert oracle["of_oracle"] == 1.0 or not np.isfinite(oracle["of_oracle"])
    assert (project / RESULTS / "figures" / "avoid_tradeoff.png").stat().st_size > 10_000
    videos = sorted((project / RESULTS / "videos" / "avoid" / "plan").glob("ep*.mp4"))
    assert len(videos) == config["episodes"]["test"]


def test_audit_walks_the_closed_loop_back_to_the_simulator(project):
    res = audit(project, f"{RESULTS}/tables/avoid.csv")
    assert res.returncode == 0, res.stdout[-3000:]
    assert f"{RESULTS}/avoid/models/plan.safetensors" in res.stdout
    assert f"{RESULTS}/avoid/data/" in res.stdout


def test_a_model_without_plan_conditioning_is_refused_by_the_plan_controller(project):
    from dpm.avoid.controllers import load_stream
    from dpm.errors import InputError

    thesis = project / RESULTS / "models" / "pam" / "ConvLSTM-SA-D.safetensors"  # next action
    with pytest.raises(InputError, match="plan-conditioned") as err:
        load_stream(str(thesis), "plan", True)
    assert "ConvLSTM-SA-D.safetensors" in str(err.value)


def test_a_tau_outside_0_1_is_refused_naming_the_key(project):
    from dpm.config import parse_params
    from dpm.errors import InputError
    from dpm.params import avoid_stage_params

    config = tiny_config(project)
    config["avoid"]["taus"] = [0.5, 1.5]
    params = json.dumps(avoid_stage_params(config, "avoid", "bar1_cw", "plan"))
    with pytest.raises(InputError, match=r"avoid\.taus"):
        parse_params(params, "avoid")


def test_the_stream_setting_reaches_the_plan_run_and_a_bad_one_is_refused(project):
    from dpm.avoid.controllers import load_stream
    from dpm.config import parse_params
    from dpm.errors import InputError
    from dpm.pam.windowed import WindowedPAM
    from dpm.params import avoid_stage_params

    config = tiny_config(project)
    config["avoid"]["stream"] = "window"
    text = json.dumps(avoid_stage_params(config, "avoid", "bar1_cw", "plan"))
    params = parse_params(text, "avoid")
    assert params["stream"] == "window"
    model = project / RESULTS / "avoid" / "models" / "plan.safetensors"
    assert isinstance(load_stream(str(model), "plan", True, params["stream"]), WindowedPAM)
    config["avoid"]["stream"] = "sliding"
    with pytest.raises(InputError, match=r"avoid\.stream"):
        parse_params(json.dumps(avoid_stage_params(config, "avoid", "bar1_cw", "plan")), "avoid")


def test_avoid_branch_under_the_plan_controller_starts_from_its_closed_loop_states(project):
    """A DAgger-style round (dpm/avoid/branches.py): the plan controller at its validation tau
    drives the arm; the file is a branches file its model's inputs are recorded in."""
    from dpm.params import avoid_stage_params

    config = tiny_config(project)
    config["avoid"]["dagger"] = {"rounds": 1, "episodes": 1, "rate": 0.2}
    params = json.dumps(avoid_stage_params(config, "avoid_branch", "bar1_cw", "dagger"))
    model = project / RESULTS / "avoid" / "models" / "plan.safetensors"
    choice = project / RESULTS / "avoid" / "choice.json"
    out = project / "loop-branches.npz"
    base = ["dpm", "avoid-branch", "--params", params, "--seed", "0", "--scenario", "bar1_cw"]
    proc = subprocess.run(
        [*base, "--model", str(model), "--out", str(out)], capture_output=True, text=True
    )
    assert proc.returncode == 2 and "--choice" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not out.exists()
    proc = subprocess.run(
        [*base, "--model", str(model), "--choice", str(choice), "--out", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    data = np.load(out)
    assert len(data["t"]) >= 2 and data["states"].shape[0] >= 2 * len(data["t"])
    varied = np.load(project / RESULTS / "avoid" / "data" / "bar1_cw" / "branches.npz")
    assert not np.array_equal(data["states"][0, 0], varied["states"][0, 0])  # its own bars
    inputs = json.loads(Path(f"{out}.prov.json").read_text())["inputs"]
    assert str(model) in json.dumps(inputs) and str(choice) in json.dumps(inputs)


def test_a_dagger_round_branches_under_the_plan_controller_and_one_round_is_kept(project):
    """avoid.dagger (tiny: one round): round 1 branches under round 0's plan controller and
    trains on both rounds' branches; avoid-keep's kept model is what the plan test run read."""
    avoid = project / RESULTS / "avoid"
    sidecar = json.loads((avoid / "data/bar1_cw/branches-r1.npz.prov.json").read_text())
    argv = sidecar["argv"]
    assert argv[argv.index("--model") + 1].endswith("avoid/models/plan.safetensors")
    assert argv[argv.index("--choice") + 1].endswith("avoid/choice.json")
    train = json.loads((avoid / "models/plan-r1.safetensors.prov.json").read_text())["argv"]
    assert any(a.endswith("branches-r1.npz") for a in train)
    rounds = pd.read_csv(project / RESULTS / "tables/avoid_rounds.csv")
    assert rounds["round"].tolist() == [0, 1] and rounds["kept"].sum() == 1
    kept = int(rounds.loc[rounds["kept"], "round"].iloc[0])
    model = "plan.safetensors" if kept == 0 else "plan-r1.safetensors"
    assert (avoid / "models/plan-kept.safetensors").read_bytes() == (
        avoid / "models" / model
    ).read_bytes()
    test = json.loads((avoid / "runs/plan/bar1_cw/test.npz.prov.json").read_text())["argv"]
    assert test[test.index("--model") + 1].endswith("avoid/models/plan-kept.safetensors")
    assert test[test.index("--choice") + 1].endswith("avoid/choice-kept.json")
