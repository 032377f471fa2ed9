"""The closed loop's plan model on its own states: carried-stream risks against fresh-window
risks, both against MuJoCo's truth; then the closed loop run on fresh windows.

    python -m bench.avoid_stream results-avoid-study --part gap [--episodes 24]
    python -m bench.avoid_stream results-avoid-study --part loop [--tests bar1_cw bar2_cw_cw ...]

The plan model trains on windows of j+1 frames (branches and varied episodes) but the study's
controller runs it as a stream carried through 200 steps of its own closed-loop states.

`gap`: the plan controller exactly as the study's validation run at its chosen tau (the
carried stream decides; the same episodes, `dpm.avoid.study.episode_seed`), and at every step
the same candidates also scored on a fresh window (dpm.pam.windowed.WindowedPAM, fed the same
frames, states and commits) and rolled out in MuJoCo for h + 1 steps (the oracle's truth: does
the candidate touch a bar?). Over the steps where the controller chooses (t >= j, no plan
running): each stream's AUC of the candidates' risks against that truth; for the task
candidate, contacts missed (truth 1, risk <= tau) and false alarms (truth 0, risk > tau); at
the escapable steps (the task touches, some candidate does not) what the first-safe rule on
each stream's risks would take.

`loop`: the study's plan validation and test runs (on `--tests`, default avoid.scenario) again
with `avoid.stream: window`, tau chosen again on the study's validation runs
(bench.replay.retest), under
`{results}/avoid/stream/window/`.

Results: bench/results/avoid_stream_{part}.json and stdout.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from bench.replay import argv_of, plan_rows, retest
from bench.run import machine
from dpm.avoid.controllers import Learned, choose, load_stream
from dpm.avoid.episode import Decision, Observation, World, run
from dpm.avoid.plans import Plan
from dpm.avoid.study import episode_seed
from dpm.metrics import auc

OUT = Path(__file__).parent / "results"


class Shadow:
    """The plan controller, with every decision's candidates also scored on a fresh window and
    rolled out in MuJoCo (recorded in `rows`, not acted on)."""

    needs_frames = True

    def __init__(self, inner: Learned, fresh: Any, horizon: int) -> None:
        self.inner, self.fresh, self.horizon = inner, fresh, horizon
        self.rows: list[dict[str, Any]] = []

    def reset(self, episode: int, world: World) -> None:
        self.inner.reset(episode, world)
        self.fresh.reset()
        self.world, self.episode = world, episode

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        decision = self.inner.decide(obs, options, running)
        index = next(i for i, p in enumerate(options) if p is decision.plan)
        plans = np.stack([p.actions(self.inner.m) for p in options])
        prob = self.fresh.candidates(obs.state, plans, obs.depth, obs.frame)
        self.fresh.commit(index)
        if obs.t >= self.inner.window and not running:
            truth = self.world.rollout_contacts([p.actions(self.horizon + 1) for p in options])
            self.rows.append(
                {
                    "carried": np.asarray(decision.risk, float),
                    "window": prob[:, : self.horizon].max(axis=1).astype(float),
                    "truth": np.asarray(truth, bool),
                    "options": options,
                }
            )
        return decision

    def after(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None:
        self.inner.after(state, action, next_state)


def gap(rows: list[dict[str, Any]], tau: float) -> dict[str, Any]:
    """Each stream's risks against the truth (module docstring)."""
    truth = np.concatenate([r["truth"] for r in rows])
    task = np.array([r["truth"][0] for r in rows])
    escapable = np.array([r["truth"][0] and not r["truth"].all() for r in rows])
    out: dict[str, Any] = {
        "decisions": len(rows),
        "candidates_scored": int(len(truth)),
        "task_touches": int(task.sum()),
        "escapable": int(escapable.sum()),
    }
    at = rows_at(rows, escapable)
    for stream in ("carried", "window"):
        risk = np.concatenate([r[stream] for r in rows])
        task_risk = np.array([r[stream][0] for r in rows])
        taken = [choose(r["options"], r[stream], tau) for r in rows]
        at_escapable = [(i, r) for i, r, e in zip(taken, rows, escapable, strict=True) if e]
        out[stream] = {
            "AUC_candidates": auc(truth, risk),
            "AUC_task": auc(task, task_risk),
            "task_missed": int((task & (task_risk <= tau)).sum()),
            "task_false_alarms": int((~task & (task_risk > tau)).sum()),
            "escapable_taken_safe": sum(1 for i, r in at_escapable if i > 0 and not r["truth"][i]),
            "escapable_taken_unsafe": sum(1 for i, r in at_escapable if i > 0 and r["truth"][i]),
            "escapable_stayed": sum(1 for i, _ in at_escapable if i == 0),
            "escapable_task_flagged": sum(1 for r in at if r[stream][0] > tau),
            "escapable_safe_below_tau": sum(
                1 for r in at if (r[stream][~r["truth"]] <= tau).any()
            ),
            "escapable_ranked": ranked(at, stream),
        }
    return out


