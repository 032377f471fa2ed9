"""`dpm hri-ceiling`: the HRI experiment's ideal observer (docs/architecture.md, Ceilings and
floors), a predictor of the same targets as the PAMs from the simulator's privileged state.

For every PAM sample (episode e, step t with pam.window <= t < T - pam.horizons, as
dpm/pam/data.py's Samples) it sees the same window, steps t - j .. t (the states and actions of
every SA_EVERY-th of them, the phase at t: a tenth of the fitting time), of
- `ceiling`: the palm's clearance to the nearest link and its rate, the palm's position and
  velocity, the body's (pelvis') horizontal distance to the arm's base, its rate, its position
  and velocity, the arm's phase (t mod the policy's PERIOD, as sin / cos), the states and actions;
- `ceiling-body`: the same without the hand (body, phase, states, actions): what the approach
  alone tells;
- `ceiling-SA`: the states and actions alone (the PAMs' SA input, with no frames).
One scikit-learn HistGradientBoostingClassifier per horizon p_t+1 .. p_t+k, fitted on the train
subjects' samples against their DDM labels at t+h (the targets the PAMs are trained on), no early
stopping (no random split: the same config gives the same bytes). Its predictions are written for
every split in `dpm evaluate`'s layout (`dpm.evaluate.targets.build_predictions`,
.../predictions/{variant}/{split}.npz), so `dpm hri-tables` scores them exactly as the
models: the MCC-optimal threshold on the validation subjects, pooled over the horizons,
applied to the test subjects, with the same bootstrap.
Split files without the privileged arrays (dpm/hri/privileged.py) are refused, naming the file,
before anything is written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dpm.config import derive_seed, parse_params
from dpm.errors import InputError
from dpm.evaluate.targets import build_predictions, window_targets
from dpm.io import check_shapes, load_npz, save_npz
from dpm.provenance import Stage

VARIANTS = ("ceiling", "ceiling-body", "ceiling-SA")
HAND = ("palm_clearance", "palm_clearance_rate", "palm_pos", "palm_vel")
BODY = ("body_distance", "body_distance_rate", "body_pos", "body_vel", "phase")
SA = ("states", "actions")
FEATURES = {"ceiling": HAND + BODY + SA, "ceiling-body": BODY + SA, "ceiling-SA": SA}
SHAPES = {"states": ("E", "T", 28), "actions": ("E", "T", 7), "contact": ("E", "T")}
PRIV_SHAPES = {
    "palm_pos": ("E", "T", 3),
    "palm_vel": ("E", "T", 3),
    "body_pos": ("E", "T", 3),
    "body_vel": ("E", "T", 3),
    "palm_clearance": ("E", "T"),
}
SA_EVERY = 3  # the states and actions of every third step of the window (t, t - 3, ..)
BOOSTING = {"max_iter": 100, "learning_rate": 0.1, "max_leaf_nodes": 15, "min_samples_leaf": 20,
            "l2_regularization": 1.0}  # fmt: skip


def _rate(x: np.ndarray) -> np.ndarray:
    """[E, T] -> per-step change (backward difference, 0 at t = 0)."""
    return np.diff(x, axis=1, prepend=x[:, :1])


def step_features(data: dict[str, np.ndarray], variant: str, names: tuple[str, ...]) -> np.ndarray:
    """[E, T, F] float32: the variant's features among `names` at every step."""
    from dpm.simulate.policy import PERIOD  # here: dpm.workflow imports VARIANTS, not mujoco
    e, t = data["states"].shape[:2]
    body_d = np.linalg.norm(data["body_pos"][..., :2], axis=-1) if variant != "ceiling-SA" else None
    phase = 2 * np.pi * (np.arange(t) % PERIOD) / PERIOD
    series = {
        "palm_clearance": lambda: data["palm_clearance"],
        "palm_clearance_rate": lambda: _rate(data["palm_clearance"]),
        "palm_pos": lambda: data["palm_pos"],
        "palm_vel": lambda: data["palm_vel"],
        "body_distance": lambda: body_d,
        "body_distance_rate": lambda: _rate(body_d),
        "body_pos": lambda: data["body_pos"],
        "body_vel": lambda: data["body_vel"],
        "phase": lambda: np.broadcast_to(np.stack([np.sin(phase), np.cos(phase)], -1), (e, t, 2)),
        "states": lambda: data["states"],
        "actions": lambda: data["actions"],
    }
    parts = []
    for name in FEATURES[variant]:
        if name not in names:
            continue
        x = np.asarray(series[name](), np.float32)
        parts.append(x[..., None] if x.ndim == 2 else x)
    return np.concatenate(parts, axis=-1) if parts else np.zeros((e, t, 0), np.float32)


def samples(steps: int, episodes: int, window: int, horizons: int) -> tuple[np.ndarray, ...]:
    """(episode [N], t [N]) of every PAM sample of a split (dpm/pam/data.py's order)."""
    if steps - horizons <= window:
        raise InputError(f"episodes of {steps} steps have no sample for window {window}")
    ts = np.arange(window, steps - horizons, dtype=np.int64)
    return np.repeat(np.arange(episodes, dtype=np.int64), len(ts)), np.tile(ts, episodes)


