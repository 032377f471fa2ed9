"""`dpm crate`: a run's sidecars as a Provenance Run Crate, read back and validated."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pytest
import yaml
from crate_validator import seed_cache, validate
from rocrate.rocrate import ROCrate

from dpm import crate
from dpm.errors import InputError
from dpm.io import load_json, save_json, save_npz, sha256
from dpm.provenance import Stage


@pytest.fixture
def run(tmp_path, monkeypatch):
    """A project with a two-stage run: babble -> results/data/raw.npz -> label -> two outputs."""
    monkeypatch.chdir(tmp_path)
    Path("Snakefile").write_text("# the workflow\n")
    Path("config.yaml").write_text(yaml.safe_dump({"seed": 0, "babble": {"steps": 3}}))
    raw = "results/data/raw.npz"
    outs = ["results/labels/a.npz", "results/tables/b.json"]
    argv = ["dpm", "babble", "--out", raw]
    with Stage("babble", {"steps": 3}, inputs=[], outputs=[raw], seeds={"seed": 0}, argv=argv):
        save_npz(raw, {"x": np.arange(3)})
    argv = ["dpm", "label", "--data", raw]
    with Stage("label", {"q": 0.9, "grid": [1, 2]}, inputs=[raw], outputs=outs, argv=argv):
        save_npz(outs[0], {"y": np.arange(3)})
        save_json(outs[1], {"n": 3})
    return tmp_path


def test_every_artifact_is_a_file_with_its_sha256_and_its_action(run):
    crate.main(argparse.Namespace(results="results", out="crate"))
    back = ROCrate("crate")
    files = {e.id: e for e in back.get_entities() if "File" in e.type}
    artifacts = ["results/data/raw.npz", "results/labels/a.npz", "results/tables/b.json"]
    for path in artifacts + [f"{a}.prov.json" for a in artifacts] + ["config.yaml"]:
        assert files[path]["sha256"] == sha256(path) == sha256(Path("crate", path))
    actions = [e for e in back.get_entities() if e.type == "CreateAction"]
    label = next(a for a in actions if a.get("instrument") and a["instrument"].id == "#tool-label")
    assert {e.id for e in label["result"]} == set(artifacts[1:])
    objects = {e.id: e for e in label["object"]}
    assert "results/data/raw.npz" in objects
    values = {e["name"]: e["value"] for e in objects.values() if e.type == "PropertyValue"}
    assert values["params.q"] == 0.9 and values["params.grid"] == "[1, 2]"
    assert label["startTime"] <= label["endTime"] and label["description"].startswith("dpm label")
    tool = label["instrument"]
    assert tool["name"] == "dpm label" and tool["softwareVersion"]
    assert {s["name"] for s in tool["softwareRequirements"]} >= {"python", "numpy", "torch"}
    assert back.mainEntity.id == "Snakefile"


def test_the_same_results_give_the_same_metadata_bytes(run):
    for out in ("a", "b"):
        crate.main(argparse.Namespace(results="results", out=out))
    first, second = (Path(out, "ro-crate-metadata.json").read_bytes() for out in ("a", "b"))
    assert first == second
    ended = max(load_json(side)["ended"] for side in Path("results").rglob("*.prov.json"))
    assert ROCrate("a").root_dataset["datePublished"] == ended


def test_roc_validator_accepts_the_crate_offline(run):
    crate.main(argparse.Namespace(results="results", out="crate"))
    seed_cache(run / "http_cache")
    res = validate(run / "crate", run / "http_cache")
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    assert "is a valid provenance-run-crate-0.5" in res.stdout


def test_a_folder_without_sidecars_or_a_full_target_is_refused(run):
    Path("empty").mkdir()
    with pytest.raises(InputError, match="no .prov.json sidecars"):
        crate.build(Path("empty"), Path("crate"))
    Path("full").mkdir()
    (Path("full") / "x").write_text("x")
    with pytest.raises(InputError, match="not empty"):
        crate.main(argparse.Namespace(results="results", out="full"))
