"""End to end: a finished run's wall time and every job's time and peak memory.

Reads Snakemake's benchmark files (`benchmarks/**/*.tsv`: s, max_rss in MB, cpu_time, ...) of
a finished run's results folder (results/, results-tiny/, ...), and its provenance sidecars
(`**/*.prov.json`, start and end time of every artifact's job) for the run's wall time: last
end - first start. Does not run anything. For a 2-core estimate without the real run: the
larger of (sum of job seconds) / 2 and the longest chain of jobs is a lower bound.
"""

from __future__ import annotations

import csv
import json
from datetime import datetime
from pathlib import Path
from typing import Any


def _time(v: Any) -> float | None:
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, str):
        try:
            return datetime.fromisoformat(v).timestamp()
        except ValueError:
            return None
    return None


def _span(prov: dict[str, Any]) -> tuple[float, float] | None:
    """(start, end) of a sidecar, whatever its key spelling (start/end, started/finished)."""
    flat = {**prov, **prov.get("time", {})} if isinstance(prov.get("time"), dict) else prov
    start = next((_time(flat[k]) for k in ("started", "start", "start_time") if k in flat), None)
    end = next(
        (_time(flat[k]) for k in ("ended", "end", "finished", "end_time") if k in flat), None
    )
    return (start, end) if start is not None and end is not None else None


def read(run: Path) -> dict[str, Any]:
    """The jobs and wall time of the run whose results folder is `run`."""
    jobs = []
    for tsv in sorted((run / "benchmarks").rglob("*.tsv")):
        with tsv.open() as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
        if not rows:
            continue
        row = rows[-1]  # a rerun with `repeat` appends rows; the last is the latest
        rel = tsv.relative_to(run / "benchmarks").with_suffix("")
        stage = rel.parts[0] if len(rel.parts) > 1 else rel.name
        jobs.append(
            {
                "job": str(rel),
                "stage": stage,
                "s": float(row["s"]),
                "cpu_s": float(row.get("cpu_time") or "nan"),
                "max_rss_mb": float(row["max_rss"])
                if row.get("max_rss") not in (None, "-", "NA")
                else None,
            }
        )
    spans = []
    for prov in run.rglob("*.prov.json"):
        span = _span(json.loads(prov.read_text()))
        if span:
            spans.append(span)
    stages: dict[str, dict[str, Any]] = {}
    for j in jobs:
        st = stages.setdefault(j["stage"], {"jobs": 0, "s": 0.0, "max_s": 0.0, "max_rss_mb": 0.0})
        st["jobs"] += 1
        st["s"] += j["s"]
        st["max_s"] = max(st["max_s"], j["s"])
        st["max_rss_mb"] = max(st["max_rss_mb"], j["max_rss_mb"] or 0.0)
    total = sum(j["s"] for j in jobs)
    return {
        "run": str(run),
        "wall_s": (max(e for _, e in spans) - min(s for s, _ in spans)) if spans else None,
        "job_seconds_total": total,
        "two_core_lower_bound_s": total / 2,
        "stages": stages,
        "jobs": jobs,
    }
