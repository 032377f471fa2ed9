"""`dpm video`: one MP4 per test episode (or HRI test subject) of what the camera saw and what
the selected model anticipated, for a reader to see Fig. 4.2 / 4.9 happen in time.

A frame per control step (the episode's T steps, so T frames at the simulation's 5 Hz, or at
`evaluate.video_fps`): the depth and grayscale images of step t upscaled (nearest neighbour)
side by side, framed in red while the simulator's contact truth is on at t and tagged "DDM"
while the DDM's self-supervised label is (thesis §3.1, Eq. 3.4); under them a strip chart of
the whole episode: the traces p_t+1 .. p_t+k of the selected model at their prediction time t
(Fig. 4.2's predictors), its validation threshold (dashed), the contact and DDM-label rows, and
a cursor at t with dots at t+h for the k predictions made at t. The first j and last k steps
have no window (docs/models.md, Inputs) and show no trace or dots.

The selected model is "the best configuration" of the tables: the highest validation MCC
(dpm.scoring.best_config; for HRI, dpm.hri.scores.HRI.best of each modality, then the
best of those by the same criterion), never chosen on the test episodes it is drawn on.
"""

from __future__ import annotations

import argparse
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import atomic_path, check_shapes, load_npz
from dpm.provenance import Stage
from dpm.scoring import best_config, load_predictions, parse_path, prob_grid

PANEL = 192  # px: each camera image is upscaled by the integer factor that reaches at least this
HEADER = 22  # px: the title line above the images
CHART = 150  # px: the strip chart under the images
LEFT = 56  # px: the chart's left margin, for its row names
FRAME_SHAPES = {"depth": ("E", "T", "R", "R"), "frame": ("E", "T", "R", "R"), "contact": ("E", "T")}
RED, BLUE, WHITE, GREY = (40, 40, 230), (230, 160, 40), (255, 255, 255), (150, 150, 150)
FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX


@dataclass
class Clip:
    """One episode as a video draws it."""

    title: str
    depth: np.ndarray  # [T, R, R] metres
    gray: np.ndarray  # [T, R, R] uint8
    contact: np.ndarray  # [T] bool: contact during step t -> t+1
    label: np.ndarray  # [T] bool: the DDM label of step t
    prob: np.ndarray  # [T, k]: p_t+1..p_t+k made at t, NaN where t has no window
    threshold: float  # the validation threshold of the selected model
    rate_hz: float  # control steps a second: the title's clock (playback may be faster)


def _cv2():  # imported here: every other stage runs without OpenCV
    import cv2

    return cv2


def size(resolution: int) -> tuple[int, int]:
    """(width, height) of the video frames for camera images of `resolution` pixels."""
    panel = resolution * math.ceil(PANEL / resolution)
    height = HEADER + panel + CHART
    return 2 * panel, height + height % 2  # mp4v wants even sides


def _x(t: float, steps: int, width: int) -> int:
    return LEFT + round(t * (width - LEFT - 7) / max(steps - 1, 1))


def _y(p: float) -> int:
    return 8 + round((1.0 - p) * (CHART - 48))


def _colours(k: int) -> list[tuple[int, int, int]]:
    """p_t+1 dark to p_t+k light (viridis without its darkest quarter, which the chart's dark
    background would hide), as BGR."""
    cv2 = _cv2()
    ramp = np.linspace(64, 255, k).astype(np.uint8).reshape(-1, 1)
    return [tuple(int(c) for c in row[0]) for row in cv2.applyColorMap(ramp, cv2.COLORMAP_VIRIDIS)]


def chart(clip: Clip, width: int, height: int) -> np.ndarray:
    """The static strip chart of the whole episode (the cursor is added per frame)."""
    cv2 = _cv2()
    steps, k = clip.prob.shape
    img = np.full((height, width, 3), 24, np.uint8)
    for p in (0.0, 1.0):
        cv2.putText(img, f"{p:.0f}", (LEFT - 14, _y(p) + 4), FONT, 0.35, GREY, 1, cv2.LINE_AA)
    if 0.0 <= clip.threshold <= 1.0:  # +inf: no validation positive, never fires; not drawn
        y_thr = _y(clip.threshold)
        for x in range(LEFT, width - 6, 8):  # dashed: the validation threshold
            cv2.line(img, (x, y_thr), (min(x + 4, width - 7), y_thr), GREY, 1)
    colours = _colours(k)
    for h in range(k):
        valid = np.flatnonzero(np.isfinite(clip.prob[:, h]))
        if valid.size:
            pts = [(_x(t, steps, width), _y(float(clip.prob[t, h]))) for t in valid]
            cv2.polylines(img, [np.array(pts, np.int32)], False, colours[h], 1, cv2.LINE_AA)
    cv2.putText(img, "p_t+1", (2, 14), FONT, 0.35, colours[0], 1, cv2.LINE_AA)
    cv2.putText(img, f"p_t+{k}", (2, 28), FONT, 0.35, colours[-1], 1, cv2.LINE_AA)
    for row, (name, series, colour) in enumerate(
        (("contact", clip.contact, RED), ("DDM", clip.label, BLUE))
    ):
        top = CHART - 34 + 14 * row
        cv2.putText(img, name, (2, top + 9), FONT, 0.35, colour, 1, cv2.LINE_AA)
        for t in np.flatnonzero(series):
            x0, x1 = _x(t, steps, width), _x(t + 1, steps, width)
            cv2.rectangle(img, (x0, top), (max(x1 - 1, x0), top + 9), colour, -1)
    return img


