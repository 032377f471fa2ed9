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

from dpm.imports import PACKAGE_DIR, sources
from dpm.io import save_json, sha256
from dpm.stages import STAGES


def code_hash(stage: str, root: Path = PACKAGE_DIR) -> str:
    """sha256 over the relative paths and bytes of every file `dpm <stage>` imports or reads
    (dpm/imports.py follows the imports; first 16 hex). Snakemake puts it into each rule's params,
    so editing dpm/pam/ reruns train_pam onward and leaves simulation alone."""
    if stage not in STAGES:
        raise KeyError(f"unknown stage '{stage}'")
    files = {p for m in ("dpm.cli", STAGES[stage].module) for p in sources(m, root)}
    h = hashlib.sha256()
    for path in sorted(files):
        h.update(str(path.relative_to(root)).encode())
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
            "code_hash": code_hash(self.stage),  # KeyError: a stage missing from STAGES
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
