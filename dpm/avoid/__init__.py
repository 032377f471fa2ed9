"""The closed loop (thesis ch. 5, future work): the arm acts on what it anticipates.

`dpm avoid` (stage.py) runs closed-loop episodes of one controller (controllers.py) on one
scenario split, its PAMs trained on varied episodes and on the counterfactual branches of `dpm
avoid-branch` (branches.py); `dpm avoid-tau` and `dpm avoid-report` (report.py) choose tau on
validation and score every controller against the uncontrolled arm on the same episodes; `dpm
avoid-models` (models.py) scores its PAMs as the bar tables do; `dpm avoid-video` (video.py)
draws closed-loop test episodes. The stage modules are imported when their command runs, so each
stage's code hash covers its own code only (dpm/stages.py).
"""

from __future__ import annotations

import argparse
import importlib

ENTRY = {
    "avoid": ("dpm.avoid.stage", "main"),
    "avoid-branch": ("dpm.avoid.branches", "main"),
    "avoid-tau": ("dpm.avoid.report", "tau_main"),
    "avoid-report": ("dpm.avoid.report", "report_main"),
    "avoid-models": ("dpm.avoid.models", "main"),
    "avoid-video": ("dpm.avoid.video", "main"),
}


def main(args: argparse.Namespace) -> int:
    module, function = ENTRY[args.command]
    return int(getattr(importlib.import_module(module), function)(args) or 0)
