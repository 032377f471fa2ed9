"""The closed loop's settings and episodes, without the simulator (dpm/workflow.py plans
with these): which key a controller's validation run sweeps, the scenarios its PAMs train on,
whether a DAgger-style round continues from the last one's weights, the bars' seed of an
episode, the test episodes of a scenario, and a study overlay's minimum (avoid.study)."""

from __future__ import annotations

from typing import Any

from dpm.config import derive_seed, schema, section_defaults
from dpm.errors import InputError

LEARNED_ROLES = ("vision", "sa", "plan")


def swept(controller: str, params: dict[str, Any]) -> str | None:
    """The key of avoid whose values `controller`'s validation run sweeps (None: no setting)."""
    cost_aware = rule_of(params) == "cost_aware"
    if controller == "random":
        return "random_rates"
    if controller == "ssm":
        return "ssm_distances"
    if controller == "oracle":
        return "lambdas" if cost_aware else None
    if controller in LEARNED_ROLES:
        return "lambdas" if cost_aware and controller != "vision" else "taus"
    return None


def rule_of(params: dict[str, Any]) -> str:
    """avoid.rule, its default from the schema."""
    return params.get("rule", section_defaults("avoid")["rule"])


def stream_of(params: dict[str, Any]) -> str:
    """avoid.stream (how a learned controller's PAM reads the episode), its default from the
    schema."""
    return params.get("stream", section_defaults("avoid")["stream"])


def warm_start_of(params: dict[str, Any]) -> bool:
    """avoid.dagger.warm_start (a round's plan model continues from the last round's), its
    default from the schema."""
    props = schema()["properties"]["avoid"]["properties"]["dagger"]["properties"]
    return bool(params.get("dagger", {}).get("warm_start", props["warm_start"]["default"]))


def train_of(params: dict[str, Any]) -> list[str]:
    """The scenarios whose varied episodes and branches train the closed loop's PAMs
    (avoid.train_scenarios; absent: avoid.scenario alone)."""
    return list(params.get("train_scenarios", [params["scenario"]]))


def episode_seed(seed: int, params: dict[str, Any], scenario: str, split: str, e: int) -> int:
    """The bars' seed of episode e (module docstring: a study's test seeds are its own)."""
    if split == "test" and "test_seed" in params:
        return derive_seed(seed, "avoid", "study", int(params["test_seed"]), scenario, e)
    return derive_seed(seed, "avoid", scenario, split, e)


def test_episodes(episodes: dict[str, Any], scenario: str) -> int:
    """The test episodes of `scenario`: avoid.episodes.test_of[scenario], else .test."""
    return int(episodes.get("test_of", {}).get(scenario, episodes["test"]))


def check_study(avoid: dict[str, Any]) -> None:
    """A study overlay (avoid.study: the episodes its claims need) refuses a config whose
    closed-loop episodes fall below them, naming the key."""
    study = avoid.get("study")
    if not study:
        return
    episodes = avoid["episodes"]
    if episodes["val"] < study["val"]:
        raise InputError(
            f"config key 'avoid.episodes.val': {episodes['val']} validation episodes, below the"
            f" study's minimum {study['val']} (avoid.study.val)"
        )
    for scenario in avoid["test_scenarios"]:
        need = int(study.get("test_of", {}).get(scenario, study["test"]))
        have = test_episodes(episodes, scenario)
        if have < need:
            key = "test_of." + scenario if scenario in episodes.get("test_of", {}) else "test"
            raise InputError(
                f"config key 'avoid.episodes.{key}': {have} test episodes of {scenario}, below"
                f" the study's minimum {need} (avoid.study)"
            )
    if "test_seed" not in avoid:
        raise InputError(
            "config key 'avoid.test_seed': a study's test episodes need their own seed"
        )
