"""What each stage reads: its config keys and its code (docs/architecture.md, Precise reruns).

A rule's params carry `stage_params(config, stage)`, exactly the keys of `STAGES[stage].reads`,
and `parse_params` hands the stage only those keys, so a stage that reads one more fails on its
first run (KeyError) instead of silently missing reruns. The code hash covers the modules the
stage's entry module imports, followed through the import statements themselves (`sources`), so
it cannot drift from the code: editing dpm/label/report.py reruns label_report, not label.
"""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from dpm.scenarios import catalogue

PACKAGE_DIR = Path(__file__).resolve().parent
DATA_SUFFIXES = (".c", ".h", ".xml")  # non-Python code a package reads (the native kernels)


@dataclass(frozen=True)
class StageSpec:
    modules: tuple[str, ...]  # where the stage's main runs (what cli.py's dispatch reaches)
    section: str | None  # the config section its --params come from (None: no --params)
    reads: tuple[str, ...] = ()  # the keys of that section it reads, nothing else
    # "one": the definition of the scenario it runs (params["scenario"], its slug included);
    # "all": every scenario's name and training flag (params["scenarios"], scenarios.catalogue)
    scenarios: str | None = None
    # keys of other sections it reads too, "section.key" (params["section.key"])
    borrows: tuple[str, ...] = ()
    # keys of `reads` a run may go without (the rule passes what that run reads; avoid)
    optional: tuple[str, ...] = ()


STAGES: dict[str, StageSpec] = {
    "babble": StageSpec(
        ("dpm.babble",), "babble", ("steps", "mu", "sigma", "sampler", "val_fraction", "range")
    ),
    # policy, maneuvers: optional (absent = the constant policy, the params of before)
    "simulate": StageSpec(
        ("dpm.simulate",),
        "simulate",
        ("resolution", "steps", "episodes", "bar_speed", "policy", "maneuvers"),
        "one",
    ),
    "train_ddm": StageSpec(
        ("dpm.ddm.train",),
        "ddm",
        ("hidden", "depth", "dropout", "epochs", "lr", "batch_size", "grid"),
    ),
    "label_threshold": StageSpec(("dpm.label.stage",), "label", ("mc_passes", "quantile", "score")),
    "label": StageSpec(("dpm.label.stage",), "label", ("mc_passes", "quantile", "score")),
    "label_report": StageSpec(("dpm.label.report",), "label", ("score", "tolerance"), "all"),
    # pam.grid names the configurations (the rule's wildcard), so it is not a training param:
    # adding a cell to the grid trains the new models and leaves the others alone.
    "train_pam": StageSpec(
        ("dpm.pam.stage",),
        "pam",
        (
            "window",
            "horizons",
            "pos_weight",
            "channels",
            "strides",
            "epochs",
            "batch_size",
            "lr",
            "dense",
            "sa_encoder",
            "sa_hidden",
            "patience",
            "mode",
            "sequence_length",
            "precision",
            "implementation",
            "augment",
            "plan_steps",  # optional, absent = 1: today's params (and their hash) unchanged
        ),
    ),
    "predict": StageSpec(("dpm.predict",), None),
    "evaluate": StageSpec(("dpm.evaluate",), "evaluate", ("batch_size",)),
    "tables": StageSpec(
        ("dpm.render.tables",), "evaluate", ("bootstrap", "lead_quiet", "lead_tolerance"), "all"
    ),
    "figures": StageSpec(
        ("dpm.render.figures",),
        "evaluate",
        ("bootstrap", "lead_quiet", "lead_tolerance", "saliency_config", "saliency_horizon"),
        "all",
    ),
    "seeds_table": StageSpec(("dpm.render.seeds",), "evaluate", ("bootstrap",), "all"),
    "video": StageSpec(("dpm.render.video",), "evaluate", ("video_fps",), "all"),
    "results_page": StageSpec(("dpm.render.markdown",), "evaluate"),
    "simulate_hri": StageSpec(
        ("dpm.hri.episode",),
        "hri",
        (
            "subjects",
            "steps",
            "resolution",
            "feint_fraction",
            "divergence_steps",
            "state_noise",
            "force_range",
            "contact",
            "people",
            "timing",
            "heldout",
            "heldout_steps",
        ),
    ),
    "hri_folds": StageSpec(("dpm.hri.folds",), "hri", ("subjects", "folds", "rotate", "heldout")),
    "hri_split": StageSpec(("dpm.hri.folds",), "hri", ("heldout",)),
    # hri.label, hri.pam: the shared stages' keys (stage_params, hri=True); hri.grid: the DAG
    "hri_render": StageSpec(("dpm.hri.tables", "dpm.hri.figures"), "hri", ()),
    # the learning curve (hri.curve names its points: the DAG); the split reads only its files
    "hri_curve_split": StageSpec(("dpm.hri.curve",), "hri", ()),
    "hri_curve": StageSpec(("dpm.hri.curve",), "hri", ("curve",)),
    # the closed loop (ch. 5): its episodes' bars as simulate's, its reactive DDM as label's
    "avoid": StageSpec(
        ("dpm.avoid.stage",),
        "avoid",
        (
            "steps",
            "episodes",
            "test_scenarios",
            "horizon",
            "taus",
            "random_rates",
            "candidates",
            "fixed",
        ),
        "one",
        ("simulate.bar_speed", "label.mc_passes", "label.quantile", "label.score"),
        ("taus", "random_rates", "candidates", "fixed", "horizon"),  # AVOID_READS: per controller
    ),
    "avoid_branch": StageSpec(
        ("dpm.avoid.branches",),
        "avoid",
        ("branches", "maneuvers", "candidates", "steps"),
        "one",
        ("simulate.bar_speed", "simulate.resolution", "pam.window", "pam.horizons"),
    ),
    "avoid_tau": StageSpec(("dpm.avoid.report",), "avoid", ("max_cost",)),
    "avoid_report": StageSpec(("dpm.avoid.report",), "avoid", ("bootstrap", "max_cost"), "all"),
    "avoid_models": StageSpec(("dpm.avoid.models",), "avoid", ("bootstrap", "plan_steps")),
    "avoid_video": StageSpec(("dpm.avoid.video",), "avoid", ("horizon",)),
}


