# Helpers shared by all stages: config validation, per-stage params (exactly the keys each reads),
# the PAM grid, and the list of final targets.
import json
import os
import re
import shlex
import sys

from snakemake.utils import validate

from dpm.config import pam_configurations, validate_config
from dpm.errors import InputError
from dpm.provenance import code_hash
from dpm.scenarios import splits, training
from dpm.params import stage_params

# One readable line naming the key first; then snakemake's own schema check (same schema).
try:
    validate_config(config)
except InputError as exc:
    sys.stderr.write(f"dpm: error: {exc}\n")
    sys.exit(2)
validate(config, "../../dpm/schemas/config.schema.yaml")

# slug -> definition: the config's `scenarios:` section (docs/scenarios.md); TRAINING: those
# with `train: true`, whose train and val splits train and select every PAM.
SCENARIOS = config["scenarios"]
TRAINING = training(SCENARIOS)

THREADS = config.get("threads", 1)

# Every file a rule reads or writes, logs and benchmarks too, lies in the profile's own results
# folder (config key `results`: results/ for the quick default, results-tiny/, results-paper/),
# so no command of one profile overwrites or mixes with another's files.
RESULTS = config["results"]


def res(path):
    """`path` inside this profile's results folder."""
    return f"{RESULTS}/{path}"


# Every rule runs the `dpm` installed next to the Python that runs Snakemake, so that
# `.venv/bin/snakemake` works without an activated venv (a Slurm job reruns this Snakemake and
# finds the same one). Under --sdm conda a job runs in the env of its `conda:` directive, which
# holds the pins but not dpm itself: there `dpm` is that env's `python -m dpm`, importing dpm from
# the project root (the working directory, which `-m` puts first on sys.path).
try:
    from snakemake.settings.types import DeploymentMethod

    _IN_CONDA = DeploymentMethod.CONDA in workflow.deployment_settings.deployment_method
except (ImportError, AttributeError):
    _IN_CONDA = False
BIN = os.path.dirname(sys.executable)
if _IN_CONDA:
    shell.prefix('set -euo pipefail; dpm() { python -m dpm "$@"; }; ')
elif os.path.exists(os.path.join(BIN, "dpm")):
    shell.prefix(f'set -euo pipefail; PATH={shlex.quote(BIN)}:"$PATH"; ')

# With fewer cores than ready jobs Snakemake starts the higher priority first: the critical
# path babble -> train_ddm -> label -> train_pam first, evaluation after the trainings,
# simulation and figures in the gaps (docs/performance.md: end to end).
PRIORITY = {"babble": 50, "train_ddm": 50, "label": 40, "train_pam": 30, "evaluate": 20}


def params_of(stage, scenario=None):
    """The config keys `stage` reads (dpm/stages.py), as JSON: exactly these rerun it."""
    return json.dumps(stage_params(config, stage, scenario), sort_keys=True)


def pam_configs():
    """Grid names as the thesis writes them (ConvLSTM-SA-D, ConvGRU-F, ...), pam.extra's, then
    the model baselines (pam.baselines: SA-only)."""
    return pam_configurations(config["pam"]) + config["pam"].get("baselines", [])


def pam_seeds():
    """The training seeds (pam.seeds; absent: the global seed). The first's models keep the
    plain paths; each further seed s lives under a `seed{s}/` replicate folder."""
    return config["pam"].get("seeds", [config["seed"]])


REPLICATE = "(seed[0-9]+/)?"  # the {replicate} wildcard: '' or 'seed{s}/'


def replicates():
    """The replicate path prefixes: '' for the first seed, 'seed{s}/' for the others."""
    return [""] + [f"seed{s}/" for s in pam_seeds()[1:]]


def replicate_seed(replicate):
    """The training seed of a replicate prefix ('' or 'seed{s}/')."""
    return int(replicate[4:-1]) if replicate else pam_seeds()[0]


def scenario_splits():
    """(scenario, split) pairs that the simulator produces."""
    return [(s, sp) for s in SCENARIOS for sp in splits(SCENARIOS, s)]


def all_targets():
    targets = [res("tables/test.csv")]
    for name in ("babble_coverage", "babble_end_effector", "perturbation_score"):
        targets.append(res(f"figures/{name}.png"))
    targets += [res(f"figures/scene_{s}.png") for s in SCENARIOS]
    targets += [res("tables/ddm_grid.csv"), res("tables/labels.csv")]
    # hri_targets: hri.smk; video_targets: video.smk; avoid_targets: avoid.smk
    return (
        targets + render_targets() + hri_targets() + video_targets() + avoid_targets()
    )


def predictions(configs=None, pairs=None, replicate=""):
    """Predictions files of the given configs x (scenario, split) pairs (default: all) of one
    replicate (default: the first seed's)."""
    configs = pam_configs() if configs is None else configs
    pairs = scenario_splits() if pairs is None else pairs
    return [
        res(f"predictions/{replicate}{c}/{sc}/{sp}.npz")
        for c in configs
        for sc, sp in pairs
    ]


# The thesis' tables and figures (render.smk); all_targets() lists them.
TABLES = {
    "test": "Table 4.2: configurations on the test set",
    "train": "Table 4.1: configurations on the training set",
    "test_protocols": "Test set under every label x threshold protocol",
    "horizons": "Table 4.3: each predictor of the best configuration",
    "generalization": "Tables 4.4-4.6: generalization scenarios",
    "lead_times": "Fig. 4.11 as a table: lead times of each predictor per contact onset",
}
FIGURES = ("collision_example", "roc_horizons", "spikes", "anticipation", "saliency")
# results.md shows these tables, in this order, each with its caption.
RESULTS_TABLES = [*TABLES, "labels", "ddm_grid"]
# More than one of pam.seeds (configs/seeds.yaml): seeds.csv too (render.smk, seeds_table).
SEEDS_TABLE = len(pam_seeds()) > 1
if SEEDS_TABLE:
    RESULTS_TABLES.append("seeds")


def render_targets():
    """Every table and figure the render rules produce (all_targets() includes them)."""
    return (
        [res(f"tables/{t}.csv") for t in TABLES]
        + [res(f"figures/{f}.png") for f in FIGURES]
        + [res("results.md")]
        + ([res("tables/seeds.csv")] if SEEDS_TABLE else [])
    )


def saliency_model():
    """Fig. 4.8's model: evaluate.saliency_config (validate_config refuses one outside the
    grid), the grid's first configuration when the key is absent."""
    wanted = config["evaluate"].get("saliency_config", pam_configs()[0])
    return res(f"models/pam/{wanted}.safetensors")


def reported(path, name, subcategory):
    """A Perceptual Anticipation Model table or figure, with its caption, in the report."""
    return report(
        path,
        caption=f"../report/{name}.rst",
        category="Perceptual Anticipation Model",
        subcategory=subcategory,
    )
