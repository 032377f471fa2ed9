"""The config: schema validation with one-line errors, stage params from the CLI, seeds.

Snakemake validates the whole config against workflow/schemas/config.schema.yaml at parse time;
each `dpm <stage>` validates its own section again, so a stage run by hand refuses bad input too.
"""

from __future__ import annotations

import functools
import hashlib
import json
from pathlib import Path
from typing import Any

import yaml

from dpm.errors import InputError

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "workflow" / "schemas" / "config.schema.yaml"


@functools.cache
def schema() -> dict[str, Any]:
    return yaml.safe_load(SCHEMA_PATH.read_text())


def _first_error(instance: Any, sub_schema: dict[str, Any], prefix: str) -> str | None:
    import jsonschema

    validator = jsonschema.Draft202012Validator(sub_schema)
    errors = sorted(validator.iter_errors(instance), key=lambda e: list(e.absolute_path))
    if not errors:
        return None
    err = errors[0]
    key = ".".join(filter(None, [prefix, *map(str, err.absolute_path)]))
    if err.validator == "additionalProperties":
        # jsonschema phrases this as "Additional properties are not allowed ('x' was unexpected)"
        extra = sorted(set(err.instance) - set(err.schema.get("properties", {})))
        key = ".".join(filter(None, [key, extra[0] if extra else ""]))
        return f"config key '{key}': unknown key"
    if err.validator == "required":
        missing = err.message.split("'")[1] if "'" in err.message else err.message
        key = ".".join(filter(None, [key, missing]))
        return f"config key '{key}': missing"
    return f"config key '{key or '<root>'}': {err.message}"


def validate_config(config: dict[str, Any]) -> None:
    """Raise InputError naming the first offending key of the whole config."""
    msg = _first_error(config, schema(), "")
    if msg:
        raise InputError(msg)


def parse_params(text: str, section: str) -> dict[str, Any]:
    """Parse a stage's `--params` JSON and validate it against its schema section."""
    try:
        params = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"--params: not valid JSON for section '{section}' ({exc})") from None
    sub = schema()["properties"][section]
    msg = _first_error(params, sub, section)
    if msg:
        raise InputError(msg)
    return params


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