def windows(
    data: dict[str, np.ndarray], variant: str, episode: np.ndarray, t: np.ndarray, window: int
) -> np.ndarray:
    """[N, F]: each sample's window, steps t - j .. t: the privileged series at every step, the
    states and actions at every SA_EVERY-th step back from t (t, t - 3, ..), the phase at t."""
    out = []
    for names, lags in (
        (HAND + BODY[:-1], np.arange(-window, 1)),
        (SA, -np.arange(0, window + 1, SA_EVERY)[::-1]),
        (("phase",), np.zeros(1, np.int64)),
    ):
        feat = step_features(data, variant, names)
        steps = t[:, None] + lags[None, :]
        out.append(feat[episode[:, None], steps].reshape(len(t), -1))
    return np.concatenate(out, axis=1)


def read_split(path: str) -> dict[str, np.ndarray]:
    """A split file's arrays; refused (InputError naming the file) without the privileged state."""
    data = load_npz(path, SHAPES)
    missing = [k for k in PRIV_SHAPES if k not in data]  # every variant: one kind of input
    if missing:
        raise InputError(
            f"{path}: no privileged state ({', '.join(missing)}): simulated before"
            " dpm simulate-hri recorded it; rerun dpm simulate-hri and dpm hri-split"
        )
    check_shapes(data, {**SHAPES, **PRIV_SHAPES}, path)
    return data


def fit_predict(
    train: dict[str, np.ndarray],
    train_labels: np.ndarray,
    sets: list[dict[str, np.ndarray]],
    variant: str,
    window: int,
    horizons: int,
    seed: int,
) -> list[np.ndarray]:
    """prob [N, k] of every set in `sets`, from one classifier per horizon fitted on `train`."""
    from sklearn.ensemble import HistGradientBoostingClassifier
    from threadpoolctl import threadpool_limits

    e, t = samples(train["states"].shape[1], train["states"].shape[0], window, horizons)
    x = windows(train, variant, e, t, window)
    y = window_targets(train_labels, e, t, horizons, "train labels").astype(bool)
    xs = []
    for data in sets:
        ep, ts = samples(data["states"].shape[1], data["states"].shape[0], window, horizons)
        xs.append(windows(data, variant, ep, ts, window))
    probs = [np.zeros((len(v), horizons), np.float32) for v in xs]
    for h in range(horizons):
        if y[:, h].all() or not y[:, h].any():
            rate = float(y[:, h].mean())
            for p in probs:
                p[:, h] = rate
            continue
        clf = HistGradientBoostingClassifier(
            **BOOSTING, early_stopping=False, random_state=derive_seed(seed, "ceiling", variant, h)
        )
        with threadpool_limits(1):  # one OpenMP thread: the same bytes on any machine
            clf.fit(x, y[:, h])
            for p, v in zip(probs, xs, strict=True):
                p[:, h] = clf.predict_proba(v)[:, 1]
    return probs


def main(args: argparse.Namespace) -> int:
    """`dpm hri-ceiling`: the ideal observer's predictions for every given split."""
    params = parse_params(args.params, "hri_ceiling")
    window, horizons = int(params["pam.window"]), int(params["pam.horizons"])
    if args.variant not in VARIANTS:
        raise InputError(f"--variant: '{args.variant}' is not one of {list(VARIANTS)}")
    if not len(args.data) == len(args.labels) == len(args.out):
        raise InputError("--data, --labels and --out need the same number of files")
    sets = [read_split(p) for p in args.data]
    labels = [load_npz(p, {"label": ("E", "T")}) for p in args.labels]
    for d, lab, path in zip(sets, labels, args.labels, strict=True):
        if lab["label"].shape != d["contact"].shape:
            raise InputError(f"{path}: labels do not match the episodes of their split file")
    names = [str(d.get("scenario", "")) for d in sets]
    if "hri_train" not in names:
        raise InputError("--data: no train split file (scenario 'hri_train') to fit on")
    i = names.index("hri_train")
    for out in args.out:
        if Path(out).parent.name != args.variant:
            raise InputError(f"--out {out}: expected .../{args.variant}/{{split}}.npz")
    inputs = [*args.data, *args.labels]
    with Stage(
        "hri_ceiling", params, inputs=inputs, outputs=list(args.out), seeds={"seed": args.seed}
    ):
        probs = fit_predict(
            sets[i], labels[i]["label"], sets, args.variant, window, horizons, args.seed
        )
        for data, lab, prob, out, path in zip(
            sets, labels, probs, args.out, args.data, strict=True
        ):
            e, t = samples(data["states"].shape[1], data["states"].shape[0], window, horizons)
            arrays = build_predictions({"prob": prob, "episode": e, "t": t}, data, lab, path)
            arrays["config"] = np.array(args.variant)
            arrays["scenario"] = np.array(str(data.get("scenario", "")))
            save_npz(out, arrays)
    print(f"hri-ceiling {args.variant}: {len(args.out)} prediction files")
    return 0
