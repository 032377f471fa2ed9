# Helpers shared by the rule files, which the Snakefile includes after this one. Config
# validation, the workflow's shape (dpm.workflow.Plan: the PAM grid, the HRI folds and grid, the
# learning curve's points, the closed loop's models, the final targets), per-stage params
# (exactly the keys each reads) and report entries.
import json
import os
import re
import shlex
import sys

from snakemake.utils import validate

from dpm.config import validate_config
from dpm.errors import InputError
from dpm.provenance import code_hash
from dpm.params import avoid_stage_params, curve_stage_params, round_base, stage_params
from dpm.workflow import AVOID_SPLITS, CURVE_SCORED, FIGURES, HRI_EVAL_SPLITS, Plan
from dpm.workflow import HRI_CEILINGS, HRI_FIGURES, HRI_SPLITS, HRI_TABLES, TABLES


def refuse(exc):
    """A config that cannot be built: one readable line naming the key, exit status 2."""
    sys.stderr.write(f"dpm: error: {exc}\n")
    sys.exit(2)


# validate_config names the key first; then snakemake's own schema check (same schema); then
# the keys that name something elsewhere in the config (dpm.workflow.Plan).
try:
    validate_config(config)
except InputError as exc:
    refuse(exc)
validate(config, "../../dpm/schemas/config.schema.yaml")
try:
    PLAN = Plan(config)
except InputError as exc:
    refuse(exc)

SCENARIOS = PLAN.scenarios
TRAINING = PLAN.training
HRI_FOLDS = PLAN.hri_folds
AVOID = PLAN.avoid
AVOID_SCENARIO = PLAN.avoid_scenario
AVOID_TRAIN = PLAN.avoid_train
THREADS = config.get("threads", 1)
REPLICATE = "(seed[0-9]+/)?"  # the {replicate} wildcard: '' or 'seed{s}/'
# the report's categories of the tables and figures
PAM = "Perceptual Anticipation Model"
HRI_REPORT = "Human-robot interaction"

# Every file a rule reads or writes, logs and benchmarks too, lies in the profile's own results
# folder (config key `results`: results/ for the quick default, results-tiny/, results-paper/),
# so no command of one profile overwrites or mixes with another's files.
res = PLAN.res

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


def params_of(stage, scenario=None, hri=False):
    """The config keys `stage` reads (dpm/stages.py), as JSON: exactly these rerun it. hri: as
    the HRI rules run the shared CLIs, with `hri.label` / `hri.pam` in place of the bars'.
    """
    return json.dumps(stage_params(config, stage, scenario, hri=hri), sort_keys=True)


def hri_params(stage):
    return params_of(stage, hri=True)


def avoid_params(stage, scenario=None, role=None):
    """What a closed-loop rule passes (dpm.params.avoid_stage_params)."""
    return json.dumps(avoid_stage_params(config, stage, scenario, role), sort_keys=True)


def curve_params(stage, point=None):
    """What a learning-curve rule passes (dpm.params.curve_stage_params)."""
    return json.dumps(curve_stage_params(config, stage, point), sort_keys=True)


def train_flags(input):
    """A closed-loop PAM's flags beyond the bar experiment's train-pam: its branches, and a
    warm-started DAgger-style round's --init (PLAN.avoid_pam_inputs)."""
    keys = input.keys()
    flags = (
        f" --train-branches {input.branches} --train-branch-labels {input.branch_labels}"
        if "branches" in keys
        else ""
    )
    return flags + (f" --init {input.init}" if "init" in keys else "")


def alternatives(names):
    """A wildcard constraint matching exactly these names (none: nothing)."""
    return "|".join(re.escape(n) for n in names) or "^$"


def prov(**outputs):
    """Each named output (a path or a list of them) and beside it, as `{name}_prov`, its
    provenance sidecar(s) (`{path}.prov.json`): every artifact has one."""
    named = {}
    for name, out in outputs.items():
        sidecars = [f"{p}.prov.json" for p in out] if isinstance(out, list) else None
        named.update({name: out, f"{name}_prov": sidecars or f"{out}.prov.json"})
    return named


def saliency_model():
    """Fig. 4.8's model: evaluate.saliency_config (validate_config refuses one outside the
    grid), the grid's first configuration when the key is absent."""
    wanted = config["evaluate"].get("saliency_config", PLAN.pam_configs[0])
    return res(f"models/pam/{wanted}.safetensors")


def reported(path, category, subcategory=None, caption=None, prefix=True):
    """res(path) (prefix=False: path) in the report, with its caption
    workflow/report/{caption}.rst (default: the file's name without its suffix)."""
    caption = caption or os.path.splitext(os.path.basename(path))[0]
    path, caption = res(path) if prefix else path, f"../report/{caption}.rst"
    return report(path, caption, category=category, subcategory=subcategory)


def reported_all(names, path, category, subcategory):
    """prov() of one reported() output per name, `{}` in path the name."""
    return prov(**{n: reported(path.format(n), category, subcategory) for n in names})


def videos(paths, caption, subcategory):
    """Each video a report() output, under Videos / subcategory, with its caption."""
    return [reported(p, "Videos", subcategory, caption, prefix=False) for p in paths]
