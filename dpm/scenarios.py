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
    """slug -> {name, train, order}: what stages that print or select scenarios read (not the
    bars). `order` is the config's position: --params JSON sorts keys, and the first training
    scenario (`primary`) must stay bar1_cw when bar1_ccw trains too."""
    return {
        s: {"name": d["name"], "train": bool(d.get("train", False)), "order": i}
        for i, (s, d) in enumerate(scenarios.items())
    }


def _in_order(scenarios: Scenarios) -> list[tuple[str, Mapping[str, Any]]]:
    """The config's order: a catalogue's `order`, else the mapping's own (stable sort)."""
    return sorted(scenarios.items(), key=lambda item: item[1].get("order", 0))


def names(scenarios: Scenarios) -> dict[str, str]:
    """slug -> the name the tables print, in the config's order."""
    return {s: d["name"] for s, d in _in_order(scenarios)}


def training(scenarios: Scenarios) -> list[str]:
    """The scenarios the PAMs train on (`train: true`), in the config's order."""
    out = [s for s, d in _in_order(scenarios) if d.get("train", False)]
    if not out:
        raise InputError("config key 'scenarios': no scenario has train: true")
    return out


def primary(scenarios: Scenarios) -> str:
    """The first training scenario: its test split is Tables 4.1-4.3's test set, its val split
    selects configurations and thresholds."""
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
