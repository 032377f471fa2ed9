# Helpers of hri.smk: the folds (a function of the config, as results/hri/folds.json records
# them), the HRI grid's configurations, and the HRI targets.
import re
import sys

from dpm.hri.folds import SPLITS as HRI_SPLITS
from dpm.hri.folds import HELDOUT as HRI_HELDOUT
from dpm.errors import InputError
from dpm.hri.folds import assign as hri_assign
from dpm.params import stage_params

try:  # fold sizes that do not add up: one line naming the key, as common.smk's check
    HRI_FOLDS = hri_assign(config["hri"], config["seed"])
except InputError as exc:
    sys.stderr.write(f"dpm: error: {exc}\n")
    sys.exit(2)
HRI_SUBJECTS = sorted(s for split in HRI_SPLITS for s in HRI_FOLDS[split])
# held-out kinds of people (beyond the thesis): simulated and evaluated, in no fold
HRI_FOLDS[HRI_HELDOUT] = list(config["hri"]["heldout"])
HRI_EVAL_SPLITS = (*HRI_SPLITS, HRI_HELDOUT)
HRI_TABLES = (
    "train",
    "test",
    "horizons_D",
    "horizons_F",
    "subjects",
    "labels",
    "heldout",
    "feints",
)
HRI_FIGURES = (
    "approach",
    "ddm_score",
    "predictions",
    "ahead",
    "feint_alarms",
    "feint_curve",
)


def hri_params(stage):
    """params_of(stage) as the HRI rules run the shared CLIs: with `hri.label` / `hri.pam` in
    place of the bar experiment's keys (dpm/stages.py)."""
    return json.dumps(stage_params(config, stage, hri=True), sort_keys=True)


def hri_configs():
    """The HRI grid's configurations, named as the thesis does (Tables 4.7 / 4.8)."""
    grid = config["hri"]["grid"]
    return [
        "-".join([cell] + ([cond] if cond != "none" else []) + [mod])
        for cell in grid["cells"]
        for cond in grid["conditioning"]
        for mod in grid["modalities"]
    ]


def hri_predictions(splits=HRI_EVAL_SPLITS):
    return [
        res(f"hri/predictions/{c}/{sp}.npz") for c in hri_configs() for sp in splits
    ]


def hri_targets():
    """Every HRI table and figure (all_targets() includes them)."""
    return [res(f"tables/hri_{t}.csv") for t in HRI_TABLES] + [
        res(f"figures/hri_{f}.png") for f in HRI_FIGURES
    ]


def hri_reported(path, name, subcategory):
    return report(
        path,
        caption=f"../report/hri_{name}.rst",
        category="Human-robot interaction",
        subcategory=subcategory,
    )
