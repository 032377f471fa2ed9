"""Self-supervised perturbation labels (thesis Eq. 3.2-3.4): `score` holds the math, `stage` runs
`dpm label-threshold` (once) and `dpm label` (one split), `report` runs `dpm label-report`
(labels vs. the simulator's contact).
"""

from __future__ import annotations

import argparse


def main(args: argparse.Namespace) -> int:
    """cli.py dispatches `dpm label-threshold`, `dpm label` and `dpm label-report` here."""
    if args.command == "label-report":
        from dpm.label.report import main as report_main

        return report_main(args)
    from dpm.label import stage

    return stage.threshold_main(args) if args.command == "label-threshold" else stage.main(args)
