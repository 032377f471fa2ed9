"""dpm: Deep Predictive Models of physical perturbations (reference implementation)."""

import os

# MuJoCo picks its GL backend at import: headless machines need EGL (Mesa renders on the CPU).
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
