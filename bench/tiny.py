"""The tiny profile's whole DAG, timed, with the machine's calibration beside it.

    python -m bench.tiny            # a throwaway clone of the checkout, `snakemake -j2` on tiny
    python -m bench.tiny --keep DIR # run in DIR (absent or empty) and keep its results-tiny/

The tiny profile (configs/tiny.yaml) is what the test suite runs end to end; its budget (the
whole DAG in under 3 minutes of 2 cores, docs/performance.md) is a benchmark's figure, never a
test's assertion: these VMs differ up to 3x in speed. So the wall time is printed beside the
plain fp32 quick samples/s of bench.speed, measured in the same process right after, the number
that lets a time from one machine be compared with another's. Writes bench/results/tiny.json.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench import speed
from bench.run import _save, machine

ROOT = Path(__file__).resolve().parents[1]
BUDGET_S = 180.0  # docs/performance.md: the tiny profile's target on 2 cores
# bench.speed's quick architecture (docs/performance.md, "Commands"), plain fp32 only
QUICK = dict(
    resolution=32,
    channels=[16, 32, 32],
    cell="ConvLSTM",
    dense=128,
    sa_hidden=32,
    batch_size=32,
    sequence_length=20,
    steps=100,
    rounds=10,
    threads=1,
)


def clone(dest: Path) -> None:
    """A fresh clone of the checkout's committed tree (what CI and a user run)."""
    subprocess.run(["git", "clone", "-q", str(ROOT), str(dest)], check=True)


def tiny_run(project: Path, jobs: int) -> float:
    """Seconds of `snakemake -j{jobs} --configfile configs/tiny.yaml` in `project`."""
    env = {**os.environ, "PYTHONPATH": str(project), "MUJOCO_GL": "egl"}
    t0 = time.perf_counter()
    res = subprocess.run(
        ["snakemake", f"-j{jobs}", "--configfile", "configs/tiny.yaml"],
        cwd=project,
        env=env,
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    if res.returncode != 0:
        sys.exit(f"bench.tiny: the tiny run failed:\n{res.stderr[-3000:]}")
    return wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, help="run in this folder and keep it")
    ap.add_argument("--jobs", type=int, default=2, help="snakemake -j (default 2)")
    args = ap.parse_args()
    meta = machine()
    with tempfile.TemporaryDirectory() as tmp:
        project = args.keep or Path(tmp)
        project.mkdir(parents=True, exist_ok=True)
        if any(project.iterdir()):
            sys.exit(f"bench.tiny: {project} is not empty")
        clone(project)
        wall = tiny_run(project, args.jobs)
    rate = speed.measure(argparse.Namespace(**QUICK), {"plain fp32": speed.VARIANTS["plain fp32"]})
    plain = rate["plain fp32"]["cpu"]
    print(f"tiny profile, -j{args.jobs}: {wall:.1f} s wall (budget {BUDGET_S:.0f} s)")
    print(f"calibration: bench.speed plain fp32 quick {plain:.1f} samples/s (CPU time)")
    _save("tiny", {"wall_s": wall, "jobs": args.jobs, "plain_fp32_quick": plain}, meta)


if __name__ == "__main__":
    main()
