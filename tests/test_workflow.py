"""The whole DAG on configs/tiny.yaml, in a throwaway copy of the project.

One full run is shared by the tests below: table shapes, audit, reruns of only what a change
touches, refusal of truncated inputs, recovery after SIGKILL; a second fresh run checks that the
same config gives the same bytes.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import TINY, artifacts, copy_project, env_for, planned_jobs, snakemake

from dpm.io import sha256
from dpm.scenarios import SCENARIOS

pytestmark = pytest.mark.slow

UPSTREAM = {"babble", "simulate", "train_ddm", "label"}


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> Path:
    proj = copy_project(tmp_path_factory.mktemp("tiny"))
    t0 = time.time()
    snakemake(proj)
    (proj / "wall_s.txt").write_text(f"{time.time() - t0:.1f}\n")
    return proj


def tiny_config(proj: Path) -> dict:
    merged = yaml.safe_load((proj / "config.yaml").read_text())
    for key, value in yaml.safe_load((proj / TINY).read_text()).items():
        if isinstance(value, dict):
            merged[key].update(value)
        else:
            merged[key] = value
    return merged


def test_tables_have_the_thesis_shapes(project):
    cfg = tiny_config(project)
    n_cfg = (
        len(cfg["pam"]["grid"]["cells"])
        * len(cfg["pam"]["grid"]["conditioning"])
        * len(cfg["pam"]["grid"]["modalities"])
    )
    tables = project / "results" / "tables"
    cols = ["config", "true+", "pred+", "precision", "recall", "MCC", "threshold", "AUC"]
    for name in ("test.csv", "train.csv"):
        df = pd.read_csv(tables / name)
        assert list(df.columns) == cols and len(df) == n_cfg
        assert df["MCC"].is_monotonic_decreasing
    protocols = pd.read_csv(tables / "test_protocols.csv")
    assert len(protocols) == n_cfg * 4
    horizons = pd.read_csv(tables / "horizons.csv")
    assert len(horizons) == cfg["pam"]["horizons"] + 1
    assert horizons["horizon"].iloc[-1] == "Overall"
    gen = pd.read_csv(tables / "generalization.csv")
    assert gen["scenario"].nunique() == 6 and {"precision", "recall", "MCC"} <= set(gen.columns)
    labels = pd.read_csv(tables / "labels.csv")
    assert set(labels["score"]) == {"thesis", "bound"}
    # every table names a scenario the thesis' way ("1-Bar Clockwise", not bar1_cw)
    assert list(labels["scenario"].unique()) == list(gen["scenario"].unique())
    assert set(labels["scenario"]) == set(SCENARIOS.values())
    assert list(pd.read_csv(tables / "ddm_grid.csv").columns)


def test_wall_time_is_within_the_tiny_budget(project):
    assert float((project / "wall_s.txt").read_text()) < 180


def test_a_full_run_leaves_nothing_to_do(project):
    assert planned_jobs(project) == {}


def _with_overlay(project: Path, overlay: dict) -> dict[str, int]:
    path = project / "overlay.yaml"
    path.write_text(yaml.safe_dump(overlay))
    return planned_jobs(project, overlays=(str(path),))


def test_pam_epochs_reruns_training_onward_only(project):
    epochs = tiny_config(project)["pam"]["epochs"]
    jobs = _with_overlay(project, {"pam": {"epochs": epochs + 1}})
    assert "train_pam" in jobs and "evaluate" in jobs
    assert not UPSTREAM & set(jobs)


def test_editing_pam_code_reruns_training_onward_only(project):
    target = project / "dpm" / "pam" / "__init__.py"
    original = target.read_text()
    try:
        target.write_text(original + "# a comment\n")
        jobs = planned_jobs(project)
    finally:
        target.write_text(original)
    assert "train_pam" in jobs and not UPSTREAM & set(jobs)


def test_simulate_section_reruns_simulation_onward(project):
    steps = tiny_config(project)["simulate"]["steps"]
    jobs = _with_overlay(project, {"simulate": {"steps": steps + 5}})
    assert {"simulate", "label", "train_pam", "evaluate"} <= set(jobs)
    assert "babble" not in jobs and "train_ddm" not in jobs


def test_ddm_section_reruns_ddm_onward_not_simulation(project):
    epochs = tiny_config(project)["ddm"]["epochs"]
    jobs = _with_overlay(project, {"ddm": {"epochs": epochs + 1}})
    assert {"train_ddm", "label", "train_pam"} <= set(jobs)
    assert "simulate" not in jobs and "babble" not in jobs


def _audit(project: Path, *args: str, overlay: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["dpm", "audit", *args, *(["--configfile", TINY] if overlay else [])],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )


def test_audit_walks_back_to_the_simulator(project):
    res = _audit(project, "results/tables/test.csv")
    assert res.returncode == 0, res.stdout[-3000:]
    assert "results/data/bar1_cw/test.npz" in res.stdout and "[simulate" in res.stdout
    report = json.loads(_audit(project, "results/tables/test.csv", "--json").stdout)
    assert report["ok"] and "results/data/babble.npz" in report["artifacts"]


def test_audit_names_a_file_whose_bytes_changed(project):
    victim = project / "results" / "labels" / "bar1_cw" / "test.npz"
    original = victim.read_bytes()
    try:
        victim.write_bytes(original + b"\0")
        res = _audit(project, "results/tables/test.csv")
    finally:
        victim.write_bytes(original)
    assert res.returncode == 1
    assert "results/labels/bar1_cw/test.npz" in res.stdout


def test_audit_reproduce_reruns_the_recorded_command(project):
    res = _audit(project, "results/tables/test.csv", "--reproduce")
    assert res.returncode == 0, res.stdout[-3000:]
    assert "reproduced: bytes identical" in res.stdout


def test_audit_names_the_config_it_assumed_and_the_profile_that_fits(project):
    res = _audit(project, "results/tables/test.csv", overlay=False)
    assert res.returncode == 1
    lines = res.stdout.splitlines()
    assert lines[0] == "config: config.yaml (no --configfile overlay)"
    summary = next(ln for ln in lines if " artifacts checked: " in ln)
    n_problems = sum(1 for ln in lines if ln.startswith("  results/"))
    assert summary.endswith(f": {n_problems} problems in {n_problems} artifacts"), summary
    assert f"the run with --configfile {TINY}; audit with that" in res.stdout


def test_audit_fix_run_rebuilds_a_truncated_artifact(project):
    table = project / "results" / "tables" / "labels.csv"
    original = table.read_bytes()
    try:
        table.write_bytes(original[: len(original) // 2])
        res = _audit(project, "results/tables/labels.csv", "--fix")
        assert res.returncode == 1
        fix = "snakemake -j2 results/tables/labels.csv --forcerun results/tables/labels.csv"
        assert f"fix: {fix} --configfile {TINY}" in res.stdout.splitlines()
        res = _audit(project, "results/tables/labels.csv", "--fix", "--run")
        assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
        assert "after the fix: " in res.stdout and res.stdout.rstrip().endswith("all match")
        assert table.read_bytes() == original
    finally:
        table.write_bytes(original)


def _rerun(project: Path, command: str, inp: str, bad: Path, out_dir: Path):
    """The recorded `dpm <command>` of the tiny run with input `inp` replaced by `bad`."""
    rec = _command_reading(project, command, inp)
    outs = set(rec["outputs"])
    argv = [str(bad) if a == inp else a for a in rec["argv"][1:]]
    argv = [str(out_dir / Path(a).name) if a in outs else a for a in argv]
    return subprocess.run(
        ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
    )


def _command_reading(project: Path, command: str, inp: str) -> dict:
    """The sidecar record of a `dpm <command>` run of the tiny run that read `inp`."""
    for side in sorted((project / "results").rglob("*.prov.json")):
        rec = json.loads(side.read_text())
        if rec["argv"][1] == command and inp in rec["inputs"]:
            return rec
    raise AssertionError(f"no dpm {command} read {inp}")


def test_a_truncated_episode_file_fails_label_naming_the_rebuild(project, tmp_path):
    data = "results/data/bar1_ccw/test.npz"
    rec = _command_reading(project, "label", data)
    victim = project / data
    original = victim.read_bytes()
    argv = [str(tmp_path / "out.npz") if a in rec["outputs"] else a for a in rec["argv"][1:]]
    try:
        victim.write_bytes(original[: len(original) // 2])
        res = subprocess.run(
            ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
        )
    finally:
        victim.write_bytes(original)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 1, res.stderr[-2000:]
    assert lines[0].startswith(f"dpm label: error: {data}: not a readable .npz file")
    assert lines[0].endswith(f"; rebuild it: snakemake -j2 --force {data} --configfile {TINY}")


def test_a_nan_joint_velocity_is_refused_by_every_stage_that_reads_it(project, tmp_path):
    data = "results/data/bar1_cw/test.npz"
    with np.load(project / data) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["states"][0, 5, 7] = np.nan  # joint 1's velocity, episode 0, step 5
    bad = tmp_path / "test.npz"
    np.savez(bad, **arrays)
    for command in ("label", "evaluate"):
        out_dir = tmp_path / command
        res = _rerun(project, command, data, bad, out_dir)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1, (command, res.stderr[-2000:])
        assert f"{bad}: array 'states' holds nan at index (0, 5, 7)" in lines[0]
        assert not out_dir.exists() or not any(out_dir.iterdir())


def _stage_commands(project: Path) -> dict[str, dict]:
    """One recorded command per stage, from the sidecars of the tiny run."""
    found: dict[str, dict] = {}
    for side in sorted((project / "results").rglob("*.prov.json")):
        rec = json.loads(side.read_text())
        found.setdefault(rec["argv"][1], rec)
    return found


def _truncate(src: Path, dst: Path) -> None:
    data = src.read_bytes()
    dst.write_bytes(data[: len(data) // 2])


def _wrong_shape(src: Path, dst: Path) -> None:
    """Well-formed files whose arrays / weights have the wrong shape."""
    if src.suffix == ".npz":
        with np.load(src) as npz:
            arrays = {k: npz[k].reshape(-1)[: max(1, npz[k].size // 2)] for k in npz.files}
        np.savez(dst, **arrays)
    elif src.suffix == ".json":  # the label thresholds: valid JSON, numbers missing
        dst.write_text(json.dumps({"thresholds": []}))
    else:
        import torch
        from safetensors import safe_open
        from safetensors.torch import save_file

        with safe_open(str(src), "pt") as f:
            meta, names = f.metadata(), list(f.keys())
        save_file({k: torch.zeros(1) for k in names}, str(dst), metadata=meta)


@pytest.mark.parametrize("corrupt", [_truncate, _wrong_shape], ids=["truncated", "wrong_shape"])
def test_bad_inputs_are_refused_with_one_line(project, tmp_path, corrupt):
    """Every input of every stage, corrupted in turn: exit 2, one line naming it, no output."""
    commands = _stage_commands(project)
    assert {"train-ddm", "label", "train-pam", "evaluate", "tables", "figures"} <= set(commands)
    for command, rec in commands.items():
        # one input of each kind (results/<kind>/...) per stage: the 32 predictions of `tables`
        # are read by the same code
        kinds = {(Path(i).parts[1], len(Path(i).parts)): i for i in reversed(list(rec["inputs"]))}
        for inp in kinds.values():
            bad = tmp_path / command / inp
            bad.parent.mkdir(parents=True, exist_ok=True)
            corrupt(project / inp, bad)
            out_dir = tmp_path / command / "out"
            argv = [str(bad) if a == inp else a for a in rec["argv"][1:]]
            outs = set(rec["outputs"]) | {str(Path(o).parent) for o in rec["outputs"]}
            argv = [str(out_dir / Path(a).name) if a in outs else a for a in argv]
            res = subprocess.run(
                ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
            )
            lines = res.stderr.strip().splitlines()
            assert res.returncode == 2, f"{command} with bad {inp}: {res.stderr[-2000:]}"
            assert len(lines) == 1 and Path(inp).name in lines[0], res.stderr[-2000:]
            assert not out_dir.exists() or not any(out_dir.iterdir())


def test_sigkill_during_training_then_rerun_recovers(project):
    name = sorted((project / "results" / "models" / "pam").glob("*.safetensors"))[0].name
    model = project / "results" / "models" / "pam" / name
    before = model.read_bytes()
    model.unlink()
    proc = subprocess.Popen(
        ["snakemake", "-j1", str(model.relative_to(project)), "--configfile", TINY],
        cwd=project,
        env=env_for(project),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and not _training_running(proc.pid):
        time.sleep(0.05)
    assert _training_running(proc.pid), "train-pam never started"
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not model.exists(), "the job was not killed halfway (model already written)"
    # What a user does after a hard kill: release snakemake's lock, rerun the incomplete job.
    snakemake(project, "--unlock")
    snakemake(project, "--rerun-incomplete", str(model.relative_to(project)))
    assert model.read_bytes() == before
    assert not list(model.parent.glob(f".{name}.*")), "atomic-write temporaries left behind"


def _training_running(pgid: int) -> bool:
    res = subprocess.run(["pgrep", "-g", str(pgid), "-f", "dpm train-pam"], capture_output=True)
    return res.returncode == 0


def test_two_fresh_runs_give_identical_artifacts(project, tmp_path_factory):
    again = copy_project(tmp_path_factory.mktemp("tiny_again"))
    snakemake(again)
    first, second = artifacts(project), artifacts(again)
    assert first.keys() == second.keys()
    differ = [k for k in first if first[k] != second[k]]
    assert differ == []


def test_the_venvs_snakemake_runs_without_activation(project):
    """`.venv/bin/snakemake` with no venv on PATH: the rules run the dpm of its Python."""
    table = project / "results" / "tables" / "labels.csv"
    before = table.read_bytes()
    env = dict(env_for(project), PATH="/usr/bin:/bin")
    snakemake_script = Path(sys.executable).parent / "snakemake"
    res = subprocess.run(
        [
            str(snakemake_script),
            "-j2",
            "--forcerun",
            "results/tables/labels.csv",
            "--configfile",
            TINY,
        ],
        cwd=project,
        env=env,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "label_report" in res.stderr and table.read_bytes() == before


def test_a_stage_run_by_hand_from_the_configfile_repeats_the_workflow(project, tmp_path):
    out = tmp_path / "thresholds.json"
    argv = ["label-threshold", "--configfile", TINY, "--ddm", "results/models/ddm.safetensors"]
    argv += ["--babble", "results/data/babble.npz", "--out", str(out)]
    res = subprocess.run(
        ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert out.read_bytes() == (project / "results" / "labels" / "thresholds.json").read_bytes()
    recorded = json.loads(Path(f"{out}.prov.json").read_text())["argv"]
    assert "--configfile" not in recorded and recorded[recorded.index("--seed") + 1] == "0"
    assert json.loads(recorded[recorded.index("--params") + 1]) == tiny_config(project)["label"]


def test_the_runs_crate_holds_every_artifact_and_validates(project, tmp_path):
    from crate_validator import seed_cache, validate
    from rocrate.rocrate import ROCrate

    out = tmp_path / "crate"
    res = subprocess.run(
        ["dpm", "crate", "results", str(out)],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    back = ROCrate(out)
    assert back.root_dataset["license"].id == "https://spdx.org/licenses/MIT"
    files = {e.id: e for e in back.get_entities() if "File" in e.type}
    for path in (project / "results").rglob("*"):
        if path.is_file():
            rel = str(path.relative_to(project))
            assert files[rel]["sha256"] == sha256(path), rel
    seed_cache(tmp_path / "http_cache")
    check = validate(out, tmp_path / "http_cache")
    assert check.returncode == 0, check.stdout[-4000:]
