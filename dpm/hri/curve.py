"""The HRI learning curve over people and minutes (beyond the thesis, which had 13 people).

`hri.curve` names the training sets; the validation and test subjects are the folds' own, the
same for every point, and never train:
- `subjects: [4, 9, 18, 36]` at `steps` a session: the first n of the pool. The pool is the
  train fold (sorted), then extra subjects S{hri.subjects + 1}.. simulated for the curve alone
  at `steps` steps (a subject is the same whatever the number of subjects: subjects.py).
- `long: {subjects: 9, steps: [500, 1500, 3000]}`: the first 9 of the train fold, each session
  cut to its first s steps (a shorter recording of the same people).
Every model sees about `samples` training samples (dpm.params.curve_epochs: ceil(samples / the
set's samples) epochs, within [1, max_epochs]), so a bigger set does not also mean more gradient
steps; each stops early on the validation subjects as the grid's models do. The rules' params
come from dpm.params.curve_stage_params, which `dpm audit` checks the sidecars against.

`dpm hri-curve-split` stacks one point's training sessions (cut to --steps), refusing a
validation or test subject; `dpm hri-curve` writes tables/hri_curve.csv and
figures/hri_curve.png from the points' predictions on the validation and test subjects.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.hri.curve_points import point_name
from dpm.hri.folds import read_folds, stack
from dpm.hri.scores import HRI, anticipation, feint_alarms
from dpm.hri.tables import exact_thresholds
from dpm.io import load_npz, load_safetensors, save_csv, save_figure, save_npz
from dpm.params import CURVE_POINT as POINT
from dpm.provenance import Stage
from dpm.robot import CONTROL_DT
from dpm.scoring import SHAPES, bootstrap_from

COLUMNS = [
    "subjects", "steps", "train_minutes", "configuration", "samples", "epochs", "MCC_test",
    "MCC_test_lo", "MCC_test_hi", "AUC_test", "MCC_val", "threshold_val", "feint_alarms",
    "feints", "contacts_anticipated", "touches",
]  # fmt: skip


def split_main(args: argparse.Namespace) -> int:
    """`dpm hri-curve-split`: the given sessions (pool order), each cut to --steps, stacked."""
    params = parse_params(args.params, "hri_curve_split")
    folds = read_folds(args.folds)
    held = {Path(p).stem for p in args.subjects} & {*folds["val"], *folds["test"]}
    if held:
        raise InputError(
            f"--subjects: {sorted(held)} are validation or test subjects ({args.folds})"
        )
    with Stage("hri_curve_split", params, inputs=[args.folds, *args.subjects], outputs=[args.out]):
        sessions = []
        for path in args.subjects:
            one = load_npz(path, {"states": (1, "T", 28), "plan_t_contact": (1, "I")})
            if one["states"].shape[1] < args.steps:
                raise InputError(f"{path}: {one['states'].shape[1]} steps, --steps {args.steps}")
            sessions.append(_cut(one, args.steps))
        arrays = stack(sessions)
        arrays["scenario"] = np.array("hri_train")
        save_npz(args.out, arrays)
    print(f"hri-curve-split: {len(sessions)} subjects x {args.steps} steps")
    return 0


def _cut(session: dict[str, np.ndarray], steps: int) -> dict[str, np.ndarray]:
    """A session's first `steps` steps; its interaction plan keeps what began before the cut."""
    out = {}
    length = session["states"].shape[1]
    for key, value in session.items():
        if value.ndim >= 2 and value.shape[1] == length and not key.startswith("plan_"):
            value = value[:, :steps]
        out[key] = value
    starts = session["plan_t_reach"]
    keep = np.isfinite(starts) & (starts < steps * CONTROL_DT)
    for key in [k for k in session if k.startswith("plan_")]:
        fill = False if session[key].dtype == bool else np.nan
        out[key] = np.where(keep, session[key], fill).astype(session[key].dtype)
    return out


def _point_of(path: Path) -> tuple[str, int, int, str]:
    """.../{configuration}/n{n}_s{s}/{split}.npz -> (configuration, n, s, split)."""
    m = POINT.match(path.parent.name)
    if not m:
        raise InputError(f"{path}: expected .../{{configuration}}/n{{n}}_s{{s}}/{{split}}.npz")
    return path.parent.parent.name, int(m[1]), int(m[2]), path.stem