def rows_at(rows: list[dict[str, Any]], mask: np.ndarray) -> list[dict[str, Any]]:
    return [r for r, m in zip(rows, mask, strict=True) if m]


def ranked(rows: list[dict[str, Any]], stream: str) -> float:
    """Within each step, the share of (safe, touching) candidate pairs the risks order right
    (the safe one lower; ties half): whether the model tells the escapes apart."""
    right, pairs = 0.0, 0
    for r in rows:
        safe, touch = r[stream][~r["truth"]], r[stream][r["truth"]]
        diff = touch[:, None] - safe[None, :]
        right += float((diff > 0).sum() + 0.5 * (diff == 0).sum())
        pairs += diff.size
    return right / pairs if pairs else float("nan")


def measure_gap(res: Path, episodes: int, scenario: str) -> dict[str, Any]:
    import torch

    torch.set_num_threads(1)
    val = res / f"avoid/runs/plan/{scenario}/val.npz"
    argv = argv_of(val)
    params = json.loads(argv[argv.index("--params") + 1])
    seed, model = int(argv[argv.index("--seed") + 1]), argv[argv.index("--model") + 1]
    tau = float(json.loads((res / "avoid/choice.json").read_text())["plan"])
    carried = load_stream(model, "plan", True, "carried")
    fresh = load_stream(model, "plan", True, "window")
    horizon = int(params["horizon"])
    shadow = Shadow(Learned("plan", carried, tau, horizon, None), fresh, horizon)
    definition = params["scenario"]
    speeds = [b.get("speed", params["simulate.bar_speed"]) for b in definition["bars"]]
    length = max(carried.plan_steps, horizon + 1)
    world = World(definition, carried.header["config"]["resolution"])
    study = np.load(val)
    at = int(np.flatnonzero(np.isclose(study["setting"], tau))[0])
    same = True  # the shadowed controller meets the contacts of the study's run at tau
    try:
        for e in range(episodes):
            s = episode_seed(seed, params, scenario, "val", e)
            ep, _ = run(world, shadow, e, params["steps"], speeds, s, params["candidates"], length)
            same &= bool(np.array_equal(ep["contact"], study["contact"][at, e]))
    finally:
        world.close()
    return {"tau": tau, "episodes": episodes, "reproduces_study": same, **gap(shadow.rows, tau)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", help="a finished closed-loop study's results folder")
    parser.add_argument("--episodes", type=int, default=24, help="validation episodes (gap)")
    parser.add_argument("--scenario", default="bar1_cw")
    parser.add_argument("--part", choices=["gap", "loop"], required=True)
    parser.add_argument("--tests", nargs="*", default=None, help="test scenarios (loop)")
    args = parser.parse_args()
    res = Path(args.results)
    command = f"python -m bench.avoid_stream {args.results} --part {args.part}"
    if args.part == "gap":
        command += f" --episodes {args.episodes}"
    result: dict[str, Any] = {"machine": machine(), "command": command}
    if args.part == "gap":
        result["gap"] = measure_gap(res, args.episodes, args.scenario)
    else:
        base = res / "avoid" / "stream" / "window"
        tests = args.tests or [args.scenario]
        command += " --tests " + " ".join(tests) if args.tests else ""
        table = retest(res, base, args.scenario, params={"stream": "window"}, tests=tests)
        result["command"] = command
        carried = plan_rows(res / "tables/avoid.csv")
        result["plan"] = {s: {"window": row, "carried": carried[s]}
                          for s, row in plan_rows(table).items()}  # fmt: skip
    print(json.dumps(result, indent=2))
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / f"avoid_stream_{args.part}.json").write_text(json.dumps(result, indent=2) + "\n")


if __name__ == "__main__":
    main()
