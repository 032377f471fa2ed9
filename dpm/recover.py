"""The command that rebuilds a bad artifact, and the config profile a run's artifacts match.

A missing, truncated or otherwise unreadable artifact under a project's `results/` is rebuilt by
Snakemake, from the project root: `snakemake -j2 --force PATH` (or `snakemake -j2 PATH` when the
file is gone), with the `--configfile` overlay the artifact was made with. The overlay is found
from the artifact's provenance sidecar: the profile (config.yaml alone, or config.yaml plus one
of `configs/*.yaml`) whose config section hashes to the params the sidecar recorded.
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dpm.config import load_config
from dpm.provenance import params_hash, sidecar_path
from dpm.stages import STAGES, stage_params


def project_of(path: str | Path) -> tuple[Path, Path] | None:
    """(project root, path relative to it) when `path` lies under a workflow's `results/`."""
    absolute = Path(path).resolve()
    for parent in absolute.parents:
        if parent.name == "results" and (parent.parent / "Snakefile").is_file():
            return parent.parent, absolute.relative_to(parent.parent)
    return None


def profiles(root: Path) -> dict[tuple[str, ...], dict[str, Any]]:
    """The project's profiles: () is config.yaml alone, (overlay,) one of configs/*.yaml."""
    found: dict[tuple[str, ...], dict[str, Any]] = {}
    base = load_config([], root=root)
    if base is None:
        return found
    found[()] = base
    for overlay in sorted((root / "configs").glob("*.yaml")):
        rel = str(overlay.relative_to(root))
        try:
            found[(rel,)] = load_config([rel], root=root) or {}
        except Exception:  # an overlay that does not parse matches nothing
            continue
    return found


def params_match(record: Mapping[str, Any], config: Mapping[str, Any]) -> bool:
    """Whether a sidecar's params are the keys its stage reads of `config` (dpm/stages.py)."""
    stage = record.get("stage") or ""
    if stage not in STAGES or STAGES[stage].section not in config:
        return True
    scenario = ((record.get("params") or {}).get("scenario") or {}).get("slug")
    if STAGES[stage].scenarios == "one" and scenario not in config.get("scenarios", {}):
        return False
    return params_hash(stage_params(config, stage, scenario)) == record.get("params_hash")


def seed_match(record: Mapping[str, Any], config: Mapping[str, Any]) -> bool:
    """Whether a sidecar's global seed is one `config` gives its stage: the config's seed, or
    for a PAM training any of pam.seeds (each replicate's model records its own seed)."""
    seed = (record.get("seeds") or {}).get("seed")
    allowed = {config.get("seed")}
    if record.get("stage") == "train_pam":
        allowed |= set(config.get("pam", {}).get("seeds", []))
    return seed is None or seed in allowed


def matches(records: Iterable[Mapping[str, Any]], config: Mapping[str, Any]) -> bool:
    """Whether every record's params and seed are those `config` gives its stage."""
    return all(params_match(rec, config) and seed_match(rec, config) for rec in records)


def matching_profiles(records: Iterable[Mapping[str, Any]], root: Path) -> list[tuple[str, ...]]:
    """The profiles under which all `records` (sidecar contents) are up to date."""
    records = list(records)
    return [name for name, cfg in profiles(root).items() if matches(records, cfg)]


def configfile_args(overlays: Iterable[str]) -> list[str]:
    overlays = list(overlays)
    return ["--configfile", *overlays] if overlays else []


def snakemake_command(
    targets: Iterable[str], force: Iterable[str] = (), overlays: Iterable[str] = ()
) -> list[str]:
    """`snakemake -j2 TARGETS [--forcerun FILES] [--configfile OVERLAYS]` (options that take
    several words last, so that no target is read as one of their values)."""
    force = list(force)
    return [
        "snakemake",
        "-j2",
        *targets,
        *(["--forcerun", *force] if force else []),
        *configfile_args(overlays),
    ]


def _record(path: Path) -> dict[str, Any] | None:
    try:
        rec = json.loads(sidecar_path(path).read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def rebuild_hint(path: str | Path) -> str:
    """'; rebuild it: <command>' for an artifact of a workflow's results/, else ''."""
    where = project_of(path)
    if where is None:
        return ""
    root, rel = where
    overlays: tuple[str, ...] = ()
    rec = _record(root / rel)
    if rec is not None:
        found = matching_profiles([rec], root)
        overlays = found[0] if found else ()
    force = ["--force"] if (root / rel).exists() else []
    cmd = ["snakemake", "-j2", *force, str(rel), *configfile_args(overlays)]
    prefix = "" if root == Path.cwd().resolve() else f"cd {shlex.quote(str(root))} && "
    return f"; rebuild it: {prefix}{shlex.join(cmd)}"
