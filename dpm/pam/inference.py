"""Using a trained PAM: load, predict every sample, saliency maps, streaming updates.

The API the evaluation stage uses (names fixed):
- `load_model(path, implementation=None) -> (model, header)`: the switch as the model was
  trained unless given (model.implementation: DPM_IMPLEMENTATION overrides both).
- `run_precision(header, device_type, where=None) -> Choice`: the precision the model runs in
  here. A stage decides it once and passes it down (numerics, predict, StreamingPAM).
- `predict(model, header, data, batch_size=256, precision=None) -> {prob [N,k] f32, episode
  [N] i32, t [N] i32}` over every valid sample (j <= t <= T-1-k), ordered by (episode, t).
- `saliency(model, header, data, episode, t) -> [j+1, R, R]`: |d p_t+1 / d input frames|.
- `StreamingPAM(model, header, precision=None)`: one new frame + state + action ->
  p_t+1..p_t+k, carrying the recurrent state instead of re-running the window; `candidates` +
  `commit` score several candidate plans from one carried state (a controller choosing).
- `plan_steps(header) -> int`: m, the actions of the plan the model reads per step (1 = the
  thesis' single next action; a plan model's header records it).

Window-mode models (the default) are evaluated on windows of j+1 frames, exactly as trained.
Sequence-mode models are evaluated as they were trained: one pass over each whole episode,
state carried from its first frame (i.e. as `StreamingPAM` runs them).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import torch

from dpm import hardware
from dpm.errors import InputError
from dpm.io import check_shapes, load_safetensors
from dpm.pam.data import Samples, episode_shapes, scale_frames, scale_plan
from dpm.pam.loss import weighted_bce
from dpm.pam.model import (
    ACTION_DIM,
    PAM,
    STATE_DIM,
    PAMConfig,
    device,
    implementation,
    precision,
)

HEADER_KEYS = ("name", "cell", "conditioning", "modality", "window", "horizons", "channels")


def load_model(path: str | Path, implementation_: str | None = None) -> tuple[PAM, dict[str, Any]]:
    """The model and its header; it computes as it was trained unless `implementation_` (fast |
    plain) says otherwise."""
    tensors, header = load_safetensors(path)
    missing = [k for k in (*HEADER_KEYS, "config", "normalisation") if k not in header]
    if missing or header.get("kind") != "pam":
        raise InputError(f"{path}: not a PAM model file (header lacks {missing or ['kind=pam']})")
    chosen = implementation(implementation_ or header.get("implementation", "fast"))
    model = PAM(PAMConfig.from_dict(header["config"]), chosen)
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as exc:
        first = str(exc).splitlines()[1].strip() if "\n" in str(exc) else str(exc)
        raise InputError(
            f"{path}: weights do not match the header's architecture ({first})"
        ) from None
    model.to(device()).eval()
    return model, header


def run_precision(
    header: dict[str, Any], device_type: str = "cpu", where: str | None = None
) -> hardware.Choice:
    """The precision the model of `header` runs in on this machine: as trained, but a bf16
    model runs in fp32 where bf16 is not native (dpm.hardware.for_inference). With `where`
    (the model's file), one line on stderr says so when it is not as trained."""
    chosen = hardware.for_inference(header.get("precision", "fp32"), device_type)
    if where is not None and chosen.precision != header.get("precision", "fp32"):
        print(f"{where}: {chosen.reason}", file=sys.stderr)
    return chosen


def check_data(header: dict[str, Any], data: dict[str, np.ndarray], where: str = "data") -> None:
    """The recording fits the model: the arrays its modality needs (depth [E, T, R, R] metres,
    frame [E, T, R, R] uint8), states [E, T, 28] and actions [E, T, 7], at the resolution it was
    trained at and long enough for its window and horizons. InputError: one line naming what."""
    r = _resolution(header)
    shapes = {
        key: tuple(r if d == "R" and r else d for d in shape)
        for key, shape in episode_shapes(header["modality"]).items()
    }
    name = f"{header.get('name', 'the model')} ({header['modality']})"
    for key in shapes:
        if key not in data:
            raise InputError(f"{where}: no array '{key}', which {name} needs")
        if r and data[key].ndim == 4 and data[key].shape[-2:] != (r, r):
            raise InputError(
                f"{where}: '{key}' is {data[key].shape[-2]}x{data[key].shape[-1]} px; "
                f"{name} was trained on {r}x{r}"
            )
    check_shapes(data, shapes, where)
    steps, need = data["states"].shape[1], header["window"] + header["horizons"] + 1
    if steps < need:
        raise InputError(
            f"{where}: episodes of {steps} steps; {name} needs at least {need} "
            f"(window j+1 = {header['window'] + 1} frames, then {header['horizons']} horizons)"
        )


def _resolution(header: dict[str, Any]) -> int | None:
    """The frames' R the model was trained at (None: a header that does not say)."""
    return header.get("resolution") or header.get("config", {}).get("resolution")


def plan_steps(header: dict[str, Any]) -> int:
    """m, the plan's actions per step (thesis ch. 5); 1 (the thesis) where the header omits it."""
    return PAMConfig.from_dict(header["config"]).plan_steps  # absent from a thesis model's


def _samples(model: PAM, header: dict[str, Any], data: dict[str, np.ndarray]) -> Samples:
    """The recording's samples as `model` reads them (its plan_steps m: its own config)."""
    check_data(header, data)
    j, k, norm = header["window"], header["horizons"], header["normalisation"]
    return Samples(data, None, header["modality"], j, k, norm, model.cfg.plan_steps)


def _device_of(model: PAM) -> torch.device:
    return next(model.parameters()).device


def _batches(samples: Samples, batch_size: int) -> list[np.ndarray]:
    """Sample indices in batches of <= batch_size that never cross an episode: consecutive
    windows of one episode, which PAM.forward_windows runs without gathering their frames."""
    starts = np.flatnonzero(np.diff(samples.episode, prepend=-1) != 0)
    ends = np.append(starts[1:], len(samples))
    return [
        np.arange(i, min(i + batch_size, end))
        for start, end in zip(starts, ends, strict=True)
        for i in range(start, end, batch_size)
    ]


def _window_logits(model: PAM, samples: Samples, batch_size: int, run_as: str) -> np.ndarray:
    out = []
    use_sa = model.cfg.conditioning == "SA"
    dev = _device_of(model)
    with torch.inference_mode(), precision(run_as, dev.type):
        for idx in _batches(samples, batch_size):
            frames, index, sa = samples.window_batch(idx)
            sa_t = torch.from_numpy(sa).to(dev) if use_sa else None
            x, ix = torch.from_numpy(frames).to(dev), torch.from_numpy(index).to(dev)
            out.append(model.forward_windows(x, ix, sa_t).float().cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, samples.horizons), np.float32)


