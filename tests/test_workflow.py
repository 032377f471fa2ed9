"""The whole DAG on configs/tiny.yaml, in a throwaway copy of the project (conftest's `project`).

One full run is shared by the tests below: table shapes, audit, reruns of only what a change
touches, refusal of truncated inputs, recovery after SIGKILL; a second fresh run checks that the
same config gives the same bytes.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from workflow_helpers import (
    RESULTS,
    TINY,
    artifacts,
    audit,
    copy_project,
    env_for,
    planned_jobs,
    snakemake,
    tiny_config,
)

from dpm import metrics
from dpm.config import defaults, pam_configurations
from dpm.render.tables import MAIN_COLUMNS
from dpm.scenarios import catalogue, names
from dpm.scoring import load_predictions

pytestmark = pytest.mark.slow

UPSTREAM = {"babble", "simulate", "train_ddm", "label"}


def test_tables_have_the_thesis_shapes(project):
    cfg = tiny_config(project)
    n_cfg = len(pam_configurations(cfg["pam"]))  # ranked: the grid and pam.extra
    assert cfg["pam"]["baselines"] == ["SA-only"]
    n_models = n_cfg + 1  # then the SA-only baseline, trained and scored like them
    tables = project / RESULTS / "tables"
    for name in ("test.csv", "train.csv"):
        df = pd.read_csv(tables / name)
        assert list(df.columns) == MAIN_COLUMNS and len(df) == n_models + 1
        assert df["val_MCC"].iloc[:n_cfg].is_monotonic_decreasing  # selected on validation
        assert list(df["config"].iloc[-2:]) == ["SA-only", "persistence"]
        assert df["threshold"].iloc[-2] != 1.0  # SA-only's own val threshold, not a rule's
        _check_intervals(df, ("precision", "recall", "MCC", "MCC_onset", "MCC_set"))
    protocols = pd.read_csv(tables / "test_protocols.csv")
    assert len(protocols) == (n_models + 1) * 4
    _check_intervals(protocols, ("precision", "recall", "MCC", "MCC_onset"))
    horizons = pd.read_csv(tables / "horizons.csv")
    assert len(horizons) == cfg["pam"]["horizons"] + 1
    assert horizons["horizon"].iloc[-1] == "Overall"
    assert horizons["config"].iloc[0] == pd.read_csv(tables / "test.csv")["config"].iloc[0]
    _check_intervals(horizons, ("precision", "recall", "MCC", "MCC_onset"))
    gen = pd.read_csv(tables / "generalization.csv")
    assert gen["scenario"].nunique() == 6 and len(gen) == (n_models + 1) * 6
    _check_intervals(gen, ("precision", "recall", "MCC", "MCC_onset", "MCC_set"))
    seen = gen.drop_duplicates("scenario").set_index("scenario")["seen_in_training"]
    assert len(seen) == 6 and {s for s, t in seen.items() if t} == {"1-Bar Clockwise"}
    lead = pd.read_csv(tables / "lead_times.csv")
    k = cfg["pam"]["horizons"]
    assert len(lead) == (n_models + 2) * 6 * (k + 1)
    assert {"anticipated_share", "fired_share", "lead_median", f"lead_{k}"} <= set(lead.columns)
    always = lead[(lead["config"] == "always-fires") & (lead["onsets"] > 0)]
    assert len(always) and (always["anticipated_share"] == 0).all()
    assert (always["fired_share"] == 1).all()
    labels = pd.read_csv(tables / "labels.csv")
    assert set(labels["score"]) == {"thesis", "bound"}
    # every table names a scenario the thesis' way ("1-Bar Clockwise", not bar1_cw)
    assert list(labels["scenario"].unique()) == list(gen["scenario"].unique())
    assert set(labels["scenario"]) == set(names(defaults()["scenarios"]).values())
    assert list(pd.read_csv(tables / "ddm_grid.csv").columns)


def _check_intervals(df: pd.DataFrame, names: tuple[str, ...]) -> None:
    for name in names:
        lo, mid, hi = df[f"{name}_lo"], df[name], df[f"{name}_hi"]
        assert ((lo <= mid + 1e-4) & (mid <= hi + 1e-4)).all(), name


def test_table_thresholds_reproduce_the_counts_of_the_saved_predictions(project):
    """Each row's threshold applied to the predictions it came from gives its counts exactly."""
    tables = project / RESULTS / "tables"
    runs = load_predictions(
        sorted((project / RESULTS / "predictions").rglob("*.npz")),
        catalogue(tiny_config(project)["scenarios"]),
    )
    for name, split in (("test", "test"), ("train", "train")):
        for _, row in pd.read_csv(tables / f"{name}.csv").iterrows():
            run = runs.get(row["config"], "bar1_cw", split)
            score = runs.scores(row["config"], run, "ddm")
            counts = metrics.confusion(run["label"], score, float(row["threshold"]))
            assert (counts.true_pos, counts.pred_pos) == (row["true+"], row["pred+"]), row
    prot = pd.read_csv(tables / "test_protocols.csv")
    for _, row in prot.iterrows():
        run = runs.get(row["config"], "bar1_cw", "test")
        y = run["label" if row["labels"] == "ddm" else "contact"]
        score = runs.scores(row["config"], run, row["labels"])
        counts = metrics.confusion(y, score, float(row["threshold"]))
        assert (counts.true_pos, counts.pred_pos) == (row["true+"], row["pred+"]), row


