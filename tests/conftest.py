"""Test-session setup shared by every test module."""

import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import pytest

# MuJoCo chooses its GL backend when first imported; headless renders need EGL, whichever test
# module happens to import mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")
# Helper modules in tests/ (workflow_helpers, ddm_fixtures) import as top-level names.
sys.path.insert(0, str(Path(__file__).resolve().parent))


SLURM_CLIENT = ("scontrol", "sinfo", "sacct", "squeue", "sbatch", "scancel")


def pytest_configure(config: pytest.Config) -> None:
    """Where a Slurm client is installed (`make test-slurm` installs one) but no controller
    answers, every snakemake start waits 9-10 s: its Slurm executor plugin runs `scontrol show
    config` when it is imported, and scontrol retries the controller. The tests that leave the
    Slurm tests out (`-m 'not slurm'`, the default) run the local executor only, so they hide
    the client: commands of its names that fail at once, first on PATH."""
    if "not slurm" not in (config.option.markexpr or "") or not shutil.which("scontrol"):
        return
    shims = Path(tempfile.mkdtemp(prefix="dpm-no-slurm-"))
    for name in SLURM_CLIENT:
        shim = shims / name
        shim.write_text(f"#!/bin/sh\necho '{name}: hidden from the local tests' >&2\nexit 1\n")
        shim.chmod(0o755)
    os.environ["PATH"] = f"{shims}{os.pathsep}{os.environ['PATH']}"
    config.add_cleanup(lambda: shutil.rmtree(shims, ignore_errors=True))


@pytest.fixture(scope="session")
def project(tmp_path_factory):
    """One whole tiny-profile run in a throwaway copy of the project, shared by the end-to-end
    modules (test_workflow.py, test_recovery.py); a test that changes it puts it back."""
    from workflow_helpers import copy_project, snakemake

    proj = copy_project(tmp_path_factory.mktemp("tiny"))
    t0 = time.time()
    snakemake(proj)
    (proj / "wall_s.txt").write_text(f"{time.time() - t0:.1f}\n")
    return proj
