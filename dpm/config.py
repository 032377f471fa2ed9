"""The config: schema validation with one-line errors, stage params from the CLI, seeds.

Snakemake validates the whole config against dpm/schemas/config.schema.yaml (package data, and
the section files it names) at parse time; each `dpm <stage>` validates its own section again, so a
stage run by hand refuses bad input too.
"""

from __future__ import annotations

import copy
import difflib
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import yaml

from dpm.errors import InputError

SCHEMA_PATH = Path(__file__).resolve().parent / "schemas" / "config.schema.yaml"  # package data
# The checkout dpm runs from, when it runs from one (its config.yaml: the quick profile).
PROJECT_ROOT = Path(__file__).resolve().parent.parent


@functools.cache
def schema() -> dict[str, Any]:
    """The whole schema, each section's file (`$ref: <section>.schema.yaml`) read in place, as
    Snakemake's `validate` resolves it."""
    root = yaml.safe_load(SCHEMA_PATH.read_text())
    for name, section in root["properties"].items():
        if "$ref" in section:
            root["properties"][name] = yaml.safe_load(
                (SCHEMA_PATH.parent / section["$ref"]).read_text()
            )
    return root


def section_defaults(section: str) -> dict[str, Any]:
    """The schema's `default:` of each optional key of `section`: the one place a default is
    written (a stage fills what the config leaves out from here)."""
    props = schema()["properties"][section]["properties"]
    return {k: copy.deepcopy(v["default"]) for k, v in props.items() if "default" in v}


def _first_error(instance: Any, sub_schema: dict[str, Any], prefix: str) -> str | None:
    """One line: every unknown or missing key at once (an unknown one with the nearest valid
    name), else the first other violation."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(sub_schema)
    errors = sorted(validator.iter_errors(instance), key=lambda e: list(e.absolute_path))
    if not errors:
        return None
    keys = [msg for err in errors for msg in _key_messages(err, prefix)]
    if keys:
        return "; ".join(keys)
    err = errors[0]
    key = ".".join(filter(None, [prefix, *map(str, err.absolute_path)]))
    return f"config key '{key or '<root>'}': {err.message}"


def _key_messages(err: Any, prefix: str) -> list[str]:
    """'config key ...: unknown key (did you mean ...?)' / ': missing' for a key error."""
    where = ".".join(filter(None, [prefix, *map(str, err.absolute_path)]))
    known = list(err.schema.get("properties", {}))
    if err.validator == "additionalProperties":
        out = []
        for extra in sorted(set(err.instance) - set(known)):
            near = difflib.get_close_matches(extra, known, n=1)
            hint = f" (did you mean '{'.'.join(filter(None, [where, near[0]]))}'?)" if near else ""
            out.append(f"config key '{'.'.join(filter(None, [where, extra]))}': unknown key{hint}")
        return out
    if err.validator == "required":
        missing = err.message.split("'")[1] if "'" in err.message else err.message
        return [f"config key '{'.'.join(filter(None, [where, missing]))}': missing"]
    return []


def validate_config(config: dict[str, Any]) -> None:
    """Raise InputError naming the first offending key of the whole config: the schema's checks,
    then the keys that name something elsewhere in the config."""
    msg = _first_error(config, schema(), "") or _reference_error(config)
    if msg:
        raise InputError(msg)


def pam_config_names(grid: dict[str, list[str]]) -> list[str]:
    """The grid's configurations as the thesis names them: ConvLSTM-SA-D, ConvGRU-F, ..."""
    return [
        "-".join([cell] + ([cond] if cond != "none" else []) + [mod])
        for cell in grid["cells"]
        for cond in grid["conditioning"]
        for mod in grid["modalities"]
    ]


def pam_configurations(pam: dict[str, Any]) -> list[str]:
    """The configurations the pam section trains: the grid's, then `pam.extra` (configurations
    beside the grid's cross product, e.g. the thesis' SA-DF without its vision-only DF)."""
    names = pam_config_names(pam["grid"])
    return names + [n for n in pam.get("extra", []) if n not in names]


def _reference_error(config: dict[str, Any]) -> str | None:
    """A key whose value must name a configuration of the grid or one of its horizons, and the
    scenarios' one rule the schema cannot say: at least one of them trains."""
    if not any(d.get("train", False) for d in config["scenarios"].values()):
        return "config key 'scenarios': no scenario has train: true (the PAMs train on those)"
    evaluate, pam = config["evaluate"], config["pam"]
    names = pam_configurations(pam)
    wanted = evaluate.get("saliency_config")
    if wanted is not None and wanted not in names:
        near = difflib.get_close_matches(wanted, names, n=1)
        hint = f" (did you mean '{near[0]}'?)" if near else ""
        return (
            f"config key 'evaluate.saliency_config': '{wanted}' is not a configuration of "
            f"pam.grid / pam.extra ({', '.join(names)}){hint}"
        )
    strides = pam.get("strides")
    if strides is not None and len(strides) != len(pam["channels"]):
        return (
            f"config key 'pam.strides': {len(strides)} entries, pam.channels has "
            f"{len(pam['channels'])} layers (one stride each)"
        )
    horizon = evaluate.get("saliency_horizon")
    if horizon is not None and horizon > pam["horizons"]:
        return (
            f"config key 'evaluate.saliency_horizon': {horizon} is beyond pam.horizons "
            f"({pam['horizons']})"
        )
    return None


