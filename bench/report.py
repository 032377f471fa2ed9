"""Markdown tables of the benchmark results (bench/run.py prints them; docs/performance.md)."""

from __future__ import annotations

from typing import Any


def header(m: dict[str, Any]) -> str:
    return (
        f"Machine: {m['cpu']}, {m['cores']} cores (amx_bf16 {m['amx_bf16']}), torch "
        f"{m['torch']}, load average at start {m['load_avg_at_start'][0]:.1f}; {m['date']}; "
        f"`{m['command']}`\n\n{m.get('isa', 'ISA: not recorded')}\n\n"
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
    variants = ("plain fp32", "fast fp32", "fast bf16", "fast bf16 sequence")
    variants += ("fast auto (the default)",)
    rows = []
    for r in res["runs"]:
        a, s, x = r["architecture"], r["samples_per_s"], r["speedup_cpu"]
        rows.append(
            [f"{a['resolution']}x{a['resolution']} {a['channels']}", a["cell"]]
            + [f"{s[k]['cpu']:.1f} ({s[k]['wall']:.1f}) {x[k]:.2f}x" for k in variants]
        )
    return _table(
        "train_pam samples/s (batch 32, one thread; CPU time, wall in parentheses)",
        ["architecture", "cell", "plain fp32", "fast fp32", "fast bf16 window"]
        + ["fast bf16 sequence L=20", "fast auto window (the default)"],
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


# two-sided 95 % Student t quantiles by degrees of freedom (beyond 30: the normal's 1.96)
T95 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306,
       9: 2.262, 10: 2.228, 11: 2.201, 12: 2.179, 13: 2.160, 14: 2.145, 15: 2.131, 16: 2.120,
       17: 2.110, 18: 2.101, 19: 2.093, 20: 2.086, 21: 2.080, 22: 2.074, 23: 2.069, 24: 2.064,
       25: 2.060, 26: 2.056, 27: 2.052, 28: 2.048, 29: 2.045, 30: 2.042}  # fmt: skip
BASELINE = "plain fp32 window"
WITHIN = 0.02  # the goal: test MCC within 0.02 of plain fp32


def paired(runs: list[dict[str, Any]], key: str = "mcc") -> list[dict[str, Any]]:
    """Each variant against BASELINE over the seeds both ran: the per-seed differences of
    `key`, their mean, standard error, 95 % t interval and median, and how many seeds lie
    within WITHIN, below or above it. One run per (variant, seed): the last one given."""
    by: dict[str, dict[int, float]] = {}
    for r in runs:
        if r.get(key) is not None:
            by.setdefault(r["variant"], {})[r["seed"]] = r[key]
    base = by.get(BASELINE, {})
    out = []
    for variant, scores in by.items():
        seeds = sorted(set(scores) & set(base))
        if variant == BASELINE or not seeds:
            continue
        d = [scores[s] - base[s] for s in seeds]
        n, mean = len(d), sum(d) / len(d)
        se = (sum((x - mean) ** 2 for x in d) / (n - 1)) ** 0.5 / n**0.5 if n > 1 else None
        half = None if se is None else T95.get(n - 1, 1.96) * se
        ranked = sorted(d)
        out.append(
            {
                "variant": variant,
                "seeds": seeds,
                "mean_variant": sum(scores[s] for s in seeds) / n,
                "mean_baseline": sum(base[s] for s in seeds) / n,
                "mean_diff": mean,
                "se": se,
                "ci95": None if half is None else (mean - half, mean + half),
                "median_diff": (ranked[(n - 1) // 2] + ranked[n // 2]) / 2,
                "within": sum(abs(x) <= WITHIN for x in d),
                "worse": sum(x < -WITHIN for x in d),
                "better": sum(x > WITHIN for x in d),
            }
        )
    return out


def _paired_table(runs: list[dict[str, Any]], key: str) -> str:
    rows = []
    for p in paired(runs, key):
        lo, hi = p["ci95"] or (float("nan"), float("nan"))
        rows.append(
            [p["variant"], len(p["seeds"]), f"{p['mean_variant']:.3f}", f"{p['mean_baseline']:.3f}"]
            + [f"{p['mean_diff']:+.3f}", "n/a" if p["se"] is None else f"{p['se']:.3f}"]
            + [f"[{lo:+.3f}, {hi:+.3f}]", f"{p['median_diff']:+.3f}"]
            + [f"{p['within']} / {p['worse']} / {p['better']}"]
        )
    cols = ["variant", "seeds", "mean", "plain mean", "paired diff", "SE", "95 % CI"]
    cols += ["median diff", f"within {WITHIN} / worse / better"]
    return _table(f"{key}: paired against the {BASELINE} run of the same seed", cols, rows)


def mcc(res: dict[str, Any]) -> str:
    def num(r: dict[str, Any], key: str, digits: int) -> str:
        return "n/a" if r.get(key) is None else f"{r[key]:.{digits}f}"

    rows = [
        [r["variant"], r["seed"], f"{r.get('epochs_run', 'n/a')} ({r.get('best_epoch', 'n/a')})"]
        + [num(r, k, 0) for k in ("train_cpu_s", "train_wall_s", "train_samples_per_s_wall")]
        + [num(r, k, 3) for k in ("mcc", "mcc_val_threshold", "mcc_contact", "auc")]
        for r in res["runs"]
    ]
    cols = ["variant", "seed", "epochs (best)", "train CPU s", "train wall s", "samples/s wall"]
    runs = _table(
        f"test MCC, {res['config']} on the quick bar1_cw data (same seed and data)",
        [*cols, "MCC (test thr.)", "MCC (val thr.)", "MCC vs contact", "AUC"],
        rows,
    )
    keys = [k for k in ("mcc", "mcc_val_threshold") if paired(res["runs"], k)]
    return runs + "".join("\n" + _paired_table(res["runs"], k) for k in keys)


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
    return _table(f"end to end: {res['run']}\n\n{summary}", cols, rows)
