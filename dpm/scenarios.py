"""Scenario slugs (used in paths) and the thesis' names (used in tables), §4.1.4."""

SCENARIOS: dict[str, str] = {
    "bar1_cw": "1-Bar Clockwise",
    "bar1_ccw": "1-Bar Anti-Clockwise",
    "bar2_cw_cw": "2-Bars Clockwise, Clockwise",
    "bar2_cw_ccw": "2-Bars Clockwise, Anti-Clockwise",
    "bar2_ccw_cw": "2-Bars Anti-Clockwise, Clockwise",
    "bar2_ccw_ccw": "2-Bars Anti-Clockwise, Anti-Clockwise",
}

# The training scenario has train/val/test; the generalization scenarios only test.
TRAIN_SCENARIO = "bar1_cw"


def splits(scenario: str) -> list[str]:
    return ["train", "val", "test"] if scenario == TRAIN_SCENARIO else ["test"]


def bar_directions(scenario: str) -> list[int]:
    """+1 clockwise, -1 anti-clockwise (seen from above), nearest bar first."""
    return [1 if part == "cw" else -1 for part in scenario.split("_")[1:]]
