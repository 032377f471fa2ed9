"""Recovery on the tiny run (conftest's `project`): what audit assumes and fixes, the rebuild
command of an unreadable input, refused non-finite signals, a stage from the config file, the
venv's Snakemake without activation, and the run's Provenance Run Crate."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from workflow_helpers import RESULTS, TINY, audit, env_for, tiny_config

from dpm.io import sha256
from dpm.params import stage_params

pytestmark = pytest.mark.slow
JOB_RECORDS = ("logs", "benchmarks")  # Snakemake's, not artifacts: no sidecars, not in the crate


def test_audit_reads_the_profile_of_the_folder_and_names_it(project):
    res = audit(project, f"{RESULTS}/tables/test.csv", overlay=False)
    assert res.returncode == 0, res.stdout[-2000:]
    first = res.stdout.splitlines()[0]
    assert first == (
        f"config: config.yaml + {TINY} (the profile of that folder; results folder {RESULTS}/)"
    )
    # Another profile named by hand: every drifted artifact counted, and the one that fits named
    paper = "configs/paper.yaml"
    res = audit(project, f"{RESULTS}/tables/test.csv", "--configfile", paper, overlay=False)
    assert res.returncode == 1
    lines = res.stdout.splitlines()
    assert lines[0] == f"config: config.yaml + {paper} (given; results folder results-paper/)"
    summary = next(ln for ln in lines if " artifacts checked: " in ln)
    n_problems = sum(1 for ln in lines if ln.startswith(f"  {RESULTS}/"))
    assert n_problems > 0
    assert summary.endswith(f": {n_problems} problems in {n_problems} artifacts"), summary
    assert f"the run with --configfile {TINY}; audit with that" in res.stdout


def test_audit_fix_run_rebuilds_a_truncated_artifact(project):
    table = project / RESULTS / "tables" / "labels.csv"
    original = table.read_bytes()
    try:
        table.write_bytes(original[: len(original) // 2])
        res = audit(project, f"{RESULTS}/tables/labels.csv", "--fix")
        assert res.returncode == 1
        table_path = f"{RESULTS}/tables/labels.csv"
        fix = f"snakemake -j2 {table_path} --forcerun {table_path}"
        assert f"fix: {fix} --configfile {TINY}" in res.stdout.splitlines()
        res = audit(project, f"{RESULTS}/tables/labels.csv", "--fix", "--run")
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
    for side in sorted((project / RESULTS).rglob("*.prov.json")):
        rec = json.loads(side.read_text())
        if rec["argv"][1] == command and inp in rec["inputs"]:
            return rec
    raise AssertionError(f"no dpm {command} read {inp}")


def test_a_truncated_episode_file_fails_label_naming_the_rebuild(project, tmp_path):
    data = f"{RESULTS}/data/bar1_ccw/test.npz"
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
    data = f"{RESULTS}/data/bar1_cw/test.npz"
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


def test_the_venvs_snakemake_runs_without_activation(project):
    """`.venv/bin/snakemake` with no venv on PATH: the rules run the dpm of its Python."""
    table = project / RESULTS / "tables" / "labels.csv"
    before = table.read_bytes()
    env = dict(env_for(project), PATH="/usr/bin:/bin")
    snakemake_script = Path(sys.executable).parent / "snakemake"
    res = subprocess.run(
        [
            str(snakemake_script),
            "-j2",
            "--forcerun",
            f"{RESULTS}/tables/labels.csv",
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
    argv = ["label-threshold", "--configfile", TINY, "--ddm", f"{RESULTS}/models/ddm.safetensors"]
    argv += ["--babble", f"{RESULTS}/data/babble.npz", "--out", str(out)]
    res = subprocess.run(
        ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr[-2000:]
    assert out.read_bytes() == (project / RESULTS / "labels" / "thresholds.json").read_bytes()
    recorded = json.loads(Path(f"{out}.prov.json").read_text())["argv"]
    assert "--configfile" not in recorded and recorded[recorded.index("--seed") + 1] == "0"
    # exactly the keys label-threshold reads (dpm/stages.py)
    expected = stage_params(tiny_config(project), "label_threshold")
    assert json.loads(recorded[recorded.index("--params") + 1]) == expected


def test_the_runs_crate_holds_every_artifact_and_validates(project, tmp_path):
    from crate_validator import seed_cache, validate
    from rocrate.rocrate import ROCrate

    out = tmp_path / "crate"
    res = subprocess.run(
        ["dpm", "crate", RESULTS, str(out)],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    back = ROCrate(out)
    assert back.root_dataset["license"].id == "https://spdx.org/licenses/MIT"
    files = {e.id: e for e in back.get_entities() if "File" in e.type}
    for path in (project / RESULTS).rglob("*"):
        if path.is_file() and path.relative_to(project / RESULTS).parts[0] not in JOB_RECORDS:
            rel = str(path.relative_to(project))
            assert files[rel]["sha256"] == sha256(path), rel
    seed_cache(tmp_path / "http_cache")
    check = validate(out, tmp_path / "http_cache")
    assert check.returncode == 0, check.stdout[-4000:]
