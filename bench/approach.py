"""From which side each scenario's bars strike the arm: the rod's motion at every contact onset.

The generalization study (docs/results.md, "Generalization: side or direction?") asks whether a
model trained on 1-Bar Clockwise fails on a scenario because its bar turns the other way or
because it reaches the arm from the other side. This replays each scenario's test episodes
(the simulate stage's seeds and physics, no camera) and, at the first physics step of every
contact, takes the rod's velocity at the contact point, omega z x (p - pivot), in the arm's
frame: `out` along the arm's vertical plane (the shoulder mount's yaw, the plane the periodic
policy's hand loop is centred on), `left` across it. `pushes_left` is the share of onsets where
the rod moves towards the arm's left (it comes from the arm's right); `post_side` says on which
side of that plane the bar's post stands.

    python -m bench.approach [--configfile configs/generalize.yaml] [--episodes 4]
"""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

import numpy as np

from dpm.config import derive_seed, load_config
from dpm.robot import Arm
from dpm.robot.mjcf import _MOUNT_XYZ, _MOUNT_YAW
from dpm.simulate.episode import run_episode
from dpm.simulate.scene import scenario_arm

MOUNT = np.array(_MOUNT_XYZ[:2])
OUT = np.array([np.cos(_MOUNT_YAW), np.sin(_MOUNT_YAW)])  # along the arm's plane, outwards
LEFT = np.array([-OUT[1], OUT[0]])  # across it, to the arm's left (seen from above)


def mirrored(pivot: list[float]) -> np.ndarray:
    """A post position reflected across the arm's vertical plane (docs/scenarios.md)."""
    d = np.asarray(pivot, float) - MOUNT
    return MOUNT + 2 * (d @ OUT) * OUT - d


def onsets(arm: Arm, pivots: np.ndarray) -> list[tuple[int, np.ndarray, str]]:
    """Record (bar, rod velocity at the contact point, arm link) at every contact onset of the
    episodes `arm.step` runs next (by wrapping it: run_episode's physics stays the same)."""
    m, d = arm.model, arm.data
    bar_of = {arm.body_id(f"bar{i + 1}"): i for i in range(len(pivots))}
    records: list[tuple[int, np.ndarray, str]] = []
    touching = [False]

    def substep(_k: int) -> None:
        now = d.ncon > 0
        if now and not touching[0]:
            con = d.contact[0]
            bodies = [int(m.body_rootid[m.geom_bodyid[g]]) for g in (con.geom1, con.geom2)]
            bar = next(bar_of[b] for b in bodies if b in bar_of)
            link = next(
                m.body(m.geom_bodyid[g]).name
                for g in (con.geom1, con.geom2)
                if int(m.body_rootid[m.geom_bodyid[g]]) not in bar_of
            )
            r = con.pos[:2] - pivots[bar]
            omega = d.qvel[arm._bar_dof[bar]]
            records.append((bar, omega * np.array([-r[1], r[0]]), link))
        touching[0] = now

    step = arm.step
    arm.step = lambda action: step(action, substep=substep)  # type: ignore[method-assign]
    return records


def scenario_rows(
    slug: str, definition: dict[str, Any], config: dict[str, Any], n: int
) -> list[tuple]:
    sim = config["simulate"]
    arm, dirs = scenario_arm(definition)
    pivots = np.array([b["pivot"] for b in definition["bars"]], float)
    speeds = [b.get("speed", sim["bar_speed"]) for b in definition["bars"]]
    records = onsets(arm, pivots)
    for e in range(n):
        seed = derive_seed(config["seed"], "simulate", slug, "test", e)
        run_episode(arm, None, dirs, sim["steps"], speeds, seed)
    rows = []
    for i, bar in enumerate(definition["bars"]):
        mine = [(v, link) for b, v, link in records if b == i]
        if not mine:
            rows.append((slug, i + 1, bar["direction"], _side(pivots[i]), 0, "", "", ""))
            continue
        v = np.array([x[0] for x in mine])
        links = Counter(x[1] for x in mine).most_common(2)
        rows.append(
            (
                slug,
                i + 1,
                bar["direction"],
                _side(pivots[i]),
                len(mine),
                f"{float(np.mean(v @ LEFT > 0)):.2f}",
                f"{float(np.mean(v @ OUT > 0)):.2f}",
                ", ".join(f"{k} {c}" for k, c in links),
            )
        )
    return rows


def _side(pivot: np.ndarray) -> str:
    return "left" if (pivot - MOUNT) @ LEFT > 0 else "right"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--configfile", nargs="*", default=[])
    parser.add_argument("--episodes", type=int, default=4, help="test episodes per scenario")
    args = parser.parse_args()
    config = load_config(args.configfile)
    assert config is not None, "run from the project root (config.yaml)"
    print("| scenario | bar | direction | post side | onsets | pushes_left | pushes_out | links |")
    print("|---|---|---|---|---|---|---|---|")
    for slug, definition in config["scenarios"].items():
        for row in scenario_rows(slug, definition, config, args.episodes):
            print("| " + " | ".join(map(str, row)) + " |")


if __name__ == "__main__":
    main()
