"""Why a learned controller's contacts happened: each contact onset of a closed-loop run, by
what the controller did in the h steps before it.

    python -m bench.avoid_misses results-avoid-study/avoid/runs/plan/bar1_cw/test.npz \
        --choice results-avoid-study/avoid/choice.json [--horizon 6]

Per onset (a contact step after a contact-free one, from step 2 on: one at step 0-1 no
controller could avoid), over steps c - h .. c - 1:
- missed: the task's risk stayed below tau and no escape was taken (the risk did not see it);
- escaped, still hit: an escape was taken and the contact came anyway (the escape's risk was
  wrong, or it was too late);
- flagged, stayed: the task's risk reached tau but the controller stayed on the task (every
  candidate's risk above tau: none was judged safe).
The run's `risk` [T, C] (the catalogue: the task, then the offers) and `chosen` are what the
controller saw and did (dpm/avoid/episode.py). Results on stdout (JSON).
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from dpm.io import load_json


def classify(run: dict[str, np.ndarray], tau: float, horizon: int) -> dict[str, int]:
    risk, contact, chosen = run["risk"][0], run["contact"][0], run["chosen"][0]
    out = {"onsets": 0, "missed": 0, "escaped_still_hit": 0, "flagged_stayed": 0}
    for e in range(contact.shape[0]):
        onsets = np.flatnonzero(contact[e] & ~np.r_[False, contact[e][:-1]])
        for c in onsets[onsets >= 2]:
            before = slice(max(0, c - horizon), c)
            out["onsets"] += 1
            if (chosen[e, before] > 0).any():
                out["escaped_still_hit"] += 1
            elif np.nanmax(risk[e, before, 0], initial=0.0) >= tau:
                out["flagged_stayed"] += 1
            else:
                out["missed"] += 1
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a closed-loop run .npz (avoid/runs/{controller}/...)")
    parser.add_argument("--choice", required=True, help="avoid/choice.json (the chosen tau)")
    parser.add_argument("--horizon", type=int, default=6, help="steps before an onset (h)")
    args = parser.parse_args()
    run = dict(np.load(args.run))
    controller = str(run["controller"])
    tau = float(load_json(args.choice)[controller])
    result = {"run": args.run, "controller": controller, "tau": tau, "horizon": args.horizon}
    print(json.dumps({**result, **classify(run, tau, args.horizon)}, indent=2))


if __name__ == "__main__":
    main()
