"""Test-session setup shared by every test module."""

import os
import shutil
import sys
from pathlib import Path

import pytest

# MuJoCo chooses its GL backend when first imported; headless renders need EGL, whichever test
# module happens to import mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")
# Helper modules in tests/ (workflow_helpers, ddm_fixtures) import as top-level names.
sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_configure(config: pytest.Config) -> None:
    """The tests that leave the Slurm tests out (`-m 'not slurm'`, the default) hide a Slurm
    client (slurm_cluster.hide_client: its executor plugin's probe costs every snakemake start
    9-10 s where no controller answers), whether or not one is installed yet: the CI smoke tests
    may install it midway. Their cluster fixture shows the real client again."""
    if "not slurm" not in (config.option.markexpr or ""):
        return
    from slurm_cluster import hide_client

    shims = hide_client()
    config.add_cleanup(lambda: shutil.rmtree(shims, ignore_errors=True))


@pytest.fixture(scope="session")
def project(tmp_path_factory):
    """One whole tiny-profile run in a throwaway copy of the project, shared by the end-to-end
    modules (test_workflow.py, test_recovery.py); a test that changes it puts it back."""
    from workflow_helpers import copy_project, snakemake

    proj = copy_project(tmp_path_factory.mktemp("tiny"))
    snakemake(proj)
    return proj