def load_config(configfiles: list[str], root: Path | None = None) -> dict[str, Any] | None:
    """config.yaml of `root` (default: the current folder) overlaid with `configfiles`, merged
    recursively as Snakemake merges --configfile; None when there is no config.yaml.

    In Snakemake's key order too: it starts from the overlays, merges config.yaml into them and
    the overlays again on top, so a mapping's keys named by an overlay come first (the order of
    `scenarios:` picks the primary training scenario, dpm/scenarios.py)."""
    root = Path.cwd() if root is None else Path(root)
    base = root / "config.yaml"
    if not base.is_file():
        return None
    overlays: dict[str, Any] = {}
    for extra in configfiles:
        path = Path(extra) if Path(extra).is_absolute() else root / extra
        if not path.is_file():
            raise InputError(f"{extra}: config file not found")
        merge(overlays, _read_yaml(path))
    config = copy.deepcopy(overlays)
    merge(config, _read_yaml(base))
    merge(config, overlays)
    return config


def defaults() -> dict[str, Any]:
    """The project's own config.yaml (the quick profile), wherever dpm runs from."""
    config = load_config([], root=PROJECT_ROOT)
    if config is None:
        raise InputError(f"{PROJECT_ROOT / 'config.yaml'}: not found")
    return config


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise InputError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping of config sections")
    return data


def merge(into: dict[str, Any], new: dict[str, Any]) -> None:
    """Overlay `new` onto `into` in place, mapping by mapping."""
    for key, value in new.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            merge(into[key], value)
        else:
            into[key] = value


def parse_params(text: str, stage: str) -> dict[str, Any]:
    """Parse `dpm <stage> --params` JSON, validated against its schema section, and return only
    the keys the stage reads (dpm/stages.py): a whole section is accepted, the sidecar records
    what mattered, and code that reads an undeclared key fails at once (KeyError)."""
    from dpm.stages import STAGES

    spec = STAGES[stage]
    section = spec.section or stage
    try:
        params = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"--params: not valid JSON for section '{section}' ({exc})") from None
    if not isinstance(params, dict):
        raise InputError(f"--params: expected a JSON object for section '{section}'")
    scenarios = {k: params.pop(k) for k in ("scenario", "scenarios") if k in params}
    borrowed = {k: params.pop(k) for k in spec.borrows if k in params}
    sub = dict(schema()["properties"][section])
    if spec.reads != ("*",):
        required = set(spec.reads) - set(spec.optional)
        sub["required"] = [k for k in sub.get("required", []) if k in required]
    msg = _first_error(params, sub, section) or _scenarios_error(scenarios)
    for dotted in borrowed:  # other sections' keys, each checked by its own schema
        other, key = dotted.split(".")
        if msg is None:
            key_schema = schema()["properties"][other]["properties"][key]
            msg = _first_error(borrowed[dotted], key_schema, dotted)
    if msg:
        raise InputError(msg)
    if spec.scenarios and not scenarios:
        key = "scenario" if spec.scenarios == "one" else "scenarios"
        raise InputError(f"--params: {stage} needs '{key}' (the config's scenario definitions)")
    if spec.reads != ("*",):
        params = {k: v for k, v in params.items() if k in spec.reads}
    return {**params, **scenarios, **borrowed}


def _scenarios_error(given: dict[str, Any]) -> str | None:
    """A stage's `scenario` (one definition and its slug) or `scenarios` (names, flags)."""
    definition = schema()["properties"]["scenarios"]["additionalProperties"]
    if "scenario" in given:
        one = dict(given["scenario"])
        slug = one.pop("slug", None)
        if not isinstance(slug, str):
            return "--params: 'scenario' needs its 'slug'"
        return _first_error(one, definition, f"scenarios.{slug}")
    for slug, entry in given.get("scenarios", {}).items():
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
            return f"config key 'scenarios.{slug}.name': missing"
    return None


def stage_of(command: str) -> str:
    """The stage (dpm/stages.py) that `dpm <command>` runs, when it reads a config section."""
    from dpm.stages import by_command

    name, spec = by_command(command)
    if spec.section is None:
        raise InputError(f"--configfile: dpm {command} reads no config section")
    return name


def fill_from_configfile(args: Any, command: str) -> list[str]:
    """`dpm <stage> --configfile FILE...`: set args.params to the stage's section of config.yaml
    overlaid with the files (as Snakemake merges them, and checked as the workflow checks it)
    and args.seed, when not given, to the config's seed. Returns the replacement words for the
    --configfile option (`--params JSON [--seed N]`), so the recorded command stands alone."""
    root = Path.cwd() if (Path.cwd() / "config.yaml").is_file() else PROJECT_ROOT
    config = load_config(list(args.configfile), root=root)
    if config is None:
        raise InputError(f"--configfile: no config.yaml in {Path.cwd()} or {root}")
    validate_config(config)
    from dpm.params import stage_params

    stage = stage_of(command)
    args.params = json.dumps(
        stage_params(config, stage, getattr(args, "scenario", None)), sort_keys=True
    )
    words = ["--params", args.params]
    if getattr(args, "seed", 0) is None:
        args.seed = int(config["seed"])
        words += ["--seed", str(args.seed)]
    return words


def derive_seed(seed: int, *names: str | int) -> int:
    """A stable 31-bit seed for one named use of the global seed (no Python hash randomisation)."""
    text = ":".join([str(seed), *map(str, names)])
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "little") & 0x7FFFFFFF


def deterministic_torch() -> None:
    """Deterministic torch kernels: same config and thread count -> same bytes.

    use_deterministic_algorithms also fills every torch.empty with NaN, a guard against kernels
    that read memory they never wrote; none in dpm does (the fused gates zero what no step
    wrote, tests/test_pam_fused.py), and the fill cost 8 % of a quick-profile PAM training step
    (measured), so it is off.
    """
    import torch

    torch.use_deterministic_algorithms(True)
    torch.utils.deterministic.fill_uninitialized_memory = False  # type: ignore[attr-defined]
