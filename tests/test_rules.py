"""The rule files' layout (the Snakefile an index, each stage's command written once), every
rule's shell line one `dpm` call, and Snakemake needing no activated venv to find it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from workflow_helpers import TINY

ROOT = Path(__file__).resolve().parents[1]
RULES = ROOT / "workflow" / "rules"


def test_the_snakefile_is_the_index_of_every_rule_file():
    snakefile = (ROOT / "Snakefile").read_text()
    included = re.findall(r'^include: "workflow/rules/(\S+)"$', snakefile, re.M)
    assert included[0] == "common.smk"  # the helpers, before every rule file that uses them
    assert sorted(included) == sorted(p.name for p in RULES.glob("*.smk"))
    nested = [
        p.name for p in RULES.glob("*.smk") if re.search(r"^\s*include:", p.read_text(), re.M)
    ]
    assert not nested, nested


def test_each_command_is_written_in_one_rule():
    # a shared stage is one rule; its HRI, learning-curve and closed-loop variants are
    # `use rule ... as ... with:`, which run the stage rule's own shell line
    text = "".join(p.read_text() for p in sorted(RULES.glob("*.smk")))
    commands = re.findall(r'^\s*"(?:LP_NUM_THREADS=\{threads\} )?dpm ([a-z-]+)', text, re.M)
    assert commands and len(commands) == len(set(commands)), sorted(commands)
    for stage in ("simulate", "label_threshold", "label", "train_pam", "evaluate"):
        assert len(re.findall(rf"^rule {stage}:$", text, re.M)) == 1, stage
    for variant in ("hri_label", "hri_train_pam", "hri_curve_train_pam", "avoid_train_pam"):
        assert re.search(rf"^use rule \w+ as {variant} with:$", text, re.M), variant


def test_the_workflow_plan_imports_neither_torch_nor_mujoco():
    # common.smk builds dpm.workflow.Plan at parse time: Snakemake's startup stays fast
    code = "import sys, dpm.workflow; print(sorted({'torch', 'mujoco'} & set(sys.modules)))"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.strip() == "[]", res.stdout + res.stderr


def test_every_shell_line_is_one_dpm_call():
    # no venv on PATH: parsing the workflow must not need an activated environment either
    env = dict(os.environ, PATH="/usr/bin:/bin", PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "snakemake", "-n", "-p", "-F", "--configfile", TINY],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    lines = [
        ln.removeprefix("Shell command: ")
        for ln in res.stdout.splitlines()
        if ln.startswith("Shell command: ") and ln != "Shell command: None"
    ]
    assert lines, res.stdout[-2000:]
    one_call = re.compile(r"^(LP_NUM_THREADS=\d+ )?dpm [a-z-]+ ")
    wrong = [ln for ln in lines if not one_call.match(ln) or len(re.findall(r"\bdpm ", ln)) != 1]
    assert not wrong, wrong[:3]


def test_python_dash_m_dpm_is_the_dpm_command():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    res = subprocess.run(
        [sys.executable, "-m", "dpm", "--help"], env=env, capture_output=True, text=True
    )
    assert res.returncode == 0 and "usage: dpm" in res.stdout
