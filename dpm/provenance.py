"""Provenance sidecars and per-stage code hashes (docs/architecture.md, Conventions).

`Stage` wraps one stage run: when its block succeeds it writes `<output>.prov.json` next to every
output, recording what went in (sha256 of each input), what came out, the params and their hash,
the seeds, the code hash and package versions, git state, host and timings. `dpm audit` walks
these sidecars back to the simulator.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import resource
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from dpm.io import save_json, sha256

PACKAGE_DIR = Path(__file__).resolve().parent

# The dpm sources each stage's artifacts depend on. Snakemake puts code_hash(stage) into each
# rule's params, so editing dpm/pam/ reruns train_pam onward and leaves simulation alone.
SHARED_SOURCES = ("io.py", "config.py", "errors.py", "scenarios.py")
STAGE_SOURCES: dict[str, tuple[str, ...]] = {
    "babble": ("babble", "robot"),
    "simulate": ("simulate", "robot"),
    "train_ddm": ("ddm",),
    "label_threshold": ("label", "ddm"),
    "label": ("label", "ddm"),
    "label_report": ("label", "ddm"),
    "train_pam": ("pam",),
    "predict": ("pam", "predict.py"),
    "evaluate": ("evaluate", "pam", "metrics.py"),
    "render": ("render", "pam", "metrics.py"),
    "simulate_hri": ("hri", "simulate", "robot"),
    "hri_folds": ("hri",),
    "hri_split": ("hri",),
    "hri_render": ("hri", "render", "label", "pam", "metrics.py"),
    "video": ("render", "hri", "robot", "metrics.py"),
}

# The config section each stage records as its params (dpm audit checks them against the config);
# predict has none (a model and a recording, no --params).
SECTION_OF: dict[str, str] = {
    "babble": "babble",
    "simulate": "simulate",
    "train_ddm": "ddm",
    "label_threshold": "label",
    "label": "label",
    "label_report": "label",
    "train_pam": "pam",
    "evaluate": "evaluate",
    "render": "evaluate",
    "simulate_hri": "hri",
    "hri_folds": "hri",
    "hri_split": "hri",
    "hri_render": "hri",
    "video": "evaluate",
}

SOURCE_SUFFIXES = (".py", ".xml", ".c", ".h")  # what a stage's code hash covers

# Files inside a folder that other stages hash but that only their own stage runs: `dpm video`
# alone imports dpm/render/video.py, so editing it remakes the videos, not the tables.
OWN_FILES: dict[str, str] = {"render/video.py": "video"}


def _source_files(entries: Iterable[str]) -> list[Path]:
    files: list[Path] = []
    for entry in entries:
        for candidate in (PACKAGE_DIR / entry, PACKAGE_DIR / f"{entry}.py"):
            if candidate.is_dir():
                files += [p for p in candidate.rglob("*") if p.suffix in SOURCE_SUFFIXES]
            elif candidate.is_file():
                files.append(candidate)
    return sorted(set(files))


def code_hash(stage: str) -> str:
    """sha256 over the relative paths and bytes of the sources `stage` runs (first 16 hex)."""
    if stage not in STAGE_SOURCES:
        raise KeyError(f"unknown stage '{stage}'")
    h = hashlib.sha256()
    for path in _source_files(STAGE_SOURCES[stage] + SHARED_SOURCES):
        rel = path.relative_to(PACKAGE_DIR).as_posix()
        if OWN_FILES.get(rel, stage) != stage:
            continue
        h.update(rel.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def params_hash(params: Mapping[str, Any]) -> str:
    canon = json.dumps(params, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canon.encode()).hexdigest()[:16]


def sidecar_path(artifact: str | os.PathLike[str]) -> Path:
    return Path(f"{artifact}.prov.json")


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("dpm", "numpy", "torch", "mujoco", "snakemake"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "absent"
    return out


def _git_state() -> dict[str, Any]:
    def git(*args: str) -> str | None:
        try:
            res = subprocess.run(
                ["git", "-C", str(PACKAGE_DIR), *args], capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return res.stdout.strip() if res.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


class Stage:
    """Context manager for one stage run; writes sidecars on success, removes outputs on failure.

    with Stage("label", params, inputs=[...], outputs=[...], seeds={"seed": 3}):
        ...write the outputs (with dpm.io's atomic writers)...
    """

    def __init__(
        self,
        stage: str,
        params: Mapping[str, Any],
        inputs: Iterable[str | os.PathLike[str]],
        outputs: Iterable[str | os.PathLike[str]],
        seeds: Mapping[str, int] | None = None,
        argv: list[str] | None = None,
    ) -> None:
        """`argv`: the command that remakes exactly these outputs, when the running command
        makes more than this Stage's outputs (e.g. one evaluate job for several splits)."""
        argv = list(argv) if argv is not None else list(sys.argv)
        # Recorded as `dpm ...` however it was started (the dpm script, `python -m dpm`).
        self.argv = ["dpm", *argv[1:]]
        self.stage = stage
        self.params = dict(params)
        self.inputs = [str(p) for p in inputs]
        self.outputs = [str(p) for p in outputs]
        self.seeds = dict(seeds or {})
        # how the stage's numbers were computed, where that can differ between machines (set
        # inside the block; train_pam: implementation, native library, precision, threads)
        self.numerics: dict[str, Any] | None = None

    def __enter__(self) -> Stage:
        # A SIGKILLed earlier run can leave its atomic-write temporaries behind: sweep them.
        for out in self.outputs:
            for stale in Path(out).parent.glob(f".{Path(out).name}.*.tmp"):
                stale.unlink(missing_ok=True)
        self._t0 = time.time()
        self._cpu0 = time.process_time()
        return self

    def __exit__(self, exc_type: Any, exc: Any, tb: Any) -> None:
        if exc_type is not None:
            # A stage that failed leaves none of its outputs: a partial set would look finished.
            for out in self.outputs:
                Path(out).unlink(missing_ok=True)
                sidecar_path(out).unlink(missing_ok=True)
            return
        record = self.record()
        for out in self.outputs:
            save_json(sidecar_path(out), {**record, "artifact": out})

    def record(self) -> dict[str, Any]:
        t1 = time.time()
        missing = [p for p in self.outputs if not Path(p).is_file()]
        if missing:
            raise RuntimeError(f"stage {self.stage} did not write {missing}")
        usage = resource.getrusage(resource.RUSAGE_SELF)
        return {
            "stage": self.stage,
            "argv": self.argv,
            "params": self.params,
            "params_hash": params_hash(self.params),
            "code_hash": code_hash(self.stage),  # KeyError: a stage missing from STAGE_SOURCES
            "seeds": self.seeds,
            **({"numerics": self.numerics} if self.numerics is not None else {}),
            "inputs": {p: sha256(p) for p in self.inputs},
            "outputs": {p: sha256(p) for p in self.outputs},
            "versions": _versions(),
            "git": _git_state(),
            "host": socket.gethostname(),
            "started": datetime.fromtimestamp(self._t0, UTC).isoformat(),
            "ended": datetime.fromtimestamp(t1, UTC).isoformat(),
            "wall_s": round(t1 - self._t0, 3),
            "cpu_s": round(time.process_time() - self._cpu0, 3),
            "max_rss_mb": round(usage.ru_maxrss / 1024, 1),
        }