def test_results_page_renders_every_table_from_the_csvs(project):
    page = (project / RESULTS / "results.md").read_text()
    for name in ("test", "train", "test_protocols", "horizons", "generalization", "lead_times"):
        assert f"## {name}.csv" in page
    assert "## labels.csv" in page and "## ddm_grid.csv" in page
    assert "MCC [95 % CI]" in page and "threads per job: 1" in page and "```yaml" in page
    assert "logical CPUs" in page
    best = pd.read_csv(project / RESULTS / "tables" / "test.csv", dtype=str).iloc[0]
    assert f"| {best['config']} | {best['true+']} | {best['pred+']} |" in page
    assert f"{best['MCC']} [{best['MCC_lo']}, {best['MCC_hi']}]" in page
    caption = (project / "workflow" / "report" / "test.rst").read_text().split()[:8]
    assert " ".join(caption) in page


def test_every_table_has_its_caption_beside_it(project):
    tables = sorted((project / RESULTS / "tables").glob("*.csv"))
    assert any(t.stem.startswith("hri_") for t in tables)
    for table in tables:
        beside = (table.with_suffix(".md")).read_text()
        caption = (project / "workflow" / "report" / f"{table.stem}.rst").read_text().split()
        assert beside.startswith(f"# {table.name}\n\n{' '.join(caption[:6])}"), table.name
        assert f"results folder is `{RESULTS}/`" in beside
        assert f"## {table.name}" in (project / RESULTS / "results.md").read_text()


def test_another_profile_plans_only_in_its_own_folder(project, tmp_path):
    # The tiny run wrote nothing outside its folder: no results/, logs/ or benchmarks/ beside it
    # (a rule path that bypasses res() would leave one).
    assert not [n for n in ("results", "logs", "benchmarks") if (project / n).exists()]
    # The README's plain `snakemake -n` (the quick profile) in a finished tiny project: every
    # job it plans writes under results/, none touches the tiny run's folder.
    res = subprocess.run(
        ["snakemake", "--detailed-summary"],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-2000:]
    lines = res.stdout.splitlines()
    rows = lines[next(i for i, ln in enumerate(lines) if ln.startswith("output_file")) + 1 :]
    outputs = [ln.split("\t")[0] for ln in rows if ln.strip()]
    assert outputs and all(o.startswith("results/") for o in outputs), outputs[:5]
    # the report reads one profile's files and names its folder
    report = tmp_path / "report.html"
    snakemake(project, "--report", str(report))
    html = report.read_text(errors="ignore")
    assert "the results folder <tt" in html and f"{RESULTS}/</span>" in html


def test_a_full_run_leaves_nothing_to_do(project):
    assert planned_jobs(project) == {}


def _with_overlay(project: Path, overlay: dict) -> dict[str, int]:
    path = project / "overlay.yaml"
    path.write_text(yaml.safe_dump(overlay))
    return planned_jobs(project, overlays=(str(path),))


def test_seeds_overlay_trains_the_other_seeds_and_writes_seeds_csv(project):
    """pam.seeds [0, 1] (configs/seeds.yaml's layout, two seeds to stay tiny): only seed 1's
    models are trained (seed 0's plain-path models are reused, bytes unchanged), and seeds.csv
    has one row per model (and persistence) and one paired difference per pair."""
    cfg = tiny_config(project)
    models = project / RESULTS / "models" / "pam"
    before = {p.name: p.read_bytes() for p in models.glob("*.safetensors")}
    names = [*pam_configurations(cfg["pam"]), *cfg["pam"]["baselines"]]
    overlay = project / "overlay.yaml"
    overlay.write_text(yaml.safe_dump({"pam": {"seeds": [0, 1]}}))
    jobs = planned_jobs(project, overlays=(str(overlay),))
    assert jobs["train_pam"] == len(names) and jobs["seeds_table"] == 1 and "label" not in jobs
    try:
        snakemake(project, f"{RESULTS}/tables/seeds.csv", overlays=(str(overlay),))
        table = pd.read_csv(project / RESULTS / "tables" / "seeds.csv")
        assert {p.name: p.read_bytes() for p in models.glob("*.safetensors")} == before
        assert sorted(p.name for p in (models / "seed1").glob("*.safetensors")) == sorted(
            f"{n}.safetensors" for n in names
        )
        test = pd.read_csv(project / RESULTS / "tables" / "test.csv").set_index("config")
        rows = table[table["kind"] == "config"]
        assert list(rows["config"]) == list(test.index)
        assert (rows["seeds"] == 2).all() and len(table) == len(rows) * (len(rows) + 1) // 2
        _check_intervals(table, ("MCC",))
        diff = table[table["kind"] == "difference"]
        resolved = (diff["MCC_lo"] > 0) | (diff["MCC_hi"] < 0)
        assert (diff["resolved"].astype(str) == resolved.astype(str)).all()
        for _, row in rows.iterrows():  # seed 0's value is test.csv's headline MCC
            first = float(row["MCC_per_seed"].split(";")[0])
            assert abs(first - test.loc[row["config"], "MCC"]) < 2e-4, row["config"]
    finally:  # put the shared project back
        for sub in ("models/pam/seed1", "predictions/seed1"):
            shutil.rmtree(project / RESULTS / sub, ignore_errors=True)
        for name in ("seeds.csv", "seeds.csv.prov.json"):
            (project / RESULTS / "tables" / name).unlink(missing_ok=True)
        overlay.unlink()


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


