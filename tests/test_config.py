"""Bad config values stop the workflow at parse time with one line naming the key, exit 2."""

import json
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from dpm.config import derive_seed, merge, parse_params, validate_config
from dpm.errors import InputError

ROOT = Path(__file__).resolve().parents[1]

BAD_OVERLAYS = [
    ({"pam": {"epochs": -1}}, "pam.epochs"),
    ({"pam": {"grid": {"cells": ["ConvRNN"]}}}, "pam.grid.cells.0"),
    ({"pam": {"grid": {"modalities": ["RGB"]}}}, "pam.grid.modalities.0"),
    ({"simulate": {"resolution": "big"}}, "simulate.resolution"),
    ({"pam": {"horizons": 0}}, "pam.horizons"),
    ({"ddm": {"dropout": 1.0}}, "ddm.dropout"),
    ({"label": {"mc_passes": 0}}, "label.mc_passes"),
    ({"babble": {"sigma": -0.05}}, "babble.sigma"),
    ({"pam": {"epoch": 3}}, "pam.epoch"),
    ({"label": {"score": "median"}}, "label.score"),
    ({"seed": -3}, "seed"),
    ({"evaluate": {"saliency_config": "ConvLSTM-SA-RGB"}}, "evaluate.saliency_config"),
    ({"evaluate": {"saliency_horizon": 11}}, "evaluate.saliency_horizon"),
]


def _snakemake_dry_run(cwd: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["snakemake", "-n", "-q", "-j1", *extra], cwd=cwd, capture_output=True, text=True
    )


def _assert_one_line_error(res: subprocess.CompletedProcess, key: str) -> None:
    assert res.returncode == 2, res.stderr[-2000:]
    errors = [line for line in res.stderr.splitlines() if line.startswith("dpm: error:")]
    assert len(errors) == 1 and f"'{key}'" in errors[0], res.stderr[-2000:]
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize(("overlay", "key"), BAD_OVERLAYS, ids=[k for _, k in BAD_OVERLAYS])
def test_bad_value_stops_the_workflow(tmp_path, overlay, key):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(overlay))
    _assert_one_line_error(_snakemake_dry_run(ROOT, "--configfile", str(bad)), key)


def test_missing_section_stops_the_workflow(tmp_path):
    for name in ("Snakefile", "workflow", "profiles"):
        src = ROOT / name
        (shutil.copytree if src.is_dir() else shutil.copy)(src, tmp_path / name)
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    del config["evaluate"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(config))
    _assert_one_line_error(_snakemake_dry_run(tmp_path), "evaluate")


def test_default_profiles_are_valid():
    base = yaml.safe_load((ROOT / "config.yaml").read_text())
    validate_config(base)
    for overlay in sorted((ROOT / "configs").glob("*.yaml")):
        merged = yaml.safe_load((ROOT / "config.yaml").read_text())
        merge(merged, yaml.safe_load(overlay.read_text()) or {})  # recursive, as Snakemake
        validate_config(merged)


def test_stage_params_are_checked_by_the_stage_itself():
    with pytest.raises(InputError, match="'label.mc_passes': missing"):
        parse_params('{"score": "bound", "quantile": 0.9}', "label")
    with pytest.raises(InputError, match="not valid JSON"):
        parse_params("{nope", "label")


def test_derive_seed_is_stable_and_separates_uses():
    assert derive_seed(0, "simulate", "bar1_cw", "train") == derive_seed(
        0, "simulate", "bar1_cw", "train"
    )
    assert derive_seed(0, "simulate", "bar1_cw", "test") != derive_seed(
        0, "simulate", "bar1_cw", "train"
    )
    assert 0 <= derive_seed(123, "x") < 2**31


def test_a_name_outside_the_grid_is_refused_with_the_nearest_one():
    config = yaml.safe_load((ROOT / "config.yaml").read_text())
    config["evaluate"]["saliency_config"] = "ConvLTSM-SA-D"
    with pytest.raises(InputError) as err:
        validate_config(config)
    msg = str(err.value)
    assert msg.startswith("config key 'evaluate.saliency_config': 'ConvLTSM-SA-D' is not")
    assert "did you mean 'ConvLSTM-SA-D'?" in msg


