"""`dpm audit PATH`: walk an artifact's provenance back to the simulator and check every link.

For each artifact in the lineage it checks that
  - its `.prov.json` sidecar exists,
  - its bytes still hash to what its own sidecar recorded, and to what each consumer recorded,
  - it was made with the params, seed and stage code that are configured now.
Exit 0 when everything matches, 1 when something does not (each problem named), 2 on bad input.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from dpm.errors import InputError
from dpm.io import load_json, sha256
from dpm.provenance import STAGE_SOURCES, code_hash, params_hash, sidecar_path

# The config section each stage records as its params.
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
}


@dataclass
class Node:
    path: str
    stage: str | None = None
    params_hash: str | None = None
    code_hash: str | None = None
    versions: dict[str, str] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    inputs: list[str] = field(default_factory=list)


def load_config(configfiles: list[str]) -> dict[str, Any] | None:
    """config.yaml overlaid with --configfile files, merged recursively as snakemake does."""
    base = Path("config.yaml")
    if not base.is_file():
        return None
    config: dict[str, Any] = yaml.safe_load(base.read_text()) or {}
    for extra in configfiles:
        p = Path(extra)
        if not p.is_file():
            raise InputError(f"{p}: config file not found")
        _merge(config, yaml.safe_load(p.read_text()) or {})
    return config


def _merge(into: dict[str, Any], new: dict[str, Any]) -> None:
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value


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
    if stage in STAGE_SOURCES and record.get("code_hash") != code_hash(stage):
        problems.append(f"made by other {stage} code than the current one")
    if config is None:
        return problems
    section = SECTION_OF.get(stage or "")
    if section and section in config and params_hash(config[section]) != record.get("params_hash"):
        problems.append(f"made with other '{section}' params than configured now")
    seed = record.get("seeds", {}).get("seed")
    if seed is not None and seed != config.get("seed"):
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
        argv = list(record["argv"])
        argv[0] = shutil.which("dpm") or str(Path(sys.executable).with_name("dpm"))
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
    """', the backend differs: ...' when the two runs computed differently (train_pam's
    implementation, native library, precision, threads), else ''."""
    before, after = recorded.get("numerics") or {}, rerun.get("numerics") or {}
    keys = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
    if not keys:
        return ""
    changes = ", ".join(f"{k} {before.get(k)} -> {after.get(k)}" for k in keys)
    return f" (the backend differs: {changes}; the fast and plain paths round differently)"


def main(args: argparse.Namespace) -> int:
    path = os.path.normpath(args.path)
    if not Path(path).is_file():
        raise InputError(f"{path}: file not found")
    config = load_config(args.configfile)
    nodes = walk(path, config)
    problems = [f"{p}: {msg}" for p, n in nodes.items() for msg in n.problems]
    if args.reproduce:
        problems += reproduce(path)
    if args.json:
        out = {
            "root": path,
            "ok": not problems,
            "problems": problems,
            "artifacts": {p: vars(n) for p, n in nodes.items()},
        }
        print(json.dumps(out, indent=2))
    else:
        print("\n".join(render_tree(path, nodes)))
        print(f"\n{len(nodes)} artifacts checked: " + ("all match" if not problems else ""))
        for line in problems:
            print(f"  {line}", file=sys.stdout)
    return 0 if not problems else 1