def test_audit_walks_back_to_the_simulator(project):
    res = audit(project, f"{RESULTS}/tables/test.csv")
    assert res.returncode == 0, res.stdout[-3000:]
    assert f"{RESULTS}/data/bar1_cw/test.npz" in res.stdout and "[simulate" in res.stdout
    report = json.loads(audit(project, f"{RESULTS}/tables/test.csv", "--json").stdout)
    assert report["ok"] and f"{RESULTS}/data/babble.npz" in report["artifacts"]


def test_audit_names_a_file_whose_bytes_changed(project):
    victim = project / RESULTS / "labels" / "bar1_cw" / "test.npz"
    original = victim.read_bytes()
    try:
        victim.write_bytes(original + b"\0")
        res = audit(project, f"{RESULTS}/tables/test.csv")
    finally:
        victim.write_bytes(original)
    assert res.returncode == 1
    assert f"{RESULTS}/labels/bar1_cw/test.npz" in res.stdout


def test_audit_reproduce_reruns_the_recorded_command(project):
    res = audit(project, f"{RESULTS}/tables/test.csv", "--reproduce")
    assert res.returncode == 0, res.stdout[-3000:]
    assert "reproduced: bytes identical" in res.stdout


def _stage_commands(project: Path) -> dict[str, dict]:
    """One recorded command per stage, from the sidecars of the tiny run."""
    found: dict[str, dict] = {}
    for side in sorted((project / RESULTS).rglob("*.prov.json")):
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
    elif src.suffix == ".csv":  # a table: valid CSV, columns missing
        pd.read_csv(src).iloc[:, :1].to_csv(dst, index=False)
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
    expected = {"train-ddm", "label", "train-pam", "evaluate", "tables", "figures", "results-md"}
    expected |= {"avoid", "avoid-tau", "avoid-report"}
    assert expected <= set(commands)
    cases = []
    for command, rec in commands.items():
        # one input of each kind (results/<kind>/...) per stage: the 32 predictions of `tables`
        # are read by the same code
        kinds = {(Path(i).parts[1], len(Path(i).parts)): i for i in reversed(list(rec["inputs"]))}
        for inp in kinds.values():
            bad = tmp_path / command / inp
            bad.parent.mkdir(parents=True, exist_ok=True)
            corrupt(project / inp, bad)
            out_dir = tmp_path / command / f"out{len(cases)}"
            argv = [str(bad) if a == inp else a for a in rec["argv"][1:]]
            outs = set(rec["outputs"]) | {str(Path(o).parent) for o in rec["outputs"]}
            argv = [str(out_dir / Path(a).name) if a in outs else a for a in argv]
            cases.append((command, inp, argv, out_dir))

    def refuse(case):  # each case its own process: two at once, one per core
        command, inp, argv, out_dir = case
        res = subprocess.run(
            ["dpm", *argv], cwd=project, env=env_for(project), capture_output=True, text=True
        )
        return case, res

    with ThreadPoolExecutor(max_workers=2) as pool:
        for (command, inp, _, out_dir), res in pool.map(refuse, cases):
            lines = res.stderr.strip().splitlines()
            assert res.returncode == 2, f"{command} with bad {inp}: {res.stderr[-2000:]}"
            assert len(lines) == 1 and Path(inp).name in lines[0], res.stderr[-2000:]
            assert not out_dir.exists() or not any(out_dir.iterdir())


def test_sigkill_during_training_then_rerun_recovers(project):
    name = sorted((project / RESULTS / "models" / "pam").glob("*.safetensors"))[0].name
    model = project / RESULTS / "models" / "pam" / name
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
    """The bar experiment's chain to test.csv run twice from nothing (babble, simulation of
    every scenario, DDM, labels, every model's training and evaluation, the tables): every file
    the second run writes has the first run's bytes. (The shared CLIs are the HRI's and the
    closed loop's too; the closed loop's episodes repeat byte for byte in tests/test_avoid.py.)"""
    again = copy_project(tmp_path_factory.mktemp("tiny_again"))
    snakemake(again, f"{RESULTS}/tables/test.csv")
    first, second = artifacts(project), artifacts(again)
    assert len(second) > 50 and second.keys() <= first.keys()
    differ = [k for k in second if first[k] != second[k]]
    assert differ == []
