"""Running the real workflow in a throwaway copy of the project, for the end-to-end tests."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TINY = "configs/tiny.yaml"
RESULTS = "results-tiny"  # the tiny profile's results folder (configs/tiny.yaml `results`)


def copy_project(dest: Path) -> Path:
    """Copy the tracked (and not-ignored untracked) files: what a fresh clone would hold."""
    files = subprocess.run(
        ["git", "ls-files", "-co", "--exclude-standard"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    for rel in files:
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def env_for(project: Path) -> dict[str, str]:
    """Make `import dpm` (snakemake's and the shell commands') resolve to the copy's sources."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(project)
    env["MUJOCO_GL"] = "egl"
    return env


def snakemake(
    project: Path, *args: str, overlays: tuple[str, ...] = (), check: bool = True
) -> subprocess.CompletedProcess:
    """Run snakemake on the tiny profile (plus `overlays`); --configfile goes last, as it
    swallows every following word (a target after it would be read as a config file)."""
    res = subprocess.run(
        ["snakemake", "-j2", *args, "--configfile", TINY, *overlays],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
    if check and res.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-5000:]}"
        )
    return res


def planned_jobs(project: Path, overlays: tuple[str, ...] = ()) -> dict[str, int]:
    """Job counts per rule that a dry run would execute (empty: nothing to do)."""
    return job_stats(snakemake(project, "-n", overlays=overlays).stdout)


def workflow_rules(project: Path) -> set[str]:
    """Every rule the workflow defines (`snakemake --list-rules`), without the target `all`."""
    out = snakemake(project, "--list-rules").stdout
    return {w for w in out.split() if w.isidentifier()} - {"all"}


def job_stats(stdout: str) -> dict[str, int]:
    """Parse snakemake's 'Job stats:' table into {rule: jobs}, without `all` and the total."""
    lines = stdout.splitlines()
    counts: dict[str, int] = {}
    for line in lines[lines.index("Job stats:") + 3 :] if "Job stats:" in lines else []:
        parts = line.split()
        if len(parts) != 2 or not parts[1].isdigit():
            break
        if parts[0] not in ("total", "all"):
            counts[parts[0]] = int(parts[1])
    return counts


def artifacts(project: Path) -> dict[str, bytes]:
    """Every artifact of the tiny run: its results folder without provenance sidecars (their
    timestamps differ by design), logs and benchmarks (times)."""
    out = {}
    folder = project / RESULTS
    for p in sorted(folder.rglob("*")):
        if p.parts[len(folder.parts)] in ("logs", "benchmarks"):
            continue
        if p.is_file() and not p.name.endswith(".prov.json"):
            out[str(p.relative_to(project))] = p.read_bytes()
    return out


def tiny_config(proj: Path) -> dict:
    """config.yaml overlaid with configs/tiny.yaml, as the tiny run sees it."""
    from dpm.config import load_config

    return load_config([TINY], root=proj) or {}


def audit(project: Path, *args: str, overlay: bool = True) -> subprocess.CompletedProcess:
    """`dpm audit ARGS` in the project (with the tiny overlay unless told otherwise)."""
    return subprocess.run(
        ["dpm", "audit", *args, *(["--configfile", TINY] if overlay else [])],
        cwd=project,
        env=env_for(project),
        capture_output=True,
        text=True,
    )
