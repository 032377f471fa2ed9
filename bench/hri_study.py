"""What else moves the HRI learning curve's best point, chosen on the validation subject only
(docs/results.md, "What else was tried"); tens of minutes, never in the tests.

    nice -n 19 python -m bench.hri_study DIR [--out /tmp/hri-study] [--only KEY ...]

DIR is a project that built the thesis-size learning curve (`snakemake --configfile
configs/hri_thesis.yaml results-hri-thesis/tables/hri_curve.csv`, curve configs ConvLSTM-SA-D,
SA-only, ConvLSTM-SA-F), e.g. a clone's results-hri-thesis/. Every variant is the curve's
ConvLSTM-SA-F at n36_s500 (36 subjects x 500 steps; ConvLSTM-SA-D where named) trained and
scored with the curve rules' own commands: `dpm train-pam` with the params of the curve's
sidecar (models/ConvLSTM-SA-F/n36_s500.safetensors.prov.json), changed as the variant says,
seed 0, one thread, on the point's training set, selecting on the validation subject; `dpm
evaluate` on the validation and test subjects. Each goes to OUT/<variant>/ in the curve's
layout (models/{config}/n36_s500.safetensors, predictions/{config}/n36_s500/{val,test}.npz);
a finished variant (its run.json, same params) is not trained again. KEY: see VARIANTS.

The row is dpm.hri.curve.build_table's, with the curve's bootstrap (1000 draws, 95 %, seed 0):
validation MCC, test MCC at the validation threshold with its interval over interactions, the
share of feints alarmed by any p_t+h and of touches every p_t+h saw coming; beside them
hri_feints.csv's near row (`_near`: feints alarmed by any of p_t+1..p_t+3, touches seen coming
by all three); the validation MCC's interval, and each variant's MCC minus the baseline's on
the validation and on the test subjects per bootstrap replicate (the same interactions drawn
for both: a paired 95 % interval). The curve's own rows for the same point
(tables/hri_curve.csv) follow. Results: bench/results/hri_study.json and a markdown table on
stdout.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from dpm import metrics
from dpm.config import derive_seed
from dpm.hri.curve import build_table
from dpm.hri.scores import HRI, feint_alarms, interaction_groups, touches_ahead
from dpm.hri.tables import NEAR
from dpm.io import load_npz, load_safetensors, sha256
from dpm.scoring import SHAPES, bootstrap_from

POINT = "n36_s500"
BOOTSTRAP = {"level": 0.95, "samples": 1000}  # config.yaml evaluate.bootstrap, as the curve's
SEED = 0
EVALUATE = {"batch_size": 256}  # config.yaml evaluate, as the curve's evaluate rule passes it

# key -> (what the table calls it, configuration, changes to the curve's train_pam params)
VARIANTS: dict[str, tuple[str, str, dict[str, Any]]] = {
    "baseline": ("baseline (the curve's)", "ConvLSTM-SA-F", {}),
    "augment": (
        "augment shift 2, brightness 0.2",
        "ConvLSTM-SA-F",
        {"augment": {"shift": 2, "brightness": 0.2}},
    ),
    "pos_weight1": ("pos_weight 1 (curve: 3)", "ConvLSTM-SA-F", {"pos_weight": 1}),
    "epochs2x": ("epochs x2 (4)", "ConvLSTM-SA-F", {"epochs": "x2"}),
    # 0.005 of the camera's 0.1-8 m range: about 4 cm per pixel and frame. Not in the default
    # set (another ~5 CPU minutes): --only sad_augment
    "sad_augment": (
        "SA-D, augment shift 2, depth_noise 0.005",
        "ConvLSTM-SA-D",
        {"augment": {"shift": 2, "depth_noise": 0.005}},
    ),
}
DEFAULT = ("baseline", "augment", "pos_weight1", "epochs2x")


def curve_params(project: Path, config: str) -> dict[str, Any]:
    """The train_pam params the curve's rule passed for this configuration at POINT."""
    prov = project / "hri/curve/models" / config / f"{POINT}.safetensors.prov.json"
    argv = json.loads(prov.read_text())["argv"]
    return json.loads(argv[argv.index("--params") + 1])


