"""Markdown tables of the benchmark results (bench/run.py prints them; docs/performance.md)."""

from __future__ import annotations

from typing import Any


def header(m: dict[str, Any]) -> str:
    return (
        f"Machine: {m['cpu']}, {m['cores']} cores (amx_bf16 {m['amx_bf16']}), torch "
        f"{m['torch']}, load average at start {m['load_avg_at_start'][0]:.1f}; {m['date']}; "
        f"`{m['command']}`\n\n"
    )


def simulate(res: dict[str, Any]) -> str:
    rows = [
        "### simulate (frames/s, one thread + Mesa's render threads)\n",
        "| R | clock | physics only | render only (gray + depth) | limit | simulate | of limit |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["runs"]:
        for clock in ("cpu", "wall"):
            c = r[clock]
            rows.append(
                f"| {r['resolution']} | {clock} | {c['physics_fps']:.0f} | {c['render_fps']:.0f} "
                f"| {c['limit_fps']:.0f} | {c['simulate_fps']:.0f} | {c['efficiency']:.0%} |"
            )
    return "\n".join(rows) + "\n"


def train_speed(res: dict[str, Any]) -> str:
    rows = [
        "### train_pam samples/s (batch 32, one thread; CPU time, wall in parentheses)\n",
        "| architecture | cell | reference fp32 | fast fp32 | fast bf16 window | fast bf16 "
        "sequence L=20 |",
        "|---|---|---|---|---|---|",
    ]
    for r in res["runs"]:
        a, s, x = r["architecture"], r["samples_per_s"], r["speedup_cpu"]
        cells = [
            f"{s[k]['cpu']:.1f} ({s[k]['wall']:.1f}) {x[k]:.2f}x"
            for k in ("reference fp32", "fast fp32", "fast bf16", "fast bf16 sequence")
        ]
        rows.append(
            f"| {a['resolution']}x{a['resolution']} {a['channels']} | {a['cell']} | "
            + " | ".join(cells)
            + " |"
        )
    return "\n".join(rows) + "\n"


def streaming(res: dict[str, Any]) -> str:
    rows = [
        "### streaming update (ms per new frame, one thread, thesis scale)\n",
        "| config | precision | CPU median | CPU p90 | wall median | wall p90 | "
        "window recompute (CPU) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in res["runs"]:
        for prec in ("fp32", "bf16"):
            c = r[prec]
            rows.append(
                f"| {r['config']} {r['resolution']}x{r['resolution']} {r['channels']} | {prec} | "
                f"{c['cpu_median_ms']:.1f} | {c['cpu_p90_ms']:.1f} | {c['wall_median_ms']:.1f} | "
                f"{c['wall_p90_ms']:.1f} | {c['window_recompute_cpu_ms']:.1f} |"
            )
    return "\n".join(rows) + "\n"


def mcc(res: dict[str, Any]) -> str:
    rows = [
        f"### test MCC, {res['config']} on the quick bar1_cw data (same seed and data)\n",
        "| variant | seed | epochs (best) | train CPU s | train wall s | samples/s wall | "
        "MCC (test thr.) | MCC (val thr.) | MCC vs contact | AUC |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res["runs"]:
        rows.append(
            f"| {r['variant']} | {r['seed']} | {r['epochs_run']} ({r['best_epoch']}) | "
            f"{r['train_cpu_s']:.0f} | {r['train_wall_s']:.0f} | "
            f"{r['train_samples_per_s_wall']:.0f} | {r['mcc']:.3f} | "
            f"{r['mcc_val_threshold']:.3f} | {r['mcc_contact']:.3f} | {r['auc']:.3f} |"
        )
    return "\n".join(rows) + "\n"


def e2e(res: dict[str, Any]) -> str:
    wall = res["wall_s"]
    rows = [
        f"### end to end: {res['project']}\n",
        "Wall time (first job start to last job end, from the provenance sidecars): "
        + (f"{wall:.0f} s ({wall / 60:.1f} min)" if wall is not None else "n/a")
        + f"; job seconds in total {res['job_seconds_total']:.0f} s.\n",
        "| stage | jobs | seconds (sum) | longest job s | peak max_rss MB |",
        "|---|---|---|---|---|",
    ]
    for name, s in sorted(res["stages"].items(), key=lambda kv: -kv[1]["s"]):
        rows.append(
            f"| {name} | {s['jobs']} | {s['s']:.0f} | {s['max_s']:.0f} | {s['max_rss_mb']:.0f} |"
        )
    return "\n".join(rows) + "\n"
