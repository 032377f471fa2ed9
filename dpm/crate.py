"""`dpm crate RESULTS OUT`: a run's provenance as a Provenance Run Crate (RO-Crate 1.1).

Reads the `.prov.json` sidecars under RESULTS (the workflow's results/ folder) and writes the
folder OUT: every artifact and sidecar copied, with `ro-crate-metadata.json` describing

- the workflow (the project's Snakefile: File, SoftwareSourceCode, ComputationalWorkflow, HowTo;
  language Snakemake) with one tool (SoftwareApplication `dpm <command>`) and one HowToStep per
  stage, and config.yaml plus the overlays the run used;
- every artifact, sidecar and config file a File with its `sha256`, `contentSize` and
  `encodingFormat`;
- every stage run a CreateAction: instrument its tool, object the input files and the stage's
  params and seeds (PropertyValue), result the files it wrote, start and end time, resource
  usage (wall and CPU seconds, peak memory), the command line, the git commit; the software it
  ran with (python, numpy, torch, mujoco, snakemake) as the tool's `softwareRequirements`;
- one ControlAction per step (its stage runs), an OrganizeAction for Snakemake's orchestration,
  and a CreateAction for the whole run with the workflow as instrument.

An RO-Crate 1.1 conforming to https://w3id.org/ro/wfrun/provenance/0.5 (with the process and
workflow run crate 0.5 profiles and Workflow RO-Crate), built with the `rocrate` library.
`rocrate-validator validate -p provenance-run-crate-0.5 OUT` checks it.
Its `datePublished` is the run's last end time, so the same results give the same
ro-crate-metadata.json bytes.
"""

from __future__ import annotations

import argparse
import json
import mimetypes
import os
import shutil
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

from rocrate.model import ContextEntity, Entity, SoftwareApplication
from rocrate.rocrate import ROCrate

from dpm.errors import InputError
from dpm.io import load_json, sha256
from dpm.recover import matching_profiles

PROFILES = {
    "process": "https://w3id.org/ro/wfrun/process/0.5",
    "workflow": "https://w3id.org/ro/wfrun/workflow/0.5",
    "provenance": "https://w3id.org/ro/wfrun/provenance/0.5",
}
# RO-Crate 1.1: the version the Provenance Run Crate 0.5 profile is built on. Its two terms that
# the 1.1 context lacks come from the Workflow Run RO-Crate terms.
RO_CRATE = "1.1"
TERMS = {
    "sha256": "https://w3id.org/ro/terms/workflow-run#sha256",
    "resourceUsage": "https://w3id.org/ro/terms/workflow-run#resourceUsage",
}
SOFTWARE = ("python", "numpy", "torch", "mujoco", "snakemake")
USAGE = {"wall_s": "wall-clock seconds", "cpu_s": "CPU seconds", "max_rss_mb": "peak RSS, MB"}
# what Python's own table lacks; the system's mime.types are not read, so the crate is the
# same on every machine
FORMATS = {
    ".npz": "application/x-npz",
    ".safetensors": "application/octet-stream",
    ".yaml": "application/yaml",
    ".md": "text/markdown",
}
MIME = mimetypes.MimeTypes()


def runs(results: Path, root: Path) -> list[dict[str, Any]]:
    """One record per stage run: the sidecars of a run's outputs share everything but
    `artifact`. Sorted by start time."""
    grouped: dict[tuple[str, ...], dict[str, Any]] = {}
    for side in sorted(results.rglob("*.prov.json")):
        rec = load_json(side)
        if not isinstance(rec, dict) or "stage" not in rec or "outputs" not in rec:
            raise InputError(f"{side}: not a dpm provenance sidecar")
        key = (rec["stage"], rec.get("started", ""), json.dumps(rec.get("argv")))
        run = grouped.setdefault(key, {**rec, "sidecars": []})
        run["sidecars"].append(str(side.relative_to(root)))
    if not grouped:
        raise InputError(f"{results}: no .prov.json sidecars (is it a dpm results folder?)")
    return sorted(grouped.values(), key=lambda r: (r.get("started", ""), r["stage"]))


