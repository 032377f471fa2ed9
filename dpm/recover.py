"""The command that rebuilds a bad artifact, and the config profile a run's artifacts belong to.

Each profile keeps its run in its own folder of the project root (config key `results`: results/
for config.yaml alone, results-tiny/ for configs/tiny.yaml, ...). A missing, truncated or
otherwise unreadable artifact is rebuilt by Snakemake, from the project root: `snakemake -j2
--force PATH` (or `snakemake -j2 PATH` when the file is gone), with the `--configfile` overlay of
the profile whose folder holds it; where several profiles share a folder (an overlay that only
adds to its profile, like configs/seeds.yaml), the one whose params the sidecar recorded.
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from dpm.config import load_config
from dpm.params import (
    AVOID_ROLES,
    CURVE_POINT,
    avoid_stage_params,
    curve_stage_params,
    round_base,
    stage_params,
)
from dpm.provenance import params_hash, sidecar_path
from dpm.stages import STAGES


def project_of(path: str | Path) -> tuple[Path, Path] | None:
    """(project root, path relative to it) when `path` lies in a folder of a workflow's root
    (a profile's results folder)."""
    absolute = Path(path).resolve()
    for parent in absolute.parents:
        if parent.parent != parent and (parent.parent / "Snakefile").is_file():
            return parent.parent, absolute.relative_to(parent.parent)
    return None


def results_folder(config: Mapping[str, Any]) -> str:
    return str(config.get("results", "results"))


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
    """Whether a sidecar's params are the keys its stage reads of `config` (dpm/params.py); an
    artifact of the HRI rules (in a `hri/` folder) with their `hri.label` / `hri.pam` keys, one
    of the closed loop's (in an `avoid/` folder) with avoid_stage_params'."""
    stage = record.get("stage") or ""
    if stage not in STAGES or STAGES[stage].section not in config:
        return True
    scenario = ((record.get("params") or {}).get("scenario") or {}).get("slug")
    if STAGES[stage].scenarios == "one" and scenario not in config.get("scenarios", {}):
        return False
    outputs = [Path(out) for out in record.get("outputs") or []]
    hri = any("hri" in out.parts[:-1] for out in outputs)
    if any("avoid" in out.parts[:-1] for out in outputs) and "avoid" in config:
        # a role's model is named after it (a DAgger-style round's plan-r{r}: plan); a run
        # lies in runs/{controller}/{scenario}/; a round's branches are branches-r{r}
        name = outputs[0].name.split(".")[0] if outputs else ""
        base = round_base(name)
        role = base if base in AVOID_ROLES else None
        if stage == "avoid" and outputs:
            role = outputs[0].parts[-3]
        if stage == "avoid_branch" and name.startswith("branches-r"):
            role = "dagger"
        expected = avoid_stage_params(config, stage, scenario, role)
    elif hri and any("curve" in out.parts[:-1] for out in outputs) and "curve" in config["hri"]:
        point = CURVE_POINT.match(outputs[0].stem) if outputs else None
        n_s = (int(point[1]), int(point[2])) if point else None
        expected = curve_stage_params(config, stage, n_s)
    else:
        expected = stage_params(config, stage, scenario, hri)
    return params_hash(expected) == record.get("params_hash")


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


def profile_of(path: str | Path) -> tuple[str, ...] | None:
    """The overlays of the profile whose results folder holds `path`: of several sharing the
    folder, the first whose params the artifact's sidecar recorded; None outside a project or
    in a folder no profile writes."""
    where = project_of(path)
    if where is None:
        return None
    root, rel = where
    owners = {n: c for n, c in profiles(root).items() if results_folder(c) == rel.parts[0]}
    rec = _record(root / rel)
    fitting = [n for n, c in owners.items() if rec is not None and matches([rec], c)]
    return (fitting or list(owners) or [None])[0]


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
    """'; rebuild it: <command>' for an artifact of a profile's results folder, else ''."""
    where = project_of(path)
    if where is None:
        return ""
    root, rel = where
    overlays = profile_of(root / rel) or ()
    force = ["--force"] if (root / rel).exists() else []
    cmd = ["snakemake", "-j2", *force, str(rel), *configfile_args(overlays)]
    prefix = "" if root == Path.cwd().resolve() else f"cd {shlex.quote(str(root))} && "
    return f"; rebuild it: {prefix}{shlex.join(cmd)}"
