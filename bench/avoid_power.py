"""How wide an interval can a closed-loop test of E episodes give? (Power before claims:
docs/architecture.md, Ceilings and floors.)

    python -m bench.avoid_power [--episodes 8 16 24 40 48] [--shares 0.6 0.9] [--pool 48]

The uncontrolled arm's contacts (onsets) of `--pool` validation-namespace episodes of each
scenario (derive_seed(seed, "avoid", scenario, "val", e): the development episodes, never a
study's sealed test ones) are the population. A controller that avoids each contact with
probability p (binomial thinning, episode by episode) is scored as dpm avoid-report scores it:
avoided = 1 - its contacts / none's contacts, pooled, and its 95 % interval from the paired
episode bootstrap (whole episodes resampled, the same draws for both). Reported per test size:
the median contacts and the median half-width of the interval over `--repeats` test draws
(episodes drawn with replacement from the pool). Results: stdout, bench/results/avoid_power.json.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from dpm.avoid.controllers import Task
from dpm.avoid.episode import World, run
from dpm.config import derive_seed, load_config
from dpm.metrics import resample_weights


def pool(scenario: str, n: int, seed: int, config: dict) -> np.ndarray:
    """The uncontrolled arm's contact onsets of n validation-namespace episodes."""
    definition = config["scenarios"][scenario]
    speeds = [b.get("speed", config["simulate"]["bar_speed"]) for b in definition["bars"]]
    world = World(definition, None)
    out = []
    try:
        for e in range(n):
            s = derive_seed(seed, "avoid", scenario, "val", e)
            ep, _ = run(world, Task(), e, config["avoid"]["steps"], speeds, s, {}, 1)
            c = ep["contact"]
            out.append(int((c & ~np.r_[False, c[:-1]]).sum()))
    finally:
        world.close()
    return np.asarray(out)


def half_width(
    contacts: np.ndarray, share: float, episodes: int, repeats: int, samples: int, seed: int
) -> tuple[float, float]:
    """Median contacts and median 95 % half-width of the avoided share at this test size."""
    rng = np.random.default_rng(seed)
    widths, totals = [], []
    for r in range(repeats):
        base = rng.choice(contacts, episodes, replace=True).astype(float)
        ctrl = rng.binomial(base.astype(int), 1.0 - share).astype(float)
        w = resample_weights(episodes, samples, derive_seed(seed, "power", episodes, r))
        avoided = 1.0 - (w @ ctrl) / np.where(w @ base > 0, w @ base, np.nan)
        lo, hi = np.nanquantile(avoided, [0.025, 0.975])
        widths.append((hi - lo) / 2)
        totals.append(base.sum())
    return float(np.median(totals)), float(np.median(widths))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--scenarios", nargs="+", default=["bar1_cw", "bar2_cw_ccw"])
    p.add_argument("--episodes", nargs="+", type=int, default=[8, 16, 24, 40, 48])
    p.add_argument("--shares", nargs="+", type=float, default=[0.6, 0.9])
    p.add_argument("--pool", type=int, default=48)
    p.add_argument("--repeats", type=int, default=200)
    p.add_argument("--samples", type=int, default=1000)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    config = load_config(["config.yaml"])
    out: dict = {}
    for scenario in args.scenarios:
        contacts = pool(scenario, args.pool, args.seed, config)
        out[scenario] = {"pool_contacts_per_episode": float(contacts.mean()), "rows": []}
        print(f"{scenario}: {contacts.mean():.2f} contacts an episode ({args.pool} episodes)")
        for e in args.episodes:
            for share in args.shares:
                total, hw = half_width(contacts, share, e, args.repeats, args.samples, args.seed)
                out[scenario]["rows"].append(
                    {"episodes": e, "share": share, "contacts": total, "half_width": hw}
                )
                print(f"  {e:3d} episodes, {total:5.0f} contacts, p {share:.2f}: +-{100 * hw:.1f}")
    path = Path(__file__).parent / "results" / "avoid_power.json"
    path.write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