def _label_argv(*config: str) -> list[str]:
    io = ["--ddm", "d.safetensors", "--thresholds", "t.json", "--data", "x.npz", "--out", "y.npz"]
    return ["label", *io, "--configfile", *config]


def test_a_stage_takes_its_section_from_the_configfile(monkeypatch):
    from dpm.cli import build_parser, without_configfile
    from dpm.config import fill_from_configfile, load_config

    monkeypatch.chdir(ROOT)
    args = build_parser().parse_args(_label_argv("configs/tiny.yaml"))
    assert args.params is None and args.seed is None
    words = fill_from_configfile(args, "label")
    expected = load_config(["configs/tiny.yaml"])
    # exactly the keys `dpm label` reads (dpm/stages.py): not the report's label.tolerance
    label = {k: v for k, v in expected["label"].items() if k != "tolerance"}
    assert json.loads(args.params) == label and args.seed == expected["seed"]
    assert words == ["--params", args.params, "--seed", str(expected["seed"])]
    assert without_configfile(_label_argv("a.yaml", "b.yaml"))[-2:] == ["--out", "y.npz"]


def test_misspelled_and_missing_keys_are_reported_at_once(tmp_path, monkeypatch, capsys):
    from dpm.cli import main

    monkeypatch.chdir(ROOT)
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"label": {"mc_pases": 3, "quantil": 0.9}, "pam": {"epoch": 2}}))
    assert main(_label_argv(str(bad))) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    for key, near in (
        ("label.mc_pases", "label.mc_passes"),
        ("label.quantil", "label.quantile"),
        ("pam.epoch", "pam.epochs"),
    ):
        assert f"'{key}': unknown key (did you mean '{near}'?)" in lines[0]


def test_params_without_a_seed_is_refused(capsys):
    from dpm.cli import main

    io = ["--ddm", "d", "--thresholds", "t", "--data", "x", "--out", "y"]
    assert main(["label", "--params", "{}", *io]) == 2
    assert "--seed: required" in capsys.readouterr().err


def test_the_primary_scenario_survives_the_sorted_params_json() -> None:
    """With bar1_cw and bar1_ccw both training, bar1_cw (first in the config) stays primary
    after the --params JSON sorts the slugs (bar1_ccw < bar1_cw); only it is marked."""
    from dpm.config import defaults
    from dpm.scenarios import catalogue, primary, training

    scenarios = defaults()["scenarios"]
    merge(scenarios, {"bar1_ccw": {"train": True}})
    sent = json.loads(json.dumps(catalogue(scenarios), sort_keys=True))
    assert list(sent)[:2] == ["bar1_ccw", "bar1_cw"]  # what the stage receives
    assert primary(sent) == "bar1_cw" and training(sent) == ["bar1_cw", "bar1_ccw"]
    assert [s for s, d in sent.items() if "primary" in d] == ["bar1_cw"]


def test_overlays_merge_in_snakemakes_key_order(tmp_path) -> None:
    """load_config orders keys as Snakemake's own merge does (its workflow starts from the
    overlays, merges config.yaml in and the overlays again), so `dpm --configfile` and the
    workflow send a stage the same scenarios catalogue."""
    import copy

    from snakemake.utils import update_config

    from dpm.config import load_config

    root = Path(__file__).resolve().parents[1]
    overlay = "configs/generalize.yaml"
    ours = load_config([overlay], root=root)
    theirs = copy.deepcopy(yaml.safe_load((root / overlay).read_text()))
    update_config(theirs, yaml.safe_load((root / "config.yaml").read_text()))
    update_config(theirs, yaml.safe_load((root / overlay).read_text()))
    assert ours == theirs and list(ours["scenarios"]) == list(theirs["scenarios"])
    assert list(ours["scenarios"])[:2] == ["bar1_cw", "bar1_ccw"]