def build_table(hri: HRI, headers: dict[str, dict[str, Any]]) -> pd.DataFrame:
    """One row per (configuration, point): test rates at the validation threshold (interval
    over interactions), the validation MCC, feint false alarms and Fig. 4.11's share."""
    rows = []
    for name in hri.configs:
        config, point = name.split("@")
        n, s = (int(v) for v in POINT.match(point).groups())
        test = hri.row(name, "test", "val")
        val = hri.row(name, "val")
        episodes = range(len(hri.data["test"]["subject"]))
        shares = [anticipation(hri, name, "test", e, test["threshold"]) for e in episodes]
        alarms = [any(f) for _, f in feint_alarms(hri, name, "test", test["threshold"])]
        touches = sum(sh["touches"] for sh in shares)
        ahead = sum(sh["all_ahead"] * sh["touches"] for sh in shares if sh["touches"])
        header = headers[name]
        window, horizons = header["window"], header["horizons"]
        rows.append({
            "subjects": n, "steps": s, "train_minutes": n * s * CONTROL_DT / 60,
            "configuration": config, "samples": n * max(s - window - horizons, 1),
            "epochs": header["training"]["epochs_run"], "MCC_test": test["MCC"],
            "MCC_test_lo": test["MCC_lo"], "MCC_test_hi": test["MCC_hi"], "AUC_test": test["AUC"],
            "MCC_val": val["MCC"], "threshold_val": test["threshold"],
            "feint_alarms": float(np.mean(alarms)) if alarms else np.nan, "feints": len(alarms),
            "contacts_anticipated": ahead / touches if touches else np.nan, "touches": touches,
        })  # fmt: skip
    frame = pd.DataFrame(rows, columns=COLUMNS)
    return frame.sort_values(["configuration", "subjects", "steps"], kind="stable")


def figure(table: pd.DataFrame, curve: dict[str, Any]) -> Any:
    """Test MCC (validation threshold, 95 % interval) against training subjects at the curve's
    session length, and against training minutes for its `long` subjects."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    long = curve["long"]["subjects"]
    for config, rows in table.groupby("configuration", sort=False):
        for ax, sel, x in (
            (axes[0], rows["steps"] == curve["steps"], "subjects"),
            (axes[1], rows["subjects"] == long, "train_minutes"),
        ):
            r = rows[sel].sort_values(x)
            err = [r["MCC_test"] - r["MCC_test_lo"], r["MCC_test_hi"] - r["MCC_test"]]
            line = ax.errorbar(r[x], r["MCC_test"], yerr=err, marker="o", capsize=3, label=config)
            ax.plot(r[x], r["MCC_val"], ls=":", color=line[0].get_color())
    axes[0].set_xscale("log", base=2)
    axes[0].set_xlabel(f"training subjects ({curve['steps']} steps each)")
    axes[1].set_xlabel(f"training minutes ({long} subjects, sessions cut)")
    axes[0].set_ylabel("MCC (test subjects, validation threshold)")
    for ax in axes:
        ax.axhline(0, color="grey", lw=0.5)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, title="solid: test, dotted: val", title_fontsize=8)
    fig.tight_layout()
    return fig


def main(args: argparse.Namespace) -> int:
    """`dpm hri-curve`: the curve's table and figure."""
    import json

    params = parse_params(args.params, "hri_curve")
    curve = params["curve"]
    boot = bootstrap_from({"bootstrap": json.loads(args.bootstrap)}, args.seed)
    outputs = [args.out_table, args.out_figure]
    inputs = [*args.data, *args.labels, *args.models, *args.predictions]
    with Stage("hri_curve", params, inputs=inputs, outputs=outputs, seeds={"seed": args.seed}):
        hri = HRI(data={}, labels={}, bootstrap=boot)
        for d, lab in zip(args.data, args.labels, strict=True):
            split = Path(d).stem
            hri.data[split] = load_npz(d, {"contact": ("E", "T"), "subject": ("E",)})
            hri.labels[split] = load_npz(lab, {"label": ("E", "T")})
        if sorted(hri.data) != ["test", "val"]:
            raise InputError(f"--data: needs val.npz and test.npz, given {sorted(hri.data)}")
        for path in map(Path, args.predictions):
            config, n, s, split = _point_of(path)
            name = f"{config}@{point_name(n, s)}"
            hri.runs[(name, split)] = load_npz(path, SHAPES)
            if name not in hri.configs:
                hri.configs.append(name)
        headers = {
            f"{p.parent.name}@{p.stem}": load_safetensors(p)[1] for p in map(Path, args.models)
        }
        missing = [name for name in hri.configs if name not in headers]
        if missing:
            raise InputError(f"--models: no model file for {missing}")
        table = build_table(hri, headers)
        save_csv(args.out_table, exact_thresholds(table))
        save_figure(args.out_figure, figure(table, curve))
    best = table.sort_values("MCC_val", ascending=False).iloc[0]
    print(
        f"hri-curve: {len(table)} rows; best by validation MCC {best['configuration']}"
        f" n{best['subjects']} s{best['steps']}: test MCC {best['MCC_test']:.3f}"
    )
    return 0