def build(results: Path, out: Path) -> ROCrate:
    """The crate of the run under `results` (its project root is results' parent)."""
    results = results.resolve()
    root = results.parent
    for name in ("Snakefile", "config.yaml"):
        if not (root / name).is_file():
            raise InputError(f"{root}: no {name} next to {results.name}/ (not a dpm project)")
    records = runs(results, root)
    crate = ROCrate(version=RO_CRATE)
    crate.metadata.extra_terms.update(TERMS)
    crate.name = f"dpm run: {results.name}/"
    crate.description = "Provenance of a dpm workflow run, from its .prov.json sidecars."
    crate.datePublished = max(r.get("ended", "") for r in records)
    spdx = _license(root)
    if spdx:
        crate.license = crate.add(
            ContextEntity(
                crate,
                f"https://spdx.org/licenses/{spdx}",
                {"@type": "CreativeWork", "name": f"{spdx} License"},
            )
        )
    else:
        crate.license = "not stated (no license in the project's pyproject.toml)"
    for name, uri in PROFILES.items():  # add_workflow adds Workflow RO-Crate's
        profile = {"@type": "CreativeWork", "name": f"{name.title()} Run Crate", "version": "0.5"}
        crate.root_dataset.append_to("conformsTo", crate.add(ContextEntity(crate, uri, profile)))

    def entity(identifier: str, props: dict[str, Any], kind: type = ContextEntity) -> Entity:
        return crate.get(identifier) or crate.add(kind(crate, identifier, props))

    types = ["File", "SoftwareSourceCode", "ComputationalWorkflow", "HowTo"]
    workflow = crate.add_workflow(
        root / "Snakefile",
        dest_path="Snakefile",
        main=True,
        lang="snakemake",
        properties={"@type": types, "name": "dpm workflow"},
    )
    engine = entity(
        "#snakemake",
        {
            "name": "Snakemake",
            "url": "https://snakemake.readthedocs.io",
            "softwareVersion": records[0].get("versions", {}).get("snakemake", "unknown"),
        },
        SoftwareApplication,
    )
    configs = [_add(crate, root, "config.yaml")]
    configs += _overlays(crate, records, root)

    files: dict[str, Entity] = {}

    def file(rel: str) -> Entity:
        if rel not in files:
            if not (root / rel).is_file():
                raise InputError(f"{root / rel}: recorded in a sidecar but missing")
            files[rel] = _add(crate, root, rel)
        return files[rel]

    by_command: dict[str, list[Entity]] = defaultdict(list)
    for n, rec in enumerate(records):
        stage = rec["stage"]
        command = _command(rec)
        tool = _tool(crate, entity, workflow, rec)
        inputs = [file(p) for p in rec.get("inputs", {})]
        outputs = [file(p) for p in rec["outputs"]]
        for side in rec["sidecars"]:
            _add(crate, root, side)["about"] = files[side.removesuffix(".prov.json")]
        values = _values(entity, f"#run-{n}", rec)
        action = crate.add_action(
            tool,
            identifier=f"#run-{n}",
            object=inputs + values,
            result=outputs,
            properties={
                "@type": "CreateAction",
                "name": f"{stage}: {' '.join(rec['outputs'])}",
                "startTime": rec.get("started"),
                "endTime": rec.get("ended"),
                "description": " ".join(rec.get("argv", [])),
            },
        )
        action["resourceUsage"] = [
            entity(
                f"#run-{n}-{key}",
                {"@type": "PropertyValue", "propertyID": key, "name": what, "value": rec[key]},
            )
            for key, what in USAGE.items()
            if key in rec
        ]
        by_command[command].append(action)

    controls = []
    for position, (command, actions) in enumerate(by_command.items()):
        step = crate.get(f"#step-{command}")
        controls.append(
            entity(
                f"#control-{command}",
                {
                    "@type": "ControlAction",
                    "name": f"orchestrate dpm {command}",
                    "instrument": step,
                    "object": actions,
                },
            )
        )
        step["position"] = str(position)
    run = crate.add_action(
        workflow,
        identifier="#workflow-run",
        object=configs,
        result=list(files.values()),
        properties={
            "@type": "CreateAction",
            "name": f"snakemake run producing {results.name}/",
            "startTime": min(r.get("started", "") for r in records),
            "endTime": max(r.get("ended", "") for r in records),
        },
    )
    entity(
        "#orchestration",
        {
            "@type": "OrganizeAction",
            "name": "Snakemake orchestration",
            "instrument": engine,
            "result": run,
            "object": controls,
        },
    )
    _write_atomically(crate, out)
    return crate