def stage_params(
    config: Mapping[str, Any], stage: str, scenario: str | None = None, hri: bool = False
) -> dict[str, Any]:
    """The part of `config` that `stage` reads: its section's keys in STAGES[stage].reads that
    the config sets (an optional key left out stays out; `("*",)`: the whole section), plus the
    scenario definitions it reads (`scenario`: the one it runs). `hri`: a shared stage as the HRI
    rules run it, with the keys `hri.label` / `hri.pam` set in place of its section's."""
    spec = STAGES[stage]
    if spec.section is None:
        return {}
    section = config[spec.section]
    if spec.reads == ("*",):
        out = dict(section)
    else:
        out = {k: section[k] for k in spec.reads if k in section}
    if hri and spec.section != "hri":
        out.update(config.get("hri", {}).get(spec.section, {}))
    if spec.scenarios == "one":
        if scenario not in config["scenarios"]:
            raise KeyError(f"{stage} runs one scenario: '{scenario}' is not in config scenarios")
        out["scenario"] = {"slug": scenario, **config["scenarios"][scenario]}
    elif spec.scenarios == "all":
        out["scenarios"] = catalogue(config["scenarios"])
    for dotted in spec.borrows:
        section_name, key = dotted.split(".")
        out[dotted] = config[section_name][key]
    return out


AVOID_ROLES = ("vision", "sa", "plan")  # the closed loop's PAMs (dpm/avoid/controllers.py)
# What each controller's `dpm avoid` run reads beyond the episodes' keys (steps, episodes,
# test_scenarios, the scenario, simulate.bar_speed): a key reruns only the controllers it steers.
AVOID_READS: dict[str, tuple[str, ...]] = {
    "none": (),
    "reactive": ("fixed", "label.mc_passes", "label.quantile", "label.score"),
    "random": ("random_rates", "candidates"),
    "vision": ("taus", "horizon", "fixed"),
    "sa": ("taus", "horizon", "candidates"),
    "plan": ("taus", "horizon", "candidates"),
    "oracle": ("horizon", "candidates"),
}
AVOID_EPISODES = ("steps", "episodes", "test_scenarios", "scenario", "simulate.bar_speed")


def avoid_stage_params(
    config: Mapping[str, Any], stage: str, scenario: str | None = None, role: str | None = None
) -> dict[str, Any]:
    """What a closed-loop rule (avoid.smk) passes where it differs from the bar experiment's:
    simulate under the varied policy with `avoid.maneuvers`; train_pam of the `plan` role with
    `avoid.plan_steps`; `avoid` (role: the controller) only the keys that controller reads
    (AVOID_READS). Other stages: stage_params."""
    params = stage_params(config, stage, scenario)
    avoid = config["avoid"]
    if stage == "avoid" and role is not None:
        keep = {*AVOID_EPISODES, *AVOID_READS[role]}
        params = {k: v for k, v in params.items() if k in keep}
    elif stage == "simulate":
        params.update(policy="varied", maneuvers=avoid["maneuvers"], episodes=avoid["data"])
        # the scenario's own episode counts are the bar experiment's: the closed loop's rule
        params["scenario"] = {k: v for k, v in params["scenario"].items() if k != "episodes"}
    elif stage == "train_pam" and role == "plan" and avoid["plan_steps"] > 1:
        params["plan_steps"] = avoid["plan_steps"]
    return params


