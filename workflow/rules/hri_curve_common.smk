# Helpers of hri_curve.smk: the curve's points, its training pool and the params its rules
# pass (dpm.params.curve_stage_params, which `dpm audit` checks the sidecars against).
from dpm.hri.curve_points import check as curve_check
from dpm.hri.curve_points import point_name, points as curve_points, pool as curve_pool
from dpm.params import curve_stage_params

HRI_CURVE = config["hri"]["curve"]
try:  # a point this config cannot build: one line naming the key
    curve_check(HRI_CURVE, config["hri"], HRI_FOLDS["train"])
except InputError as exc:
    sys.stderr.write(f"dpm: error: {exc}\n")
    sys.exit(2)
HRI_CURVE_POINTS = {point_name(n, s): (n, s) for n, s in curve_points(HRI_CURVE)}
HRI_CURVE_POOL = curve_pool(HRI_CURVE, config["hri"], HRI_FOLDS["train"])
HRI_CURVE_EXTRA = [s for s in HRI_CURVE_POOL if s not in HRI_FOLDS["train"]]
HRI_CURVE_SCORED = ("val", "test")


def curve_sessions(wildcards):
    """The point's training sessions: the pool's first n (train fold, then the extras)."""
    n, _ = HRI_CURVE_POINTS[wildcards.point]
    return [
        res(f"hri/{'curve/' if s in HRI_CURVE_EXTRA else ''}subjects/{s}.npz")
        for s in HRI_CURVE_POOL[:n]
    ]


def curve_simulate_params():
    """simulate_hri's keys with the extras counted and the curve's session length."""
    return json.dumps(curve_stage_params(config, "simulate_hri"), sort_keys=True)


def curve_train_params(wildcards):
    """The HRI training's keys, with the epochs that show the model hri.curve.samples."""
    point = HRI_CURVE_POINTS[wildcards.point]
    return json.dumps(curve_stage_params(config, "train_pam", point), sort_keys=True)


def curve_predictions():
    return [
        res(f"hri/curve/predictions/{c}/{p}/{sp}.npz")
        for c in HRI_CURVE["configs"]
        for p in HRI_CURVE_POINTS
        for sp in HRI_CURVE_SCORED
    ]