def frames(clip: Clip) -> Iterator[np.ndarray]:
    """Yield the video's BGR frames, one per step of the episode."""
    cv2 = _cv2()
    steps, k = clip.prob.shape
    width, height = size(clip.gray.shape[-1])
    panel = width // 2
    lo, hi = float(clip.depth.min()), float(clip.depth.max())
    near = np.clip((hi - clip.depth.astype(np.float32)) / max(hi - lo, 1e-6), 0, 1)  # near bright
    depth_u8 = (near * 255).astype(np.uint8)
    base = chart(clip, width, height - HEADER - panel)
    colours = _colours(k)
    for t in range(steps):
        img = np.zeros((height, width, 3), np.uint8)
        d = cv2.applyColorMap(depth_u8[t], cv2.COLORMAP_VIRIDIS)
        g = cv2.cvtColor(clip.gray[t], cv2.COLOR_GRAY2BGR)
        for i, im in enumerate((d, g)):
            big = cv2.resize(im, (panel, panel), interpolation=cv2.INTER_NEAREST)
            img[HEADER : HEADER + panel, i * panel : (i + 1) * panel] = big
        if clip.contact[t]:
            cv2.rectangle(img, (1, HEADER + 1), (width - 2, HEADER + panel - 2), RED, 3)
        if clip.label[t]:
            tag = (width - 44, HEADER + 6)
            cv2.rectangle(img, tag, (width - 6, HEADER + 22), BLUE, -1)
            cv2.putText(img, "DDM", (tag[0] + 3, HEADER + 19), FONT, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        text = f"{clip.title}  t={t} ({t / clip.rate_hz:.1f} s)"
        cv2.putText(img, text, (4, 15), FONT, 0.4, WHITE, 1, cv2.LINE_AA)
        strip = base.copy()
        x = _x(t, steps, width)
        cv2.line(strip, (x, 2), (x, strip.shape[0] - 3), WHITE, 1)
        if np.isfinite(clip.prob[t]).all():  # the k predictions made at t, at their targets
            for h in range(k):
                at = (_x(t + h + 1, steps, width), _y(float(clip.prob[t, h])))
                cv2.circle(strip, at, 2, colours[h], -1, cv2.LINE_AA)
        img[HEADER + panel :] = strip
        yield img


def write(path: str, clip: Clip, fps: float) -> int:
    """Encode one clip (mp4v) atomically at `path`; returns the frame count."""
    return encode(path, frames(clip), size(clip.gray.shape[-1]), fps)


def encode(path: str, images: Iterator[np.ndarray], shape: tuple[int, int], fps: float) -> int:
    """BGR images of (width, height) `shape` -> an mp4v video at `path`, through a temporary
    .mp4 beside it renamed onto it when complete; returns the frame count."""
    cv2 = _cv2()
    width, height = shape
    with atomic_path(path) as tmp:
        mp4 = f"{tmp}.mp4"  # OpenCV picks the container by the file's extension
        try:
            out = cv2.VideoWriter(mp4, cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
            if not out.isOpened():
                raise RuntimeError(f"{path}: OpenCV {cv2.__version__} cannot write an mp4v video")
            n = 0
            for img in images:
                out.write(img)
                n += 1
            out.release()
            os.replace(mp4, tmp)
        finally:
            Path(mp4).unlink(missing_ok=True)
    return n


def check_windows(run: dict[str, np.ndarray], contact: np.ndarray, pred: str, data: str) -> None:
    """The predictions must be of these episodes: the windows lie inside them, and each
    sample's contact targets at t+1..t+k are the episodes' own contact."""
    n_ep, steps = contact.shape
    episode, t, k = run["episode"].astype(np.int64), run["t"].astype(np.int64), run["prob"].shape[1]
    if episode.size == 0:
        raise InputError(f"{pred}: no prediction windows")
    if episode.min() < 0 or episode.max() >= n_ep:
        raise InputError(
            f"{pred}: predictions for episode {int(episode.max())}, but {data} has {n_ep}"
        )
    last = int(t.max()) + k
    if t.min() < 0 or last != steps - 1:
        raise InputError(
            f"{pred}: its windows end at step {last}, but the episodes of {data} have {steps}"
            f" steps (0..{steps - 1}): predictions of another recording"
        )
    truth = contact[episode[:, None], t[:, None] + 1 + np.arange(k)]
    if not np.array_equal(truth, run["contact"].astype(bool)):
        raise InputError(f"{pred}: its contact targets are not those of {data}")


def clips(
    data: dict[str, np.ndarray],
    labels: np.ndarray,
    run: dict[str, np.ndarray],
    threshold: float,
    titles: list[str],
) -> Iterator[Clip]:
    """One Clip per episode of `data`, with `run`'s predictions of it."""
    steps = data["contact"].shape[1]
    grid = prob_grid(run, steps)
    for e, title in enumerate(titles):
        yield Clip(
            title=title,
            depth=data["depth"][e],
            gray=data["frame"][e],
            contact=data["contact"][e].astype(bool),
            label=labels[e].astype(bool),
            prob=grid[e] if e < grid.shape[0] else np.full((steps, grid.shape[2]), np.nan),
            threshold=threshold,
            rate_hz=float(data.get("rate_hz", 5.0)),
        )


def _load_set(data_path: str, labels_path: str) -> tuple[dict, np.ndarray]:
    data = load_npz(data_path, FRAME_SHAPES)
    label = load_npz(labels_path, {"label": ("E", "T")})["label"]
    if label.shape != data["contact"].shape:
        raise InputError(f"{labels_path}: labels {label.shape} do not match {data_path}")
    return data, label


def bar_clips(args: argparse.Namespace, scenarios: dict) -> tuple[str, list[Clip], dict]:
    """The scenario split of the one --data file, drawn with the best configuration."""
    if len(args.data) != 1 or len(args.labels) != 1:
        raise InputError("--data / --labels: one scenario split (HRI splits need --hri)")
    data, label = _load_set(args.data[0], args.labels[0])
    path = Path(args.data[0])
    scenario, split = str(data.get("scenario", path.parent.name)), path.stem
    preds = load_predictions(args.predictions, scenarios)
    best = best_config(preds)
    assert best is not None  # load_predictions refuses an empty list
    run = preds.get(best, scenario, split)
    key = (best, scenario, split)
    where = next(p for p in args.predictions if parse_path(p, preds.scenarios) == key)
    check_windows(run, data["contact"].astype(bool), where, args.data[0])
    titles = [f"{scenario} {split} ep {e:02d}  {best}" for e in range(len(data["contact"]))]
    return best, list(clips(data, label, run, preds.val_threshold(best, "ddm"), titles)), data


def hri_clips(args: argparse.Namespace) -> tuple[str, list[Clip], dict]:
    """The HRI test subjects, drawn with the best configuration over the modalities."""
    from dpm.hri.scores import load

    hri = load(args.data, args.labels, args.predictions)
    modalities = sorted({c.split("-")[-1] for c in hri.configs})
    best_of = [c for c in (hri.best(m) for m in modalities) if c]
    best = sorted(best_of, key=lambda c: (-hri.row(c, "val")["MCC"], c))[0]  # as HRI.best
    data, label = hri.data["test"], hri.labels["test"]["label"]
    check_shapes(data, FRAME_SHAPES, "--data (HRI test split)")
    run = hri.run(best, "test")
    where = next(p for p in args.predictions if Path(p).parts[-2:] == (best, "test.npz"))
    check_windows(run, data["contact"].astype(bool), where, "the HRI test split")
    titles = [f"HRI test {s}  {best}" for s in data["subject"].astype(str)]
    return best, list(clips(data, label, run, hri.threshold(best), titles)), data


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "video")
    best, todo, data = hri_clips(args) if args.hri else bar_clips(args, params["scenarios"])
    if args.hri:
        names = data["subject"].astype(str).tolist()
    else:
        names = [f"ep{e:02d}" for e in range(len(todo))]
    by_name = {Path(p).stem: p for p in args.out}
    if sorted(by_name) != sorted(names) or len(args.out) != len(names):
        raise InputError(f"--out: expected one .mp4 per episode, named {names}")
    outs = [by_name[name] for name in names]
    fps = float(params.get("video_fps", todo[0].rate_hz))
    inputs = [*args.data, *args.labels, *args.predictions]
    t0 = time.time()
    with Stage("video", params, inputs=inputs, outputs=outs):
        counts = [write(path, clip, fps) for path, clip in zip(outs, todo, strict=True)]
    width, height = size(todo[0].gray.shape[-1])
    per = (time.time() - t0) / len(todo)
    print(
        f"video: {len(todo)} videos of {best}, {counts[0]} frames, {width}x{height} at {fps:g} fps,"
        f" {per:.2f} s a video"
    )
    return 0
