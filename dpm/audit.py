"""`dpm audit PATH`: walk an artifact's provenance back to the simulator and check every link.

For each artifact in the lineage it checks that
  - its `.prov.json` sidecar exists,
  - its bytes still hash to what its own sidecar recorded, and to what each consumer recorded,
  - it was made with the params, seed and stage code that are configured now.
The config it compares with is the profile whose results folder holds the artifact (results-tiny/
-> config.yaml + configs/tiny.yaml), or the --configfile overlays given; its first line names it.
Exit 0 when everything matches, 1 when something does not (each problem named), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dpm.config import load_config
from dpm.errors import InputError
from dpm.io import load_json, sha256
from dpm.provenance import code_hash, sidecar_path
from dpm.recover import (
    matching_profiles,
    params_match,
    profile_of,
    rebuild_hint,
    results_folder,
    seed_match,
    snakemake_command,
)
from dpm.stages import STAGES

__all__ = ["main", "render_tree", "reproduce", "walk"]


@dataclass
class Node:
    path: str
    stage: str | None = None
    params_hash: str | None = None
    code_hash: str | None = None
    versions: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)
    record: dict[str, Any] = field(default_factory=dict, repr=False)


def walk(path: str, config: dict[str, Any] | None) -> dict[str, Node]:
    """Every artifact in `path`'s lineage, checked; keyed by path, in discovery order."""
    nodes: dict[str, Node] = {}
    stack = [path]
    while stack:
        current = stack.pop()
        if current in nodes:
            continue
        node = nodes[current] = Node(current)
        if not Path(current).is_file():
            node.problems.append("file is missing")
            continue
        side = sidecar_path(current)
        if not side.is_file():
            node.problems.append(f"sidecar {side} is missing")
            continue
        try:
            record = load_json(side)
        except InputError as exc:
            node.problems.append(str(exc))
            continue
        node.record = record
        node.stage = record.get("stage")
        node.params_hash = record.get("params_hash")
        node.code_hash = record.get("code_hash")
        node.versions = record.get("versions", {})
        actual = sha256(current)
        if record.get("outputs", {}).get(current) != actual:
            node.problems.append("bytes differ from what its own sidecar recorded")
        for inp, recorded in record.get("inputs", {}).items():
            node.inputs.append(inp)
            if Path(inp).is_file() and sha256(inp) != recorded:
                node.problems.append(f"input {inp} changed since this artifact was made")
            stack.append(inp)
        node.problems += _config_drift(record, config)
    return nodes


def _config_drift(record: dict[str, Any], config: dict[str, Any] | None) -> list[str]:
    stage = record.get("stage")
    problems = []
    if stage in STAGES and record.get("code_hash") != code_hash(stage):
        problems.append(f"made by other {stage} code than the current one")
    if config is None:
        return problems
    section = STAGES[stage].section if stage in STAGES else None
    if section and section in config and not params_match(record, config):
        problems.append(f"made with other '{section}' params than configured now")
    if not seed_match(record, config):
        seed = record["seeds"]["seed"]
        problems.append(f"made with seed {seed}, configured seed is {config.get('seed')}")
    return problems


def render_tree(root: str, nodes: dict[str, Node]) -> list[str]:
    lines: list[str] = []
    seen: set[str] = set()

    def visit(path: str, prefix: str, last: bool, top: bool) -> None:
        node = nodes[path]
        branch = "" if top else ("└─ " if last else "├─ ")
        status = "ok" if not node.problems else "PROBLEM: " + "; ".join(node.problems)
        if node.stage:
            v = node.versions
            info = (
                f"[{node.stage} params={node.params_hash} code={node.code_hash} "
                f"dpm={v.get('dpm')} torch={v.get('torch')} mujoco={v.get('mujoco')}]"
            )
        else:
            info = "[no provenance]"
        again = path in seen
        lines.append(f"{prefix}{branch}{path} {info} {'(see above)' if again else status}")
        if again:
            return
        seen.add(path)
        child_prefix = prefix + ("" if top else ("   " if last else "│  "))
        for i, child in enumerate(node.inputs):
            visit(child, child_prefix, i == len(node.inputs) - 1, False)

    visit(root, "", True, True)
    return lines


def reproduce(path: str) -> list[str]:
    """Rerun `path`'s recorded command in a scratch folder on copies of its inputs."""
    record = load_json(sidecar_path(path))
    with tempfile.TemporaryDirectory(prefix="dpm-reproduce-") as scratch:
        for inp in record.get("inputs", {}):
            dst = Path(scratch, inp)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(inp, dst)
        argv = [sys.executable, "-m", "dpm", *record["argv"][1:]]  # the dpm of this Python
        res = subprocess.run(argv, cwd=scratch, capture_output=True, text=True)
        if res.returncode != 0:
            return [f"reproduce: the recorded command failed: {res.stderr.strip()[-300:]}"]
        differ = [
            out
            for out, digest in record.get("outputs", {}).items()
            if sha256(Path(scratch, out)) != digest
        ]
        if not differ:
            return []
        why = _numerics_difference(record, load_json(sidecar_path(Path(scratch, differ[0]))))
        return [f"reproduce: {out} differs from the rerun's bytes{why}" for out in differ]


