"""The HRI tables' paired difference (dpm/hri/scores.py `HRI.paired`): one config's MCC minus
another's on the same bootstrap draws of interactions, on a small synthetic split."""

from __future__ import annotations

import numpy as np
import pytest

from dpm.errors import InputError
from dpm.hri.scores import HRI
from dpm.scoring import Bootstrap

EPISODES, STEPS, K = 2, 400, 3
BACKS = 20  # interactions an episode: one ends every STEPS / BACKS steps


def split_data() -> dict[str, np.ndarray]:
    dt = 0.2  # dpm.robot.CONTROL_DT: plan_t_back is in seconds
    backs = np.arange(1, BACKS + 1) * (STEPS / BACKS) * dt
    return {"plan_t_back": np.tile(backs, (EPISODES, 1))}


def run(prob_of: str, seed: int) -> dict[str, np.ndarray]:
    """Every step a sample; positives in the 3 steps before each interaction's end."""
    rng = np.random.default_rng(seed)
    episode = np.repeat(np.arange(EPISODES), STEPS)
    t = np.tile(np.arange(STEPS), EPISODES)
    near_end = (t % (STEPS // BACKS)) >= STEPS // BACKS - 3
    label = np.repeat(near_end[:, None], K, axis=1).astype(np.uint8)
    noise = rng.random(label.shape)
    prob = {"good": 0.7 * label + 0.3 * noise, "chance": noise}[prob_of]
    return {"label": label, "prob": prob.astype(np.float32), "episode": episode, "t": t}


def hri() -> HRI:
    h = HRI(data={"test": split_data()}, labels={}, bootstrap=Bootstrap(samples=400))
    h.runs = {("good", "test"): run("good", 1), ("chance", "test"): run("chance", 2),
              ("good2", "test"): run("good", 3)}  # fmt: skip
    h.configs = ["good", "chance", "good2"]
    return h


def test_a_config_against_itself_is_zero_with_a_zero_interval() -> None:
    assert hri().paired("good", "good", "test") == {"diff": 0.0, "lo": 0.0, "hi": 0.0}


def test_the_difference_is_the_rows_difference_and_resolves_a_real_gap() -> None:
    h = hri()
    p = h.paired("good", "chance", "test")
    assert p["diff"] == pytest.approx(h.row("good", "test")["MCC"] - h.row("chance", "test")["MCC"])
    assert 0 < p["lo"] <= p["diff"] <= p["hi"]
    # two draws of the same model: the interval straddles 0 and is narrower than the gap's
    same = h.paired("good", "good2", "test")
    assert same["lo"] <= 0 <= same["hi"] and same["hi"] - same["lo"] < p["diff"]


def test_runs_on_other_samples_are_refused() -> None:
    h = hri()
    other = run("chance", 2)
    h.runs[("short", "test")] = {k: v[:-1] for k, v in other.items()}
    with pytest.raises(InputError, match="differ in samples"):
        h.paired("good", "short", "test")
