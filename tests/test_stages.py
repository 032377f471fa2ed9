"""The stage registry (dpm/stages.py, dpm/params.py, dpm/imports.py): each stage's params are
exactly the keys it reads, its code hash exactly the files its imports reach (the rerun tests on
a whole workflow are in tests/test_reruns.py)."""

import json
import re
import shutil

import pytest
import yaml

from dpm.config import PROJECT_ROOT, parse_params, stage_of
from dpm.config import schema as config_schema
from dpm.errors import InputError
from dpm.imports import PACKAGE_DIR, sources
from dpm.params import stage_params
from dpm.provenance import Stage, code_hash
from dpm.stages import COMMANDS, STAGES

# Keys the workflow itself reads to shape the DAG (which jobs exist), not any stage's command.
# keys the workflow reads: the DAG's shape, and hri.label / hri.pam, which the HRI rules put
# into the shared stages' label / pam params (stage_params, hri=True)
WORKFLOW_KEYS = {"pam.grid", "pam.extra", "pam.baselines", "pam.seeds", "hri.grid", "hri.baselines"}
WORKFLOW_KEYS |= {"hri.label", "hri.pam"}
# the closed loop's DAG (which scenario trains its PAMs, which models and controllers exist) and
# the keys avoid.smk puts into simulate's and train_pam's params (avoid_stage_params)
WORKFLOW_KEYS |= {"avoid.scenario", "avoid.models", "avoid.controllers", "avoid.maneuvers"}
WORKFLOW_KEYS |= {"avoid.data", "avoid.pam", "avoid.train_scenarios"}


def _config():
    return yaml.safe_load((PROJECT_ROOT / "config.yaml").read_text())


