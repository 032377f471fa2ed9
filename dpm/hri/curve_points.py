"""The HRI learning curve's points and training pool, from `hri.curve` (dpm/hri/curve.py says
what the curve measures). Kept apart from the stage: the workflow plans the curve's jobs with
these at parse time, and a Snakefile that imported the stage would import torch for it.
"""

from __future__ import annotations

from typing import Any

from dpm.errors import InputError


def points(curve: dict[str, Any]) -> list[tuple[int, int]]:
    """(training subjects, steps a session) of every point, each once, sorted."""
    out = {(int(n), int(curve["steps"])) for n in curve["subjects"]}
    out |= {(int(curve["long"]["subjects"]), int(s)) for s in curve["long"]["steps"]}
    return sorted(out)


def point_name(n: int, s: int) -> str:
    return f"n{n}_s{s}"


def pool(curve: dict[str, Any], hri: dict[str, Any], train_fold: list[str]) -> list[str]:
    """The training pool in order: the train fold, then the curve's extra subjects."""
    need = max(int(n) for n in curve["subjects"])
    extra = max(0, need - len(train_fold))
    first = hri["subjects"] + 1
    return sorted(train_fold) + [f"S{i:02d}" for i in range(first, first + extra)]


def check(curve: dict[str, Any], hri: dict[str, Any], train_fold: list[str]) -> None:
    """InputError naming the key when a point cannot be built from this config."""
    long = curve["long"]
    if long["subjects"] > len(train_fold):
        raise InputError(
            f"config key 'hri.curve.long.subjects': {long['subjects']} exceeds the train fold's"
            f" {len(train_fold)} subjects (hri.folds.train)"
        )
    for key, steps in (("steps", [curve["steps"]]), ("long.steps", long["steps"])):
        if max(steps) > hri["steps"]:
            raise InputError(
                f"config key 'hri.curve.{key}': {max(steps)} exceeds hri.steps ({hri['steps']})"
            )
