"""Markdown tables of the benchmark results (bench/run.py prints them; docs/performance.md)."""

from __future__ import annotations

from typing import Any


def header(m: dict[str, Any]) -> str:
    return (
        f"Machine: {m['cpu']}, {m['cores']} cores (amx_bf16 {m['amx_bf16']}), torch "
        f"{m['torch']}, load average at start {m['load_avg_at_start'][0]:.1f}; {m['date']}; "
        f"`{m['command']}`\n\n"
    )


def _table(title: str, columns: list[str], rows: list[list[Any]]) -> str:
    """### title, then a Markdown table of already formatted cells."""
    lines = [f"### {title}\n", "| " + " | ".join(columns) + " |", "|---" * len(columns) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def simulate(res: dict[str, Any]) -> str:
    cols = ["R", "clock", "physics only", "render only (gray + depth)", "limit", "simulate"]
    rows = [
        [r["resolution"], clock]
        + [f"{r[clock][k]:.0f}" for k in ("physics_fps", "render_fps", "limit_fps", "simulate_fps")]
        + [f"{r[clock]['efficiency']:.0%}"]
        for r in res["runs"]
        for clock in ("cpu", "wall")
    ]
    return _table(
        "simulate (frames/s, one thread + Mesa's render threads)", [*cols, "of limit"], rows
    )


def train_speed(res: dict[str, Any]) -> str:
    variants = ("reference fp32", "fast fp32", "fast bf16", "fast bf16 sequence")
    rows = []
    for r in res["runs"]:
        a, s, x = r["architecture"], r["samples_per_s"], r["speedup_cpu"]
        rows.append(
            [f"{a['resolution']}x{a['resolution']} {a['channels']}", a["cell"]]
            + [f"{s[k]['cpu']:.1f} ({s[k]['wall']:.1f}) {x[k]:.2f}x" for k in variants]
        )
    return _table(
        "train_pam samples/s (batch 32, one thread; CPU time, wall in parentheses)",
        ["architecture", "cell", "reference fp32", "fast fp32", "fast bf16 window"]
        + ["fast bf16 sequence L=20"],
        rows,
    )


def streaming(res: dict[str, Any]) -> str:
    keys = ("cpu_median_ms", "cpu_p90_ms", "wall_median_ms", "wall_p90_ms")
    rows = [
        [f"{r['config']} {r['resolution']}x{r['resolution']} {r['channels']}", prec]
        + [f"{r[prec][k]:.1f}" for k in (*keys, "window_recompute_cpu_ms")]
        for r in res["runs"]
        for prec in ("fp32", "bf16")
    ]
    cols = ["config", "precision", "CPU median", "CPU p90", "wall median", "wall p90"]
    return _table(
        "streaming update (ms per new frame, one thread, thesis scale)",
        [*cols, "window recompute (CPU)"],
        rows,
    )


def ddm(res: dict[str, Any]) -> str:
    kinds = ("MaskDropout", "nn.Dropout")
    steps = [
        [f"hidden {r['hidden']}, depth {r['depth']}, p {r['dropout']}"]
        + [f"{r[k]:.3f}" for k in kinds]
        + [f"{r['nn.Dropout'] / r['MaskDropout']:.2f}x"]
        for r in res["step"]
    ]
    mc = [[r["rows"]] + [f"{r[k]:.2f}" for k in kinds] for r in res["mc"]]
    step = _table(
        "DDM training step (ms, CPU, batch 256, one thread)", ["DDM", *kinds, "ratio"], steps
    )
    title = "MC passes, 4000 rows x 50 (CPU s), by rows per forward pass"
    return step + "\n" + _table(title, ["rows", *kinds], mc)


def mcc(res: dict[str, Any]) -> str:
    rows = [
        [r["variant"], r["seed"], f"{r['epochs_run']} ({r['best_epoch']})"]
        + [f"{r[k]:.0f}" for k in ("train_cpu_s", "train_wall_s", "train_samples_per_s_wall")]
        + [f"{r[k]:.3f}" for k in ("mcc", "mcc_val_threshold", "mcc_contact", "auc")]
        for r in res["runs"]
    ]
    cols = ["variant", "seed", "epochs (best)", "train CPU s", "train wall s", "samples/s wall"]
    return _table(
        f"test MCC, {res['config']} on the quick bar1_cw data (same seed and data)",
        [*cols, "MCC (test thr.)", "MCC (val thr.)", "MCC vs contact", "AUC"],
        rows,
    )


def e2e(res: dict[str, Any]) -> str:
    wall = res["wall_s"]
    summary = (
        "Wall time (first job start to last job end, from the provenance sidecars): "
        + (f"{wall:.0f} s ({wall / 60:.1f} min)" if wall is not None else "n/a")
        + f"; job seconds in total {res['job_seconds_total']:.0f} s."
    )
    rows = [
        [name, s["jobs"]] + [f"{s[k]:.0f}" for k in ("s", "max_s", "max_rss_mb")]
        for name, s in sorted(res["stages"].items(), key=lambda kv: -kv[1]["s"])
    ]
    cols = ["stage", "jobs", "seconds (sum)", "longest job s", "peak max_rss MB"]
    return _table(f"end to end: {res['project']}\n\n{summary}", cols, rows)
