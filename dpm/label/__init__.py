"""Self-supervised perturbation labels (thesis Eq. 3.2-3.4): `score` holds the math, `stage` runs
`dpm label` on one split, `report` runs `dpm label-report` (labels vs. the simulator's contact).
"""

from __future__ import annotations

import argparse


def main(args: argparse.Namespace) -> int:
    """cli.py dispatches both `dpm label` and `dpm label-report` here."""
    if args.command == "label-report":
        from dpm.label.report import main as report_main

        return report_main(args)
    from dpm.label.stage import main as stage_main

    return stage_main(args)