CURVE_POINT = re.compile(r"^n(\d+)_s(\d+)$")  # a learning-curve point's name: n{subjects}_s{steps}


def curve_epochs(curve: Mapping[str, Any], n: int, s: int, window: int, horizons: int) -> int:
    """Epochs that show a learning-curve model (n subjects of s steps) about `hri.curve.samples`
    training samples, within [1, max_epochs] (dpm/hri/curve.py)."""
    per_epoch = n * max(s - window - horizons, 1)
    return int(min(curve["max_epochs"], max(1, -(-curve["samples"] // per_epoch))))


def curve_stage_params(
    config: Mapping[str, Any], stage: str, point: tuple[int, int] | None = None
) -> dict[str, Any]:
    """What a learning-curve rule (hri_curve.smk) passes where it differs from the HRI rules':
    simulate_hri with the curve's extra subjects counted and its session length; train_pam
    with the epochs of `point` (n subjects, s steps). Other stages: stage_params(hri=True)."""
    hri, curve = config["hri"], config["hri"]["curve"]
    params = stage_params(config, stage, hri=stage != "simulate_hri")
    if stage == "simulate_hri":
        extra = max(0, max(curve["subjects"]) - hri["folds"]["train"])
        params.update(subjects=hri["subjects"] + extra, steps=curve["steps"])
    elif stage == "train_pam" and point is not None:
        params["epochs"] = curve_epochs(curve, *point, params["window"], params["horizons"])
    return params


def _module_file(name: str, root: Path) -> Path | None:
    if name == "dpm":
        return root / "__init__.py"
    rel = Path(*name.split(".")[1:])
    for candidate in (root / rel / "__init__.py", root / rel.with_suffix(".py")):
        if candidate.is_file():
            return candidate
    return None


def _imported(name: str, path: Path, top_level_only: bool, root: Path) -> set[str]:
    """dpm modules named by `path`'s import statements (function-local ones too, unless
    `top_level_only`: a package's __init__ reached as a parent runs only its top level)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for module, level, names in _import_statements(path.read_text(), top_level_only):
        base = module
        if level:
            parent = package.split(".")[: len(package.split(".")) - level + 1]
            base = ".".join(parent + ([module] if module else []))
        if names is None:  # `import a.b`
            found.add(module)
            continue
        found.add(base)
        found |= {f"{base}.{alias}" for alias in names}  # `from pkg import mod`
    return {m for m in found if m.split(".")[0] == "dpm" and _module_file(m, root)}


@cache  # keyed by the text: the Snakefile hashes every stage, and most files reach many
def _import_statements(
    source: str, top_level_only: bool
) -> tuple[tuple[str, int, tuple[str, ...] | None], ...]:
    """(module, relative level, imported names or None for `import m`) of each import."""
    tree = ast.parse(source)
    nodes = tree.body if top_level_only else ast.walk(tree)
    out: list[tuple[str, int, tuple[str, ...] | None]] = []
    for node in nodes:
        if isinstance(node, ast.Import):
            out += [(alias.name, 0, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = tuple(alias.name for alias in node.names)
            out.append((node.module or "", node.level, names))
    return tuple(out)


@cache
def sources(module: str, root: Path = PACKAGE_DIR) -> tuple[Path, ...]:
    """Every file that importing and running `module` can execute or read: the dpm modules it
    imports, transitively, each one's parent packages, and the non-Python code (DATA_SUFFIXES)
    kept beside a package's modules outside any subpackage (dpm/pam/fast/native/)."""
    files: set[Path] = set()
    todo: list[tuple[str, bool]] = [(module, False)]
    seen: set[tuple[str, bool]] = set()
    while todo:
        name, top_only = todo.pop()
        path = _module_file(name, root)
        if (name, top_only) in seen or path is None:
            continue
        seen.add((name, top_only))
        files.add(path)
        todo += [(m, False) for m in _imported(name, path, top_only, root)]
        parts = name.split(".")
        todo += [(".".join(parts[:i]), True) for i in range(1, len(parts))]
        files |= _data_files(path.parent)
    return tuple(sorted(files))


@cache
def _data_files(package: Path) -> frozenset[Path]:
    out: set[Path] = set()
    for path in package.rglob("*"):
        if path.suffix not in DATA_SUFFIXES:
            continue
        inner = path.parent
        while inner != package and not (inner / "__init__.py").is_file():
            inner = inner.parent
        if inner == package:
            out.add(path)
    return frozenset(out)
