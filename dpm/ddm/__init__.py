"""Deep Dynamics Model (thesis §3.1): `model` holds the network and its file format, `train` the
grid search behind `dpm train-ddm`."""

from dpm.ddm.train import main

__all__ = ["main"]