def variant_params(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for key, value in changes.items():
        out[key] = out[key] * int(value[1:]) if isinstance(value, str) else value
    return out


def run(cmd: list[str], log: Path) -> float:
    """One dpm command (this interpreter, one thread), stdout and stderr to log; wall s."""
    env = {**os.environ, "LP_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    t0 = time.perf_counter()
    with log.open("w") as fh:
        res = subprocess.run([sys.executable, "-m", "dpm", *cmd], stdout=fh, stderr=fh, env=env)
    if res.returncode:
        raise SystemExit(f"{' '.join(cmd[:1])} failed ({res.returncode}): see {log}")
    return time.perf_counter() - t0


def train_and_evaluate(project: Path, out: Path, config: str, params: dict[str, Any]) -> dict:
    """The curve's hri_curve_train_pam and hri_curve_evaluate rules for one model, into out."""
    done = out / "run.json"
    if done.is_file():
        record = json.loads(done.read_text())
        if record["params"] == params and record["config"] == config:
            return record
    model = out / "models" / config / f"{POINT}.safetensors"
    preds = [out / "predictions" / config / POINT / f"{sp}.npz" for sp in ("val", "test")]
    for p in (model, *preds):
        p.parent.mkdir(parents=True, exist_ok=True)
    train_s = run(
        ["train-pam", "--params", json.dumps(params, sort_keys=True), "--seed", str(SEED),
         "--name", config,
         "--train-data", str(project / f"hri/curve/data/{POINT}.npz"),
         "--train-labels", str(project / f"hri/curve/labels/{POINT}.npz"),
         "--val-data", str(project / "hri/data/val.npz"),
         "--val-labels", str(project / "hri/labels/val.npz"),
         "--out", str(model), "--threads", "1"],
        out / "train_pam.log",
    )  # fmt: skip
    eval_s = run(
        ["evaluate", "--params", json.dumps(EVALUATE), "--model", str(model),
         "--data", *(str(project / f"hri/data/{sp}.npz") for sp in ("val", "test")),
         "--labels", *(str(project / f"hri/labels/{sp}.npz") for sp in ("val", "test")),
         "--out", *map(str, preds), "--threads", "1"],
        out / "evaluate.log",
    )  # fmt: skip
    prov = json.loads(Path(f"{model}.prov.json").read_text())
    record = {
        "config": config,
        "params": params,
        "model_sha256": sha256(model),
        "train_wall_s": round(train_s, 1),
        "train_cpu_s": prov["cpu_s"],
        "evaluate_wall_s": round(eval_s, 1),
        "precision": prov["numerics"]["precision"],
    }
    done.write_text(json.dumps(record, indent=1))
    return record


def replicates(hri: HRI, name: str, split: str, threshold: float) -> np.ndarray:
    """[B] MCC of HRI.row's bootstrap replicates (same draws: paired across models)."""
    run = hri.run(name, split)
    y, prob = run["label"].astype(bool), run["prob"]
    groups, n_groups = interaction_groups(hri.data[split], run)
    counts = metrics.group_counts(y, prob, threshold, groups, n_groups)
    counts = counts[counts.sum(axis=1) > 0]
    seed = derive_seed(hri.bootstrap.seed, "bootstrap", "hri", split, str(None))
    boot = metrics.resample_weights(len(counts), hri.bootstrap.samples, seed) @ counts
    return metrics.mcc(*boot.T.astype(np.float64))


def score(project: Path, out: Path, config: str) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """build_table's row for this model, loaded as `dpm hri-curve` loads the curve's, with the
    validation MCC's interval; and the MCC replicates on val and test (validation threshold)."""
    hri = HRI(data={}, labels={}, bootstrap=bootstrap_from({"bootstrap": BOOTSTRAP}, SEED))
    for split in ("val", "test"):
        hri.data[split] = load_npz(
            project / f"hri/data/{split}.npz", {"contact": ("E", "T"), "subject": ("E",)}
        )
        hri.labels[split] = load_npz(project / f"hri/labels/{split}.npz", {"label": ("E", "T")})
        path = out / "predictions" / config / POINT / f"{split}.npz"
        hri.runs[(f"{config}@{POINT}", split)] = load_npz(path, SHAPES)
    hri.configs.append(f"{config}@{POINT}")
    header = load_safetensors(out / "models" / config / f"{POINT}.safetensors")[1]
    name = f"{config}@{POINT}"
    row = build_table(hri, {name: header}).iloc[0].to_dict()
    # hri_feints.csv's near row: a feint counts when any of p_t+1..p_t+3 fired during its
    # reach, a touch when every one of them saw it coming
    thr = row["threshold_val"]
    feints = np.array([f for _, f in feint_alarms(hri, name, "test", thr)], bool)
    episodes = range(len(hri.data["test"]["subject"]))
    touches = np.concatenate([touches_ahead(hri, name, "test", e, thr) for e in episodes])
    row["feint_alarms_near"] = float(feints[:, :NEAR].any(axis=1).mean())
    row["contacts_anticipated_near"] = float(touches[:, :NEAR].all(axis=1).mean())
    val = hri.row(name, "val")
    row["MCC_val_lo"], row["MCC_val_hi"] = val["MCC_lo"], val["MCC_hi"]
    row["best_epoch"] = header["training"]["best_epoch"]
    row["val_loss"] = header["training"]["val_loss"]
    reps = {split: replicates(hri, name, split, thr) for split in ("val", "test")}
    q = [(1 - BOOTSTRAP["level"]) / 2, (1 + BOOTSTRAP["level"]) / 2]
    assert np.allclose(np.quantile(reps["test"], q), [row["MCC_test_lo"], row["MCC_test_hi"]])
    return {k: v.item() if hasattr(v, "item") else v for k, v in row.items()}, reps


def paired(reps: dict[str, np.ndarray], base: dict[str, np.ndarray]) -> dict[str, float]:
    """Variant minus baseline MCC per bootstrap replicate: the 95 % interval of the difference
    on the validation and on the test subjects (same interactions drawn for both models)."""
    q = [(1 - BOOTSTRAP["level"]) / 2, (1 + BOOTSTRAP["level"]) / 2]
    out = {}
    for split in ("val", "test"):
        lo, hi = np.quantile(reps[split] - base[split], q)
        out[f"dMCC_{split}_lo"], out[f"dMCC_{split}_hi"] = float(lo), float(hi)
    return out


def curve_rows(project: Path) -> list[dict[str, Any]]:
    table = pd.read_csv(project / "tables/hri_curve.csv")
    sel = table[(table["subjects"] == 36) & (table["steps"] == 500)]
    return [{k: v.item() if hasattr(v, "item") else v for k, v in r.items()}
            for r in sel.to_dict("records")]  # fmt: skip


def _ci(r: dict[str, Any], key: str) -> str:
    lo, hi = r.get(f"{key}_lo"), r.get(f"{key}_hi")
    return f" [{lo:.3f}, {hi:.3f}]" if lo is not None else ""


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| variant | configuration | val MCC [95 %] | test MCC [95 %] | AUC test |"
        " val - baseline | test - baseline |"
        " feints alarmed p_t+1..3 (any p_t+h) | contacts anticipated p_t+1..3 (all p_t+h) |"
        " epochs (best) | train wall (CPU) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        wall = ""
        if r.get("train_wall_s"):
            wall = f"{r['train_wall_s'] / 60:.1f} min ({r['train_cpu_s'] / 60:.1f} CPU)"
        best = f" ({r['best_epoch']})" if r.get("best_epoch") else ""
        near = r.get("feint_alarms_near"), r.get("contacts_anticipated_near")
        feint = f"({r['feint_alarms']:.1%})"
        ahead = f"({r['contacts_anticipated']:.1%})"
        if near[0] is not None:
            feint, ahead = f"{near[0]:.1%} {feint}", f"{near[1]:.1%} {ahead}"
        lines.append(
            f"| {r['variant']} | {r['configuration']} | {r['MCC_val']:.3f}{_ci(r, 'MCC_val')} |"
            f" {r['MCC_test']:.3f}{_ci(r, 'MCC_test')} | {r['AUC_test']:.3f} |"
            f" {_ci(r, 'dMCC_val').strip()} | {_ci(r, 'dMCC_test').strip()} | {feint} | {ahead} |"
            f" {r['epochs']}{best} | {wall} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("project", type=Path, help="e.g. a clone's results-hri-thesis")
    ap.add_argument("--out", type=Path, default=Path("/tmp/hri-study"))
    ap.add_argument("--only", nargs="+", choices=list(VARIANTS), help=f"default: {DEFAULT}")
    args = ap.parse_args()
    project = args.project.resolve()
    keys = args.only or list(DEFAULT)
    rows, runs, reps = [], {}, {}
    for key in keys:
        name, config, changes = VARIANTS[key]
        params = variant_params(curve_params(project, config), changes)
        out = args.out / key
        print(f"{key}: {config} {json.dumps(changes)}", file=sys.stderr, flush=True)
        record = train_and_evaluate(project, out, config, params)
        row = {"key": key, "variant": name, "changes": changes, **record}
        scored, reps[key] = score(project, out, config)
        row.update(scored)
        runs[key] = row
        rows.append(row)
        print(
            f"  val MCC {row['MCC_val']:.3f}, test MCC {row['MCC_test']:.3f}, train"
            f" {record['train_wall_s']:.0f} s",
            file=sys.stderr,
            flush=True,
        )
    if "baseline" in reps:
        for key, row in runs.items():
            row.update(paired(reps[key], reps["baseline"]))
    curve = curve_rows(project)
    base = next((c for c in curve if c["configuration"] == "ConvLSTM-SA-F"), None)
    if "baseline" in runs and base is not None:
        prov = project / "hri/curve/models/ConvLSTM-SA-F" / f"{POINT}.safetensors.prov.json"
        want = next(iter(json.loads(prov.read_text())["outputs"].values()))
        runs["baseline"]["same_bytes_as_curve"] = runs["baseline"]["model_sha256"] == want
    result = {"project": str(project), "point": POINT, "variants": rows, "curve": curve}
    dest = Path(__file__).parent / "results" / "hri_study.json"
    dest.parent.mkdir(parents=True, exist_ok=True)
    dest.write_text(json.dumps(result, indent=1, default=str))
    shown = rows + [{**c, "variant": f"curve's row ({c['configuration']})"} for c in curve]
    print(markdown(shown))
    if "baseline" in runs:
        print(f"baseline model bytes as the curve's: {runs['baseline'].get('same_bytes_as_curve')}")


if __name__ == "__main__":
    main()