def _copy(tmp_path):
    pkg = tmp_path / "dpm"
    shutil.copytree(PACKAGE_DIR, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return pkg


def _changed(pkg, edit) -> set[str]:
    before = {s: code_hash(s, pkg) for s in STAGES}
    edit()
    sources.cache_clear()
    return {s for s in STAGES if code_hash(s, pkg) != before[s]}


def _append(path, text):
    with open(path, "a") as f:
        f.write(text)


def test_code_hash_follows_the_imports(tmp_path):
    pkg = _copy(tmp_path)
    # avoid_branch: its DAgger-style rounds run the plan controller
    # avoid_keep: it checks each round's model file
    pam_users = {"train_pam", "evaluate", "figures", "predict", "avoid", "avoid_branch"}
    pam_users |= {"avoid_keep"}
    assert _changed(pkg, lambda: _append(pkg / "pam" / "model.py", "# c\n")) == pam_users
    # the native kernels' C source is code too: dpm/pam/fast reads it
    gates_c = pkg / "pam" / "fast" / "native" / "gates.c"
    assert _changed(pkg, lambda: _append(gates_c, "/* c */\n")) == pam_users
    # the label report's own module reruns the report, not the labels or their threshold
    changed = _changed(pkg, lambda: _append(pkg / "label" / "report.py", "# c\n"))
    assert "label_report" in changed and not {"label", "label_threshold", "train_pam"} & changed
    # a new module nobody imports reruns nothing; importing it from babble reruns babble
    (pkg / "extra.py").write_text("X = 1\n")
    assert _changed(pkg, lambda: _append(pkg / "extra.py", "# c\n")) == set()
    assert _changed(pkg, lambda: _append(pkg / "babble.py", "from dpm import extra\n")) == {
        "babble"
    }
    assert "babble" in _changed(pkg, lambda: _append(pkg / "extra.py", "# d\n"))


def test_a_package_init_reached_as_a_parent_runs_only_its_top_level(tmp_path):
    pkg = _copy(tmp_path)
    # dpm/label/__init__.py dispatches with function-local imports: label does not import report
    label = {p.name for p in sources("dpm.label.stage", pkg)}
    assert "report.py" not in label and "__init__.py" in label


def test_every_stage_is_registered_with_an_entry_and_a_section():
    import importlib

    assert set(COMMANDS.values()) == set(STAGES)  # one command a stage, one stage a command
    for command, name in COMMANDS.items():
        spec = STAGES[name]
        assert callable(getattr(importlib.import_module(spec.module), spec.function)), command
        assert sources(spec.module), f"{name}: {spec.module} has no source"
        if command not in ("audit", "crate", "predict"):
            assert stage_of(command) == name and spec.section is not None
    with pytest.raises(KeyError), Stage("no_such_stage", {}, inputs=[], outputs=[]):
        pass


def test_no_package_dispatches_again():
    # the registry names every entry function: no package __init__ picks one by args.command
    for init in PACKAGE_DIR.rglob("__init__.py"):
        assert "args.command" not in init.read_text(), init


def test_every_declared_key_is_named_in_the_stage_code():
    # a key declared but never read would rerun the stage for nothing: its name must occur in
    # the code the stage runs
    for name, spec in STAGES.items():
        if spec.reads == ("*",):
            continue
        text = "".join(p.read_text() for p in sources(spec.module) if p.suffix == ".py")
        for key in spec.reads:
            assert re.search(rf"[\"']{key}[\"']", text), f"{name} declares {key}, never reads it"


def test_every_config_key_is_read_by_a_stage_or_the_workflow():
    schema = config_schema()
    read = {f"{s.section}.{k}" for s in STAGES.values() for k in s.reads if s.section}
    whole = {s.section for s in STAGES.values() if s.reads == ("*",)}
    for section, sub in schema["properties"].items():
        if section in whole or "properties" not in sub:
            continue
        for key in sub["properties"]:
            dotted = f"{section}.{key}"
            assert dotted in read | WORKFLOW_KEYS, f"config key {dotted} is read by no stage"


def test_params_are_exactly_the_keys_read():
    config = _config()
    report = stage_params(config, "label_report")
    assert set(report) == {"score", "tolerance", "scenarios"}
    assert report["scenarios"]["bar1_cw"] == {
        "name": "1-Bar Clockwise",
        "train": True,
        "primary": True,
    }
    assert parse_params(json.dumps(report), "label_report") == report
    # a whole section is accepted; the stage gets (and its sidecar records) what it reads
    whole = {**config["label"], "scenarios": report["scenarios"]}
    assert parse_params(json.dumps(whole), "label_report") == report
    with pytest.raises(InputError, match=r"needs 'scenarios'"):
        parse_params(json.dumps(config["label"]), "label_report")
    with pytest.raises(InputError, match=r"'label\.tolerence': unknown key"):
        parse_params(json.dumps({**report, "tolerence": 2}), "label_report")
    with pytest.raises(InputError, match=r"config key 'label\.tolerance'"):
        parse_params(json.dumps({**report, "tolerance": -1}), "label_report")
    # pam.grid names the configurations: not a training param
    assert "grid" not in stage_params(config, "train_pam")
    # simulate reads its own scenario's definition, not the others'
    one = stage_params(config, "simulate", "bar1_ccw")["scenario"]
    assert one == {"slug": "bar1_ccw", **config["scenarios"]["bar1_ccw"]}


def test_an_hri_training_is_matched_against_the_hri_keys():
    # the HRI rules train with hri.pam in place of pam's keys; a sidecar in a hri/ folder is
    # checked (dpm audit, rebuild hints, profile match) against those, a bar model's against pam's
    from dpm.provenance import params_hash
    from dpm.recover import params_match

    config = _config()
    hri = stage_params(config, "train_pam", hri=True)
    assert hri["lr"] == config["hri"]["pam"]["lr"] != config["pam"]["lr"]
    assert stage_params(config, "hri_folds", hri=True) == stage_params(config, "hri_folds")
    record = {"stage": "train_pam", "params_hash": params_hash(hri)}
    assert params_match(
        {**record, "outputs": ["results/hri/models/ConvGRU-SA-D.safetensors"]}, config
    )
    assert not params_match(
        {**record, "outputs": ["results/models/pam/ConvGRU-SA-D.safetensors"]}, config
    )
