"""The bar scenarios of the config's `scenarios:` section (§4.1.4; docs/scenarios.md).

A scenario is a slug (used in paths) mapped to its definition: the name the tables print,
whether it trains, optional episode counts, and its bars (pivot, height, length, direction and
an optional speed process). Stages receive what they read of it in their --params: `simulate`
the one scenario's definition (`scenario`), the report and table stages the names and training
flags of all of them (`scenarios`, see `catalogue`), so editing one scenario reruns its
simulation onward and nothing else.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dpm.errors import InputError

Scenarios = Mapping[str, Mapping[str, Any]]


def catalogue(scenarios: Scenarios) -> dict[str, dict[str, Any]]:
    """slug -> {name, train}: what stages that print or select scenarios read (not the bars).
    The primary training scenario carries `primary: true`: --params JSON sorts the slugs, so
    "the first training scenario" would otherwise become bar1_ccw when it trains beside
    bar1_cw. Only the primary is marked, so editing another scenario changes nothing here."""
    first = primary(scenarios)
    return {
        s: {"name": d["name"], "train": bool(d.get("train", False))}
        | ({"primary": True} if s == first else {})
        for s, d in scenarios.items()
    }


def names(scenarios: Scenarios) -> dict[str, str]:
    """slug -> the name the tables print, in the mapping's order."""
    return {s: d["name"] for s, d in scenarios.items()}


def training(scenarios: Scenarios) -> list[str]:
    """The scenarios the PAMs train on (`train: true`): the primary one first, then the others
    in the mapping's order."""
    out = [s for s, d in scenarios.items() if d.get("train", False)]
    if not out:
        raise InputError("config key 'scenarios': no scenario has train: true")
    marked = [s for s in out if scenarios[s].get("primary", False)]
    return marked[:1] + [s for s in out if s not in marked[:1]]


def primary(scenarios: Scenarios) -> str:
    """The primary training scenario: a catalogue's marked one, else the first training
    scenario of the merged config (Snakemake's order: an overlay's scenarios first). Its test
    split is Tables 4.1-4.3's test set, its val split selects configurations and thresholds."""
    return training(scenarios)[0]


def splits(scenarios: Scenarios, scenario: str) -> list[str]:
    """train/val/test for a training scenario, test only for a generalization scenario."""
    if scenario not in scenarios:
        raise InputError(f"unknown scenario '{scenario}' (one of {', '.join(scenarios)})")
    return ["train", "val", "test"] if scenarios[scenario].get("train", False) else ["test"]


def episodes(definition: Mapping[str, Any], defaults: Mapping[str, int], split: str) -> int:
    """Episodes of one split: the scenario's own count, else simulate.episodes."""
    return int(definition.get("episodes", {}).get(split, defaults[split]))


def bar_directions(definition: Mapping[str, Any]) -> list[int]:
    """+1 clockwise, -1 anti-clockwise (seen from above), nearest bar first."""
    return [1 if bar["direction"] == "cw" else -1 for bar in definition["bars"]]
