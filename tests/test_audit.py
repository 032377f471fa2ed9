"""`dpm audit` reports: the config it assumed, problem counts, the fix command, the rebuild hint
of an unreadable artifact, and a quiet exit on a closed pipe."""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from dpm import audit
from dpm.errors import InputError
from dpm.io import load_npz, save_npz
from dpm.provenance import Stage
from dpm.recover import rebuild_hint

ROOT = Path(__file__).resolve().parents[1]
BASE = {"seed": 0, "babble": {"steps": 30}, "label": {"quantile": 0.9}}


def audit_args(path: str, *configfile: str, **flags: bool) -> argparse.Namespace:
    opts = {"json": False, "reproduce": False, "fix": False, "run": False, **flags}
    return argparse.Namespace(path=path, configfile=list(configfile), **opts)


@pytest.fixture
def project(tmp_path, monkeypatch):
    """A project folder (Snakefile, config.yaml, configs/small.yaml) whose results/ chain was
    made under the overlay: babble -> results/data/raw.npz -> label -> results/labels/top.npz."""
    monkeypatch.chdir(tmp_path)
    Path("Snakefile").write_text("")
    Path("config.yaml").write_text(yaml.safe_dump(BASE))
    Path("configs").mkdir()
    Path("configs/small.yaml").write_text(yaml.safe_dump({"babble": {"steps": 3}}))
    raw, top = "results/data/raw.npz", "results/labels/top.npz"
    with Stage("babble", {"steps": 3}, inputs=[], outputs=[raw], seeds={"seed": 0}):
        save_npz(raw, {"x": np.arange(3)})
    with Stage("label", {"quantile": 0.9}, inputs=[raw], outputs=[top], seeds={"seed": 0}):
        save_npz(top, {"y": np.arange(3)})
    return tmp_path


def test_summary_names_the_config_counts_problems_and_the_profile_that_fits(project, capsys):
    assert audit.main(audit_args("results/labels/top.npz")) == 1
    out = capsys.readouterr().out
    # both profiles write results/: the one of config.yaml alone, which the artifact fits
    first = "config: config.yaml (the profile of that folder; results folder results/)"
    assert out.splitlines()[0] == first
    assert "2 artifacts checked: 1 problems in 1 artifacts" in out
    assert "made with other 'babble' params" in out
    assert "note: every artifact matches the params of the run with --configfile configs/sm" in out
    assert audit.main(audit_args("results/labels/top.npz", "configs/small.yaml")) == 0
    out = capsys.readouterr().out
    assert out.startswith("config: config.yaml + configs/small.yaml")
    assert "2 artifacts checked: all match" in out and "note:" not in out


def test_fix_prints_the_snakemake_command_that_rebuilds(project, capsys):
    raw = Path("results/data/raw.npz")
    raw.write_bytes(raw.read_bytes()[:20])  # truncated
    assert audit.main(audit_args("results/labels/top.npz", "configs/small.yaml", fix=True)) == 1
    fix = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("fix: ")]
    assert fix == [
        "fix: snakemake -j2 results/labels/top.npz --forcerun results/labels/top.npz "
        "results/data/raw.npz --configfile configs/small.yaml"
    ]
    raw.unlink()  # missing: snakemake makes it without being forced
    audit.main(audit_args("results/labels/top.npz", "configs/small.yaml", fix=True))
    out = capsys.readouterr().out
    assert "fix: snakemake -j2 results/labels/top.npz --configfile configs/small.yaml" in out
    assert "results/data/raw.npz: file is missing" in out


def test_an_unreadable_artifact_names_its_rebuild_command(project):
    raw = Path("results/data/raw.npz")
    raw.write_bytes(raw.read_bytes()[:20])
    with pytest.raises(InputError) as err:
        load_npz(raw)
    msg = str(err.value) + rebuild_hint(err.value.artifact)  # what the CLI prints (dpm/cli.py)
    assert "\n" not in msg and msg.startswith("results/data/raw.npz: not a readable .npz file")
    assert msg.endswith(
        "; rebuild it: snakemake -j2 --force results/data/raw.npz --configfile configs/small.yaml"
    )
    raw.unlink()
    with pytest.raises(InputError) as err:
        load_npz(raw)
    hint = rebuild_hint(err.value.artifact)
    assert hint.startswith("; rebuild it: snakemake -j2 results/data/raw")


def test_a_profiles_own_folder_names_that_profile(project, capsys):
    # configs/other.yaml writes results-other/: its files are rebuilt and audited with it
    Path("configs/other.yaml").write_text(yaml.safe_dump({"results": "results-other"}))
    raw = "results-other/data/raw.npz"
    with Stage("babble", {"steps": 30}, inputs=[], outputs=[raw], seeds={"seed": 0}):
        save_npz(raw, {"x": np.arange(3)})
    Path(raw).write_bytes(b"not a zip")
    with pytest.raises(InputError) as err:
        load_npz(raw)
    assert re.search("rebuild it: .* --configfile configs/other.yaml$", rebuild_hint(raw))
    assert Path(err.value.artifact) == Path(raw)
    Path(raw).unlink()
    with Stage("babble", {"steps": 30}, inputs=[], outputs=[raw], seeds={"seed": 0}):
        save_npz(raw, {"x": np.arange(3)})
    assert audit.main(audit_args(raw)) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first == (
        "config: config.yaml + configs/other.yaml (the profile of that folder; "
        "results folder results-other/)"
    )


def test_outside_a_project_the_error_has_no_hint(tmp_path):
    bad = tmp_path / "results" / "x.npz"
    bad.parent.mkdir()
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError) as err:
        load_npz(bad)
    assert "rebuild" not in str(err.value)


def test_a_closed_pipe_ends_quietly(project):
    read, write = os.pipe()
    os.close(read)  # the reader is gone before the first byte: every write fails with EPIPE
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "dpm", "audit", "--json", "results/labels/top.npz"],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    os.close(write)
    assert res.returncode == 141 and res.stderr == ""
