# Helpers shared by every rule file: config validation, per-stage params and code hashes,
# the PAM grid, and the list of final targets.
import json
import sys

from snakemake.utils import validate

from dpm.config import validate_config
from dpm.errors import InputError
from dpm.provenance import code_hash
from dpm.scenarios import SCENARIOS, TRAIN_SCENARIO, splits

# One readable line naming the key first; then snakemake's own schema check (same schema).
try:
    validate_config(config)
except InputError as exc:
    sys.stderr.write(f"dpm: error: {exc}\n")
    sys.exit(2)
validate(config, "../schemas/config.schema.yaml")

THREADS = config.get("threads", 1)


def section(name):
    """A stage's config section as JSON: its params, so a change reruns that stage onward."""
    return json.dumps(config[name], sort_keys=True)


def pam_configs():
    """Grid names as the thesis writes them: ConvLSTM-SA-D, ConvGRU-F, ..."""
    grid = config["pam"]["grid"]
    names = []
    for cell in grid["cells"]:
        for cond in grid["conditioning"]:
            for mod in grid["modalities"]:
                names.append(
                    "-".join([cell] + ([cond] if cond != "none" else []) + [mod])
                )
    return names


def scenario_splits():
    """(scenario, split) pairs that the simulator produces."""
    return [(s, sp) for s in SCENARIOS for sp in splits(s)]


def all_targets():
    targets = ["results/tables/test.csv"]
    for name in ("babble_coverage", "babble_end_effector", "perturbation_score"):
        targets.append(f"results/figures/{name}.png")
    targets += [f"results/figures/scene_{s}.png" for s in SCENARIOS]
    targets += ["results/tables/ddm_grid.csv", "results/tables/labels.csv"]
    return targets + render_targets()
