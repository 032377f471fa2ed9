"""The closed loop's controllers, compared on the same episodes (thesis ch. 5, future work).

- none:     the task, whatever happens (the arm of chapters 3-4);
- reactive: after the DDM detects a perturbation (Eq. 3.2-3.4 on s_t, a_t, s_t+1, online), one
            fixed maneuver: the post-contact strategy of the thesis' related work;
- random:   the candidate maneuvers at random task steps, at a rate (matched to the learned
            controller's task cost on validation episodes);
- ssm:      speed and separation monitoring (dpm/avoid/ssm.py): stop or slow the task while a
            bar's sweep at its speed now comes within d of the arm;
- vision:   a vision-only PAM (no states or actions): one fixed maneuver when its risk fires;
- sa:       the thesis' PAM (states and the next action): every step, every candidate's next
            action through the streaming model at once;
- plan:     the plan-conditioned PAM (`pam.plan_steps` m): every candidate's next m actions;
- oracle:   MuJoCo rollouts of every candidate from a copy of the state (the perfect predictor:
            this controller family's ceiling).

Learned and oracle controllers choose by one rule (avoid.rule). First-safe (the default): the
cheapest candidate, by its task cost computed ahead (Plan.cost: the task costs nothing on its
loop, a catch-up less, hold < reverse < retract), whose risk (the largest p over the first h
horizons) is at most tau; where none is, carry on (no maneuver is predicted to escape: in
contact, or too late, one costs the task and saves nothing). With the oracle's 0/1 risks this
is "the cheapest safe candidate". Cost-aware: the candidate minimising lambda x risk + cost /
steps (lambda swept on validation instead of tau). A maneuver taken runs its own part (a hold,
wait, scale or reverse its duration, a retract or lift its way up: Plan.commit) before the next
choice, so a retract is not turned back after one step; then the task resumes as soon as
carrying on is safe again (the task plan's leg back). Every step the streaming model still
takes the frame and the executed plan. Before the window is full (t < j) they carry on. The
oracle's risks are exact, so it chooses every step (its maneuvers are not committed).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from dpm.avoid.episode import Decision, Observation, World
from dpm.avoid.plans import Plan, Progress, plan
from dpm.config import derive_seed
from dpm.errors import InputError

CONTROLLERS: tuple[str, ...] = (
    "none",
    "reactive",
    "random",
    "ssm",
    "vision",
    "sa",
    "plan",
    "oracle",
)
LEARNED: dict[str, str] = {"vision": "none", "sa": "SA", "plan": "SA"}  # role -> conditioning


def check_tau(tau: float) -> float:
    if not 0.0 <= tau <= 1.0:
        raise InputError(f"--tau / config key 'avoid.taus': {tau} is outside [0, 1]")
    return float(tau)


def check_lambda(lam: float) -> float:
    if not (np.isfinite(lam) and 0.0 <= lam <= 1.0):
        raise InputError(f"config key 'avoid.lambdas': {lam} is outside [0, 1]")
    return float(lam)


def by_cost(options: list[Plan]) -> list[int]:
    """The options' indices, the cheapest first (Plan.cost; ties: the offered order)."""
    return sorted(range(len(options)), key=lambda i: (options[i].cost, i))


def choose(options: list[Plan], risk: np.ndarray, tau: float) -> int:
    """The first-safe rule of the learned and oracle controllers: the cheapest option (task cost
    computed ahead, Plan.cost; the task costs nothing on its loop, a catch-up less) whose risk
    is at most tau; where none is, the task, options[0] (no maneuver is predicted to escape:
    one would cost the task and not the contact)."""
    for i in by_cost(options[: len(risk)]):
        if risk[i] <= tau:
            return i
    return 0


def choose_cost(options: list[Plan], risk: np.ndarray, lam: float, steps: int) -> int:
    """The cost-aware rule: the option minimising lam x risk + cost / steps (the task cost as a
    share of the episode; lam: the share of the episode a contact is worth); ties: the
    cheaper, then the offered order."""
    scored = [(lam * float(risk[i]) + options[i].cost / steps, i) for i in by_cost(options)]
    return min(scored, key=lambda x: x[0])[1] if scored else 0


