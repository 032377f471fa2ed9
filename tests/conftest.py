"""Test-session setup shared by every test module."""

import os
import sys
from pathlib import Path

# MuJoCo chooses its GL backend when first imported; headless renders need EGL, whichever test
# module happens to import mujoco first.
os.environ.setdefault("MUJOCO_GL", "egl")
# Helper modules in tests/ (workflow_helpers, ddm_fixtures) import as top-level names.
sys.path.insert(0, str(Path(__file__).resolve().parent))
