"""Test-session setup shared by every test module."""

import os
import sys
import time
from pathlib import Path

import pytest

# MuJoCo chooses its GL backend when first imported; headless renders need EGL, whichever test
# module happens to import mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")
# Helper modules in tests/ (workflow_helpers, ddm_fixtures) import as top-level names.
sys.path.insert(0, str(Path(__file__).resolve().parent))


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