def _write_atomically(crate: ROCrate, out: Path) -> None:
    """Write the crate into a temporary sibling folder, then rename it onto `out`."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        crate.write(tmp)
        tmp.chmod(0o755)
        if out.is_dir():
            out.rmdir()  # empty (main checked): rename cannot replace a full folder
        os.replace(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _license(root: Path) -> str | None:
    """The SPDX identifier of the project's license (pyproject.toml's [project] license)."""
    import tomllib

    try:
        project = tomllib.loads((root / "pyproject.toml").read_text()).get("project", {})
    except (OSError, tomllib.TOMLDecodeError):
        return None
    value = project.get("license")
    return value if isinstance(value, str) and value else None


def _add(crate: ROCrate, root: Path, rel: str) -> Entity:
    """The project file `rel` as a File with its sha256, size and format."""
    path = root / rel
    fmt = FORMATS.get(path.suffix) or MIME.guess_type(path.name)[0] or "application/octet-stream"
    props = {"sha256": sha256(path), "contentSize": path.stat().st_size, "encodingFormat": fmt}
    return crate.add_file(path, dest_path=rel, properties=props)


def _overlays(crate: ROCrate, records: list[dict[str, Any]], root: Path) -> list[Entity]:
    """The configs/*.yaml overlay under which the recorded params are the configured ones."""
    found = matching_profiles(records, root)
    overlays = found[0] if found else ()
    return [_add(crate, root, o) for o in overlays]


def _command(rec: dict[str, Any]) -> str:
    """The `dpm` subcommand a run executed (tables and figures share the stage `render`)."""
    argv = rec.get("argv") or []
    return argv[1] if len(argv) > 1 else rec["stage"]


def _tool(crate: ROCrate, entity: Any, workflow: Entity, rec: dict[str, Any]) -> Entity:
    """The command's SoftwareApplication (with its HowToStep), made on first use."""
    command = _command(rec)
    tool_id = f"#tool-{command}"
    if crate.get(tool_id) is not None:
        return crate.get(tool_id)
    versions = rec.get("versions", {})
    needs = [
        entity(
            f"#software-{name}-{versions[name]}",
            {"name": name, "softwareVersion": versions[name]},
            SoftwareApplication,
        )
        for name in SOFTWARE
        if name in versions
    ]
    tool = entity(
        tool_id,
        {
            "name": f"dpm {command}",
            "softwareVersion": versions.get("dpm", "unknown"),
            "softwareRequirements": needs,
        },
        SoftwareApplication,
    )
    workflow.append_to("hasPart", tool)
    step = entity(
        f"#step-{command}",
        {
            "@type": "HowToStep",
            "name": f"rule running dpm {command}",
            "workExample": tool,
        },
    )
    workflow.append_to("step", step)
    return tool


def _values(entity: Any, prefix: str, rec: dict[str, Any]) -> list[Entity]:
    """The stage's params and seeds as PropertyValue entities (non-scalars as JSON)."""
    out = []
    items = [(f"params.{k}", v) for k, v in sorted(rec.get("params", {}).items())]
    items += [(f"seeds.{k}", v) for k, v in sorted(rec.get("seeds", {}).items())]
    items += [("git.commit", rec.get("git", {}).get("commit")), ("host", rec.get("host"))]
    for name, value in items:
        if value is None:
            continue
        if not isinstance(value, (str, int, float, bool)):
            value = json.dumps(value, sort_keys=True)
        out.append(
            entity(f"{prefix}-{name}", {"@type": "PropertyValue", "name": name, "value": value})
        )
    return out


def main(args: argparse.Namespace) -> int:
    results, out = Path(args.results), Path(args.out)
    if not results.is_dir():
        raise InputError(f"{results}: not a folder")
    if out.exists() and any(out.iterdir()):
        raise InputError(f"{out}: exists and is not empty")
    crate = build(results, out)
    n_files = sum(1 for e in crate.get_entities() if "File" in e.type)
    print(f"{out}/ro-crate-metadata.json: {n_files} files")
    return 0