def _sequence_logits(model: PAM, samples: Samples, batch_size: int, run_as: str) -> np.ndarray:
    """One pass per episode (batched over episodes); rows in (episode, t) order."""
    use_sa = model.cfg.conditioning == "SA"
    j, k, steps = samples.window, samples.horizons, samples.steps
    ts = np.arange(steps)
    per = max(1, batch_size // steps)
    out = []
    dev = _device_of(model)
    with torch.inference_mode(), precision(run_as, dev.type):
        for e0 in range(0, samples.episodes, per):
            e = np.arange(e0, min(e0 + per, samples.episodes))[:, None]
            frames = torch.from_numpy(samples._frames(e, ts[None, :])).to(dev)
            sa = torch.from_numpy(samples.sa[e, ts[None, :]]).to(dev) if use_sa else None
            logits = model(frames, sa, all_steps=True).float().cpu().numpy()
            out.append(logits[:, j : steps - k].reshape(-1, k))
    return np.concatenate(out)


def _logits(model: PAM, samples: Samples, batch_size: int, run_as: str, mode: str) -> np.ndarray:
    """Every sample's logits as the model was trained (`mode`: window | sequence), computed in
    `run_as` (fp32 | bf16: the caller's one choice)."""
    if mode == "sequence":
        return _sequence_logits(model, samples, batch_size, run_as)
    return _window_logits(model, samples, batch_size, run_as)


def predict(
    model: PAM,
    header: dict[str, Any],
    data: dict[str, np.ndarray],
    batch_size: int = 256,
    precision: str | None = None,
) -> dict[str, np.ndarray]:
    """`precision`: what the stage chose (run_precision); None: chosen here, from the header."""
    samples = _samples(model, header, data)
    run_as = precision or run_precision(header, _device_of(model).type).precision
    logits = _logits(model, samples, batch_size, run_as, header.get("mode", "window"))
    prob = 1.0 / (1.0 + np.exp(-logits.astype(np.float64)))
    return {"prob": prob.astype(np.float32), "episode": samples.episode, "t": samples.t}


def val_loss(model: PAM, params: dict[str, Any], samples: Samples, batch_size: int = 256) -> float:
    """Eq. 3.8 on a labelled split, computed through the prediction path (model selection), in
    the precision training chose (`params["precision"]`: fp32 | bf16, dpm/pam/train.py)."""
    logits = _logits(model, samples, batch_size, params["precision"], params["mode"])
    assert samples.labels is not None
    ty = samples.t[:, None] + np.arange(1, samples.horizons + 1)[None, :]
    y = torch.from_numpy(samples.labels[samples.episode[:, None], ty].astype(np.float32))
    return float(weighted_bce(torch.from_numpy(logits), y, params["pos_weight"]))


def saliency(
    model: PAM,
    header: dict[str, Any],
    data: dict[str, np.ndarray],
    episode: int,
    t: int,
    horizon: int = 1,
) -> np.ndarray:
    """Gradient magnitude of p_t+h (default h = 1) w.r.t. the window's frames t-j..t
    -> [j+1, R, R] float32.

    fp32, the window of j+1 frames (also for sequence-mode models); for DF the two channels'
    gradients are combined as their Euclidean norm.
    """
    samples = _samples(model, header, data)
    hit = np.flatnonzero((samples.episode == episode) & (samples.t == t))
    if len(hit) == 0:
        raise InputError(f"saliency: no sample (episode {episode}, t {t})")
    frames, sa, _ = samples.batch(hit)
    dev = _device_of(model)
    x = torch.from_numpy(frames).to(dev).requires_grad_(True)
    sa_t = torch.from_numpy(sa).to(dev) if header["conditioning"] == "SA" else None
    with torch.enable_grad():
        if not 1 <= horizon <= header["horizons"]:
            raise InputError(f"saliency: horizon {horizon} outside 1..{header['horizons']}")
        p = torch.sigmoid(model(x, sa_t)[0, horizon - 1])
        (grad,) = torch.autograd.grad(p, x)
    return grad[0].norm(dim=1).cpu().numpy().astype(np.float32)  # [j+1, c, R, R] -> [j+1, R, R]


class StreamingPAM:
    """Online prediction: `step` takes one new frame + s_t + a_t (or a plan), returns
    p_t+1..p_t+k [k].

    The recurrent state is carried between calls, so an update costs one step of each layer.
    Differences from the windowed forward: after `reset()` and exactly j+1 steps, the output
    equals `predict` at that step (the window starts at the reset); later, the carried state has
    seen more than j+1 frames, so it differs from a fresh window unless `reset()` is called.

    A closed-loop controller compares plans: `candidates` scores C candidate plans for this
    step (the frame taken once, the C SA inputs in one batch), `commit(c)` carries on with the
    one the arm carries out. `step` is `candidates` with one plan, then `commit(0)`.

    On the fast path the stream runs its own copy of the model, laid out and cast once for
    batch-1 steps (fast/stream.py): the same values. The copy is taken at construction: build a
    new StreamingPAM after changing the weights.
    """

    def __init__(self, model: PAM, header: dict[str, Any], precision: str | None = None) -> None:
        self.model, self.header = model, header
        self.plan_steps = model.cfg.plan_steps
        # the stage's choice (run_precision); the stream runs on the CPU
        self.precision = precision or run_precision(header).precision
        self.net = model.for_streaming(self.precision)
        self.reset()

    def reset(self) -> None:
        self.state: dict[str, Any] = {}
        # the SA states of uncommitted candidates and their count (candidates -> commit)
        self.pending: tuple[dict[str, Any], int] | None = None
        self.steps = 0

    def _check(self, call: str, state: Any, depth: Any, frame: Any) -> None:
        h, r = self.header, _resolution(self.header)
        name = h.get("name", "the model")
        for key, value, shape in (
            ("state", state, (STATE_DIM,)),
            ("depth", depth, (r, r) if r else np.shape(depth)),
            ("frame", frame, (r, r) if r else np.shape(frame)),
        ):
            if key in ("depth", "frame") and key[0].upper() not in h["modality"]:
                continue
            if value is None:
                raise InputError(f"StreamingPAM.{call}: {name} ({h['modality']}) needs `{key}`")
            if np.shape(value) != shape:
                raise InputError(
                    f"StreamingPAM.{call}: `{key}` has shape {np.shape(value)}, {name} needs "
                    f"{shape}"
                )

    def _plans(self, plans: Any) -> np.ndarray:
        """[C, m', 7] (m' >= 1) -> [C, m, 7]: cut to the model's m, or padded with zero actions
        (holding still, as past an episode's end in training: data.future_actions)."""
        shape = np.shape(plans)
        if len(shape) != 3 or shape[0] < 1 or shape[1] < 1 or shape[2] != ACTION_DIM:
            raise InputError(
                f"StreamingPAM.candidates: `plans` has shape {shape}, needs [C, m, 7] (C, m >= 1)"
            )
        plans = np.asarray(plans, np.float32)[:, : self.plan_steps]
        short = self.plan_steps - plans.shape[1]
        return np.pad(plans, ((0, 0), (0, short), (0, 0))) if short else plans

    def step(
        self,
        state: np.ndarray,
        action: np.ndarray,
        depth: np.ndarray | None = None,
        frame: np.ndarray | None = None,
    ) -> np.ndarray:
        """depth [R, R] metres and/or frame [R, R] uint8 (as the modality needs); action a_t [7]
        or a plan [m', 7] (cut or zero-padded to the model's m) -> [k]."""
        plan = np.asarray(action)
        plan = plan[None] if plan.ndim == 1 else plan
        if plan.ndim != 2 or plan.shape[0] < 1 or plan.shape[1] != ACTION_DIM:
            raise InputError(
                f"StreamingPAM.step: `action` has shape {np.shape(action)}, needs (7,) or a plan "
                "(m, 7)"
            )
        prob = self._candidates("step", state, plan[None], depth, frame)
        self.commit(0)
        return prob[0]

    def candidates(
        self,
        state: np.ndarray,
        plans: np.ndarray,
        depth: np.ndarray | None = None,
        frame: np.ndarray | None = None,
    ) -> np.ndarray:
        """C candidate plans [C, m', 7] for this step -> p_t+1..p_t+k of each [C, k].

        The frame advances the visual state once; the SA encoder runs on the C inputs in one
        batch from its carried state, which stays as it was until `commit(c)` says which plan
        the arm carries out (a vision-only model gives C equal rows)."""
        return self._candidates("candidates", state, plans, depth, frame)

    def commit(self, c: int) -> None:
        """Carry on with candidate c of the last `candidates` (what the arm actually does)."""
        if self.pending is None:
            raise InputError("StreamingPAM.commit: no pending candidates (call candidates first)")
        pending, count = self.pending
        if not 0 <= c < count:
            raise InputError(f"StreamingPAM.commit: candidate {c} is not one of 0..{count - 1}")
        self.state.update(PAM.pick(pending, c))
        self.pending = None

    def _candidates(self, call: str, state: Any, plans: Any, depth: Any, frame: Any) -> np.ndarray:
        """Both calls: the inputs checked, the C plans scored, their SA states kept pending."""
        if self.pending is not None:
            raise InputError(
                f"StreamingPAM.{call}: the last candidates were not committed: call commit(c) "
                "with the plan the arm carried out first"
            )
        h = self.header
        self._check(call, state, depth, frame)
        plans = self._plans(plans)
        x = scale_frames(depth, frame, h["modality"], h["normalisation"])[None]  # [1, c, R, R]
        states = np.broadcast_to(np.asarray(state, np.float32), (len(plans), STATE_DIM))
        sa = torch.from_numpy(scale_plan(states, plans, h["normalisation"]))  # [C, 28 + 7m]
        with torch.inference_mode(), precision(self.precision):
            logits, pending = self.net.stream_candidates(torch.from_numpy(x), sa, self.state)
        self.pending = (pending, len(plans))
        self.steps += 1
        return (1.0 / (1.0 + np.exp(-logits.float().numpy().astype(np.float64)))).astype(np.float32)
