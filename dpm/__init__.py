"""dpm: Deep Predictive Models of physical perturbations (reference implementation)."""

__version__ = "0.1.0"