def _numerics_difference(recorded: dict, rerun: dict) -> str:
    """', the backend differs: ...' when the two runs computed differently (a PAM's
    implementation, native library, precision, threads), else ''. A precision change says why
    the rerun chose its precision (dpm.hardware: bf16 only where it is native)."""
    before, after = recorded.get("numerics") or {}, rerun.get("numerics") or {}
    keys = sorted(
        k
        for k in set(before) | set(after)
        if before.get(k) != after.get(k) and k != "precision_reason"
    )
    if not keys:
        return ""
    changes = ", ".join(f"{k} {before.get(k)} -> {after.get(k)}" for k in keys)
    if "precision" in keys:
        changes += f" (here: {after.get('precision_reason', 'no reason recorded')})"
    return f" (the backend differs: {changes}; implementations and precisions round differently)"


def assumed_config(configfiles: list[str], config: dict[str, Any] | None, chosen: bool) -> str:
    """The config line: which profile the audit compares with, and its results folder; `chosen`:
    found from the folder of the audited path, not given by --configfile."""
    if config is None:
        return "config: none (no config.yaml in this folder): params and seeds not checked"
    name = " + ".join(["config.yaml", *configfiles])
    how = "the profile of that folder" if chosen else "given"
    if not configfiles and not chosen:
        how = "no --configfile overlay"
    return f"config: {name} ({how}; results folder {results_folder(config)}/)"


def profile_for(path: str, configfiles: list[str]) -> tuple[list[str], bool]:
    """The overlays to audit `path` with: --configfile's when given, else those of the profile
    whose results folder holds `path` (results-tiny/... -> configs/tiny.yaml); and whether
    they were found from the folder."""
    if configfiles:
        return configfiles, False
    found = profile_of(path)
    return (list(found), True) if found is not None else ([], False)


def profile_note(nodes: dict[str, Node], configfiles: list[str]) -> str | None:
    """When the artifacts were made under another profile than the assumed one, name it."""
    drift = any(
        "params than configured" in p or "made with seed" in p
        for n in nodes.values()
        for p in n.problems
    )
    if not drift or not Path("Snakefile").is_file():
        return None
    records = [n.record for n in nodes.values() if n.record]
    found = [o for o in matching_profiles(records, Path.cwd()) if list(o) != configfiles]
    if not found:
        return None
    flag = f"--configfile {' '.join(found[0])}" if found[0] else "no --configfile"
    return f"note: every artifact matches the params of the run with {flag}; audit with that"


def fix_command(root: str, nodes: dict[str, Node], configfiles: list[str]) -> list[str] | None:
    """Rebuild the root with every present but bad artifact forced to rerun (Snakemake makes the
    missing ones by itself, and reruns whatever depends on a rebuilt file)."""
    bad = [p for p, n in nodes.items() if n.problems]
    if not bad:
        return None
    force = [p for p in bad if Path(p).is_file()]
    return snakemake_command([root], force=force, overlays=configfiles)


def _check(path: str, configfiles: list[str]) -> tuple[dict[str, Node], list[str]]:
    nodes = walk(path, load_config(configfiles))
    return nodes, [f"{p}: {msg}" for p, n in nodes.items() for msg in n.problems]


def summary(nodes: dict[str, Node], problems: list[str]) -> str:
    if not problems:
        return f"{len(nodes)} artifacts checked: all match"
    bad = sum(1 for n in nodes.values() if n.problems)
    return f"{len(nodes)} artifacts checked: {len(problems)} problems in {bad} artifacts"


def main(args: argparse.Namespace) -> int:
    path = os.path.normpath(args.path)
    if not Path(path).is_file():
        raise InputError(f"{path}: file not found{rebuild_hint(path)}")
    configfiles, chosen = profile_for(path, args.configfile)
    config = load_config(configfiles)
    nodes, problems = _check(path, configfiles)
    reproduced = None
    if args.reproduce:
        differ = reproduce(path)
        reproduced = not differ
        problems += differ
    fix = fix_command(path, nodes, configfiles)
    note = profile_note(nodes, configfiles)
    rc = 0 if not problems else 1
    if args.json:
        out = {
            "root": path,
            "ok": not problems,
            "config": ["config.yaml", *configfiles] if config is not None else [],
            "results": results_folder(config) if config is not None else None,
            "problems": problems,
            "reproduced": reproduced,
            "fix": shlex.join(fix) if fix else None,
            "artifacts": {
                p: {k: v for k, v in vars(n).items() if k != "record"} for p, n in nodes.items()
            },
        }
        print(json.dumps(out, indent=2))
    else:
        print(assumed_config(configfiles, config, chosen))
        print("\n".join(render_tree(path, nodes)))
        print(f"\n{summary(nodes, problems)}")
        for line in problems:
            print(f"  {line}")
        if reproduced:
            print("reproduced: bytes identical")
        if note:
            print(note)
        if fix and (args.fix or args.run):
            print(f"fix: {shlex.join(fix)}")
    if fix and args.run:
        return run_fix(path, fix, configfiles)
    return rc


def run_fix(path: str, fix: list[str], configfiles: list[str]) -> int:
    """Run the fix through the Snakemake of this Python, then audit again."""
    if not Path("Snakefile").is_file():
        raise InputError("--run: no Snakefile in the current folder; run it from the project root")
    sys.stdout.flush()
    res = subprocess.run([sys.executable, "-m", "snakemake", *fix[1:]], stdout=sys.stderr)
    if res.returncode != 0:
        print(f"fix: snakemake exited with {res.returncode} (its output is above)")
        return 1
    nodes, problems = _check(path, configfiles)
    print(f"after the fix: {summary(nodes, problems)}")
    for line in problems:
        print(f"  {line}")
    return 0 if not problems else 1
