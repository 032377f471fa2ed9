"""`dpm results-md`: results.md, every table with its caption, rendered from the CSVs; and each
table's caption beside it (tables/X.md).

The page is made from the files themselves: each cell is the CSV's text as written (a rate and
its 95 % interval `X`, `X_lo`, `X_hi` are shown as one cell "X [lo, hi]"), each caption is the
table's workflow/report/*.rst, and each table must match its provenance sidecar (sha256), so
the page cannot show a table that was edited by hand or made by another run. Above the tables:
the machine (platform, CPU, logical CPUs, threads per job), the versions and commit the tables
were made with (from their sidecars), and the whole config the workflow ran with. Nothing
time-dependent: the same run on the same machine gives the same bytes.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import atomic_path, load_json, sha256
from dpm.provenance import Stage, sidecar_path

# Tables whose full CSV would drown the page: only these rows go in (the CSV has all).
ROW_FILTERS = {"lead_times": ("horizon", "all")}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def checked_record(path: Path) -> dict[str, Any]:
    """The table's sidecar, after checking that it records exactly these bytes."""
    side = sidecar_path(path)
    if not side.is_file():
        raise InputError(f"{path}: no provenance sidecar {side} (not made by the workflow)")
    record = load_json(side)
    recorded = {Path(p).name: h for p, h in record.get("outputs", {}).items()}
    if recorded.get(path.name) != sha256(path):
        raise InputError(f"{path}: bytes differ from what its sidecar {side} recorded")
    return record


def read_table(path: Path) -> pd.DataFrame:
    try:
        frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable CSV table ({exc})") from None
    if frame.empty or not len(frame.columns):
        raise InputError(f"{path}: empty table")
    return frame


def with_intervals(frame: pd.DataFrame) -> pd.DataFrame:
    """Fold every `X`, `X_lo`, `X_hi` triple into one column "X [95 % CI]"."""
    out = {}
    for col in frame.columns:
        if col.endswith(("_lo", "_hi")) and col[:-3] in frame.columns:
            continue
        if f"{col}_lo" in frame.columns and f"{col}_hi" in frame.columns:
            lo, hi = frame[f"{col}_lo"], frame[f"{col}_hi"]
            out[f"{col} [95 % CI]"] = frame[col] + " [" + lo + ", " + hi + "]"
        else:
            out[col] = frame[col]
    return pd.DataFrame(out)


def markdown_table(frame: pd.DataFrame) -> str:
    def cell(v: str) -> str:
        return str(v).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(c) for c in frame.columns) + " |"]
    lines.append("|" + "---|" * len(frame.columns))
    for row in frame.itertuples(index=False):
        lines.append("| " + " | ".join(cell(v) for v in row) + " |")
    return "\n".join(lines)


def caption_text(path: Path) -> str:
    """The caption's reStructuredText as Markdown: ``x`` -> `x`, lines joined."""
    text = " ".join(path.read_text().split())
    return re.sub(r"``([^`]+)``", r"`\1`", text)


def render(
    tables: list[Path],
    captions: list[Path],
    records: list[dict[str, Any]],
    run_config: dict[str, Any],
    threads: int,
) -> str:
    """The page; `records`: the tables' checked sidecars (versions and commit from the first)."""
    first = records[0]
    git = first.get("git") or {}
    commit = git.get("commit") or "unknown (not a git checkout)"
    versions = ", ".join(f"{k} {v}" for k, v in sorted(first.get("versions", {}).items()))
    parts = [
        "# Results",
        "",
        "Rendered by the workflow (`dpm results-md`) from the CSV tables of this run; every "
        "table below matches its provenance sidecar. Rerun the workflow instead of editing.",
        "",
        "## Machine",
        "",
        f"- platform: {platform.platform()}",
        f"- CPU: {cpu_model()}, {os.cpu_count()} logical CPUs; threads per job: {threads}",
        f"- versions: {versions}",
        f"- tables made at commit {commit}{' (uncommitted changes)' if git.get('dirty') else ''}",
        "",
        "## Configuration",
        "",
        "```yaml",
        yaml.safe_dump(run_config, sort_keys=True, default_flow_style=False).rstrip(),
        "```",
    ]
    for path, cap in zip(tables, captions, strict=True):
        frame = read_table(path)
        note = ""
        if path.stem in ROW_FILTERS:
            col, value = ROW_FILTERS[path.stem]
            if col in frame.columns:
                frame = frame[frame[col] == value]
                note = f"\n\nRows with `{col}` = `{value}` only; `{path.name}` has all of them."
        parts += ["", f"## {path.name}", "", caption_text(cap) + note, ""]
        parts.append(markdown_table(with_intervals(frame)))
    return "\n".join(parts) + "\n"


def beside_text(path: Path, caption: Path, record: dict[str, Any], results: str) -> str:
    """The caption that lies beside a CSV (tables/X.md): what the table is, which profile's
    run, command and commit made it, so a table copied out of the run still says what it is."""
    commit = (record.get("git") or {}).get("commit") or "unknown"
    return (
        f"# {path.name}\n\n{caption_text(caption)}\n\n"
        f"Made by the `{record.get('stage')}` stage (dpm/stages.py) in the run of the profile "
        f"whose results folder is `{results}/` (commit {commit}); its provenance: "
        f"`{path.name}.prov.json`. The page with every table of this run: `../results.md`.\n"
    )


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "results_page")
    if not len(args.tables) == len(args.captions) == len(args.beside):
        raise InputError("--tables, --captions and --beside need the same number of files")
    try:
        run_config = json.loads(args.run_config)
    except json.JSONDecodeError as exc:
        raise InputError(f"--run-config: not valid JSON ({exc})") from None
    tables = [Path(p) for p in args.tables]
    for cap in args.captions:
        if not Path(cap).is_file():
            raise InputError(f"{cap}: caption file not found")
    captions = [Path(c) for c in args.captions]
    results = str(run_config.get("results", "results"))
    with Stage("results_page", params, inputs=args.tables, outputs=[args.out, *args.beside]):
        records = [checked_record(p) for p in tables]
        text = render(tables, captions, records, run_config, args.threads)
        with atomic_path(args.out) as tmp:
            Path(tmp).write_text(text)
        for table, cap, rec, out in zip(tables, captions, records, args.beside, strict=True):
            with atomic_path(out) as tmp:
                Path(tmp).write_text(beside_text(table, cap, rec, results))
    return 0
