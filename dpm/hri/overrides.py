"""The shared stages' params as the HRI rules run them: `hri.label` and `hri.pam` set keys of
the `label` and `pam` sections for the HRI labels and training only (the bar experiment keeps
its own). workflow/rules/hri_common.smk passes these params; `dpm audit` checks an HRI
artifact's sidecar against them. Kept out of dpm/stages.py and dpm/recover.py, which every
stage's code hash includes."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dpm.stages import STAGES, stage_params


def hri_stage_params(config: Mapping[str, Any], stage: str) -> dict[str, Any]:
    """stage_params of a shared stage with the hri section's keys for its section in place."""
    out = stage_params(config, stage)
    section = STAGES[stage].section
    if section != "hri":
        out.update(config.get("hri", {}).get(section, {}))
    return out


def is_hri_artifact(path: str) -> bool:
    """An artifact of the HRI rules: it lies in a `hri` folder (results/hri/...)."""
    return "hri" in Path(path).parts[:-1]
