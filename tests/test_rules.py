"""Every rule's shell line is one `dpm` call, and Snakemake needs no activated venv to find it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from workflow_helpers import TINY

ROOT = Path(__file__).resolve().parents[1]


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
