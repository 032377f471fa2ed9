"""The generalization overlay's scenario layout on the tiny profile (configs/generalize.yaml):
both single-bar directions train, the mirrored bars are test-only, and generalization.csv
says which scenarios the models saw in training."""

from __future__ import annotations

import shutil

import pandas as pd
import pytest
import yaml
from workflow_helpers import RESULTS, ROOT, planned_jobs, snakemake

pytestmark = pytest.mark.slow


def test_the_generalize_layout_trains_both_directions_and_scores_the_mirrored_bars(
    project, tmp_path
):
    scenarios = yaml.safe_load((ROOT / "configs" / "generalize.yaml").read_text())["scenarios"]
    for slug in ("mirror_cw", "mirror_ccw"):
        scenarios[slug]["episodes"] = {"test": 1}  # one episode each: the row, not its spread
    copy = tmp_path / "copy"
    shutil.copytree(project, copy, symlinks=True)
    overlay = copy / "generalize_layout.yaml"
    # unsorted: the order names the primary scenario
    # one configuration and no baseline: the layout is under test, not the grid
    grid = {"cells": ["ConvLSTM"], "conditioning": ["SA"], "modalities": ["D"]}
    layout = {"scenarios": scenarios, "pam": {"grid": grid, "baselines": []}}
    overlay.write_text(yaml.safe_dump(layout, sort_keys=False))
    target = f"{RESULTS}/tables/generalization.csv"
    jobs = planned_jobs(copy, overlays=(str(overlay),))
    # bar1_ccw gains train and val splits (and its test split reruns: simulate reads the whole
    # definition, train flag included); the mirrored bars get a test split each; every PAM
    # retrains on both directions; nothing upstream of the labels reruns
    assert jobs["simulate"] == 2 and jobs["simulate_test"] == 3 and jobs["train_pam"] >= 1
    assert not {"babble", "train_ddm", "label_threshold"} & set(jobs)
    snakemake(copy, target, overlays=(str(overlay),))
    gen = pd.read_csv(copy / target)
    seen = gen.drop_duplicates("scenario").set_index("scenario")["seen_in_training"]
    trained = {"1-Bar Clockwise", "1-Bar Anti-Clockwise"}
    assert {s for s, t in seen.items() if t} == trained
    assert {"1-Bar Mirrored, Clockwise", "1-Bar Mirrored, Anti-Clockwise"} <= set(seen.index)
    assert len(seen) == 8 and gen["MCC"].between(-1, 1).all()
    # bar1_cw, first in the config, stays the primary scenario although bar1_ccw sorts first
    test = pd.read_csv(copy / RESULTS / "tables" / "test.csv").set_index("config")
    primary = gen[gen["scenario"] == "1-Bar Clockwise"].set_index("config")
    assert (test.loc[primary.index, "MCC"] == primary["MCC"]).all()
