"""Sidecars, code hashes and `dpm audit` on a small chain of real Stage runs."""

import json
from pathlib import Path

import numpy as np
import pytest

from dpm import audit
from dpm.io import save_json, save_npz, sha256
from dpm.provenance import Stage, code_hash, sidecar_path


@pytest.fixture
def chain(tmp_path, monkeypatch):
    """raw.npz --babble--> mid.npz --label--> top.json, with sidecars, in tmp_path."""
    monkeypatch.chdir(tmp_path)
    with Stage("babble", {"steps": 3}, inputs=[], outputs=["raw.npz"], seeds={"seed": 1}):
        save_npz("raw.npz", {"x": np.arange(3)})
    seeds = {"seed": 1}
    with Stage("label", {"quantile": 0.9}, inputs=["raw.npz"], outputs=["mid.npz"], seeds=seeds):
        save_npz("mid.npz", {"y": np.arange(3) * 2})
    with Stage("label", {"quantile": 0.9}, inputs=["mid.npz"], outputs=["top.json"]):
        save_json("top.json", {"ok": True})
    return tmp_path


def test_sidecar_records_hashes_params_and_versions(chain):
    rec = json.loads(sidecar_path("mid.npz").read_text())
    assert rec["inputs"] == {"raw.npz": sha256("raw.npz")}
    assert rec["outputs"] == {"mid.npz": sha256("mid.npz")}
    assert rec["params"] == {"quantile": 0.9} and len(rec["params_hash"]) == 16
    assert rec["code_hash"] == code_hash("label")
    assert {"python", "numpy", "torch", "mujoco", "dpm"} <= set(rec["versions"])
    assert rec["wall_s"] >= 0 and "commit" in rec["git"] and rec["host"]


def test_failed_stage_leaves_no_outputs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError), Stage("label", {}, inputs=[], outputs=["a.npz", "b.npz"]):
        save_npz("a.npz", {"x": np.zeros(1)})
        raise ValueError("second output never written")
    assert not Path("a.npz").exists() and not sidecar_path("a.npz").exists()


def test_audit_passes_on_an_intact_chain(chain):
    nodes = audit.walk("top.json", None)
    assert set(nodes) == {"top.json", "mid.npz", "raw.npz"}
    assert all(not n.problems for n in nodes.values())
    tree = audit.render_tree("top.json", nodes)
    assert tree[0].startswith("top.json") and "raw.npz" in tree[-1]


def test_audit_names_a_changed_input_and_a_missing_sidecar(chain):
    save_npz("raw.npz", {"x": np.arange(4)})  # bytes no longer what mid.npz's sidecar recorded
    sidecar_path("top.json").unlink()
    nodes = audit.walk("mid.npz", None)
    assert any("input raw.npz changed" in p for p in nodes["mid.npz"].problems)
    assert any("bytes differ" in p for p in nodes["raw.npz"].problems)
    assert any("sidecar" in p for p in audit.walk("top.json", None)["top.json"].problems)


def test_audit_flags_other_params_and_seed(chain):
    config = {"seed": 2, "label": {"quantile": 0.5}, "babble": {"steps": 3}}
    problems = audit.walk("mid.npz", config)["mid.npz"].problems
    assert any("other 'label' params" in p for p in problems)
    assert any("seed 1" in p for p in problems)
    assert not any("params" in p for p in audit.walk("raw.npz", config)["raw.npz"].problems)
