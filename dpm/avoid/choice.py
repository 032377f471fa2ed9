"""The closed loop's choices made on validation (`dpm avoid-tau`): each learned controller's tau
(or lambda), the random controller's rate, ssm's distance d (m), the oracle's lambda (the
cost-aware rule), and the task-cost limit they were chosen under."""

from __future__ import annotations

import math
from typing import Any

from dpm.errors import InputError
from dpm.io import load_json

SETTINGS = ("vision", "sa", "plan", "random", "ssm", "oracle")  # what a test run may look up


def load_choice(path: str) -> dict[str, Any]:
    """choice.json, checked: a number in [0, 1] for max_cost and every setting it holds."""
    obj = load_json(path)
    if not isinstance(obj, dict) or not _unit(obj.get("max_cost")):
        raise InputError(f"{path}: not a choice file of dpm avoid-tau (needs 'max_cost' in [0, 1])")
    for key in SETTINGS:
        if key in obj and not _unit(obj[key]):
            raise InputError(f"{path}: '{key}' is {obj[key]!r}, expected a number in [0, 1]")
    return obj


def _unit(value: Any) -> bool:
    return isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value <= 1.0