class Rule:
    """A controller's decision rule: first-safe at tau, or cost-aware at lambda (avoid.rule)."""

    def __init__(self, rule: str, setting: float, steps: int) -> None:
        if rule not in RULES:
            raise InputError(f"config key 'avoid.rule': '{rule}' is not one of {', '.join(RULES)}")
        self.rule, self.steps = rule, steps
        self.setting = check_tau(setting) if rule == "first_safe" else check_lambda(setting)

    def __call__(self, options: list[Plan], risk: np.ndarray) -> int:
        if self.rule == "first_safe":
            return choose(options, risk, self.setting)
        return choose_cost(options, risk, self.setting, self.steps)


RULES = ("first_safe", "cost_aware")


class Task:
    """`none`: the task, every step."""

    needs_frames = False

    def reset(self, episode: int, world: World) -> None:
        pass

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        return Decision(options[0])

    def after(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None:
        pass


class Fixed(Task):
    """Base of the controllers that run one whole maneuver when something fires."""

    def __init__(self, fixed: Mapping[str, Any], length: int) -> None:
        self.kind, self.duration, self.length = fixed["kind"], int(fixed["duration"]), length

    def maneuver(self, at: Progress, options: list[Plan]) -> Decision:
        """The fixed maneuver from `at` (the task where it is not offered there)."""
        chosen = plan(self.kind, self.duration, at, self.length)
        return Decision(chosen, keep=True) if chosen is not None else Decision(options[0])


class Reactive(Fixed):
    """The fixed maneuver as soon as the DDM labels the last step a perturbation."""

    def __init__(self, fixed: Mapping[str, Any], length: int, ddm: Any, seed: int) -> None:
        super().__init__(fixed, length)
        self.ddm, self.seed = ddm, seed  # ddm: (model, norm, threshold, mc_passes, score fn)
        self.fired = False

    def reset(self, episode: int, world: World) -> None:
        self.episode, self.step_no, self.fired = episode, 0, False

    def after(self, state: np.ndarray, action: np.ndarray, next_state: np.ndarray) -> None:
        from dpm.label.score import prediction_error  # the DDM's Eq. 3.2-3.3, as `dpm label`

        model, norm, threshold, passes, score = self.ddm
        seed = derive_seed(self.seed, "reactive", self.episode, self.step_no)
        delta, var, _ = prediction_error(
            model, norm, state[None], action[None], next_state[None], passes, seed
        )
        self.fired = bool(score(delta, var)[0] > threshold)
        self.step_no += 1

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        if self.fired and not running:
            return self.maneuver(obs.progress, options)
        return Decision(options[0])


class Random(Task):
    """A candidate maneuver (uniform over the kinds offered) on a task step with probability
    `rate`, run to its end."""

    def __init__(self, rate: float, seed: int) -> None:
        if not 0.0 <= rate <= 1.0:
            raise InputError(f"random controller: rate {rate} is outside [0, 1]")
        self.rate, self.seed = rate, seed

    def reset(self, episode: int, world: World) -> None:
        self.rng = np.random.default_rng(derive_seed(self.seed, "random", episode))

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        if running or self.rng.random() >= self.rate or len(options) < 2:
            return Decision(options[0])
        return Decision(options[1 + int(self.rng.integers(len(options) - 1))], keep=True)


class Oracle(Task):
    """Risk 1 for a candidate whose first h + 1 steps touch a bar in MuJoCo, else 0; chosen by
    `rule` (default: first-safe, where tau plays no part with 0/1 risks).

    First-safe needs only the candidates up to the cheapest safe one: they are rolled out one
    by one in cost order (most steps the task alone), the rest left unscored (NaN), the same
    choice as scoring every candidate (tests/test_avoid.py) at a fraction of the rollouts. The
    cost-aware rule weighs every candidate, so it scores them all (shared prefixes once)."""

    def __init__(self, horizon: int, rule: Rule | None = None) -> None:
        self.horizon, self.rule = horizon, rule

    def reset(self, episode: int, world: World) -> None:
        self.world = world

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        n = self.horizon + 1
        if self.rule is not None and self.rule.rule == "cost_aware":
            touch = self.world.rollout_contacts([p.actions(n) for p in options])
            risk = np.array(touch, float)
            return Decision(options[self.rule(options, risk)], risk=risk)
        risk = np.full(len(options), np.nan)
        for i in by_cost(options):
            risk[i] = float(self.world.rollout_contact(options[i].actions(n)))
            if risk[i] == 0.0:
                return Decision(options[i], risk=risk)
        return Decision(options[0], risk=risk)  # none safe: choose()'s carry on


class Learned(Task):
    """A streaming PAM scores the candidates every step (dpm.pam.inference.StreamingPAM):
    `sa` / `plan` choose by the rule, `vision` runs the fixed maneuver when its risk fires."""

    needs_frames = True

    def __init__(
        self,
        role: str,
        stream: Any,
        tau: float,
        horizon: int,
        fixed: Mapping[str, Any] | None,
        rule: Rule | None = None,
    ) -> None:
        self.role, self.stream, self.horizon, self.rule = role, stream, horizon, rule
        self.tau = check_tau(tau) if rule is None or rule.rule == "first_safe" else 1.0
        self.m = int(stream.plan_steps)
        if role == "vision" and fixed is None:
            raise InputError("--params: the 'vision' controller needs avoid.fixed")
        self.fixed = Fixed(fixed, self.m) if fixed is not None else None
        self.window = int(stream.header["window"])

    def reset(self, episode: int, world: World) -> None:
        self.stream.reset()

    def decide(self, obs: Observation, options: list[Plan], running: bool) -> Decision:
        import torch

        scored = options if self.role != "vision" else options[:1]  # vision: actions unseen
        plans = np.stack([p.actions(self.m) for p in scored])
        with torch.inference_mode():
            prob = self.stream.candidates(obs.state, plans, obs.depth, obs.frame)
        risk = prob[:, : self.horizon].max(axis=1).astype(np.float64)
        warm = obs.t >= self.window
        if self.role == "vision":
            self.stream.commit(0)
            if warm and not running and risk[0] > self.tau and self.fixed is not None:
                fired = self.fixed.maneuver(obs.progress, options)
                return Decision(fired.plan, keep=fired.keep, risk=risk)
            return Decision(options[0], risk=risk)
        pick = self.rule if self.rule is not None else (lambda o, r: choose(o, r, self.tau))
        index = pick(options, risk) if warm and not running else 0
        self.stream.commit(index)
        return Decision(options[index], keep=index > 0 and not running, risk=risk)


def learned(
    role: str,
    stream: Any,
    setting: float,
    horizon: int,
    fixed: Mapping[str, Any] | None,
    rule: str,
    steps: int,
) -> Learned:
    """A learned controller at its setting under avoid.rule: tau (first-safe; vision always)
    or lambda (cost-aware)."""
    by_lambda = rule == "cost_aware" and role != "vision"
    cost_aware = Rule("cost_aware", setting, steps) if by_lambda else None
    tau = setting if cost_aware is None else 1.0
    return Learned(role, stream, tau, horizon, fixed, cost_aware)


STREAMS = ("carried", "window")


def load_stream(
    path: str | None, controller: str, plan_steps_needed: bool, mode: str = "carried"
) -> Any:
    """The learned controller's PAM, checked against its role: a StreamingPAM carrying its
    state through the episode (avoid.stream `carried`) or a WindowedPAM scoring each step on
    a fresh window of j+1 frames (`window`, dpm/pam/windowed.py)."""
    from dpm.pam.inference import StreamingPAM, load_model, run_precision
    from dpm.pam.windowed import WindowedPAM

    if mode not in STREAMS:
        raise InputError(f"config key 'avoid.stream': '{mode}' is not one of {', '.join(STREAMS)}")
    if path is None:
        raise InputError(f"--model: the '{controller}' controller needs a PAM model file")
    model, header = load_model(path)
    want = LEARNED[controller]
    if header["conditioning"] != want:
        raise InputError(
            f"{path}: the '{controller}' controller needs conditioning {want}, "
            f"the model has {header['conditioning']}"
        )
    if plan_steps_needed and model.cfg.plan_steps < 2:
        raise InputError(
            f"{path}: the 'plan' controller needs a plan-conditioned model (pam.plan_steps >= 2); "
            f"{header.get('name', 'this model')} reads the next action only"
        )
    kind = StreamingPAM if mode == "carried" else WindowedPAM
    return kind(model, header, run_precision(header, "cpu", where=path).precision)
