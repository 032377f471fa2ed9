"""`dpm avoid-video`: one MP4 per closed-loop test episode of a learned controller: what the
camera saw, which candidate the arm took, and the risks that made it choose.

A frame per control step: the depth and grayscale images upscaled side by side, framed in red
while a bar touches the arm; the title names the candidate taken at t. Under them a strip chart
of the whole episode: each candidate's predicted risk (max p_t+1..p_t+h) at every step it was
scored, tau dashed, a row of the steps off the task (coloured by the maneuver) and of the
contacts, and a cursor at t.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Iterator

import numpy as np

from dpm.avoid.plans import ESCAPE_CODES, KINDS
from dpm.config import parse_params
from dpm.errors import InputError
from dpm.io import load_npz
from dpm.provenance import Stage
from dpm.render.video import encode

PANEL, HEADER, CHART, LEFT = 192, 22, 130, 56  # px
COLOURS = {
    "task": (80, 200, 80),
    "hold": (40, 200, 230),
    "reverse": (230, 120, 40),
    "retract": (200, 80, 200),
    "wait": (230, 200, 40),
    "scale": (60, 160, 250),
    "lift": (160, 100, 240),
}  # BGR, one per candidate kind (every candidate of a kind in its colour)
RED, WHITE, GREY = (40, 40, 230), (255, 255, 255), (150, 150, 150)
FONT = 0  # cv2.FONT_HERSHEY_SIMPLEX
CODE_KIND = {v: k for k, v in ESCAPE_CODES.items()}  # plans.ESCAPE_CODES, reversed
RUN_SHAPES: dict[str, tuple[int | str, ...]] = {
    "depth": ("S", "E", "T", "R", "R"),
    "frame": ("S", "E", "T", "R", "R"),
    "risk": ("S", "E", "T", "C"),
    "chosen": ("S", "E", "T"),
    "contact": ("S", "E", "T"),
    "maneuver": ("S", "E", "T"),
}


def shape(resolution: int) -> tuple[int, int]:
    panel = resolution * math.ceil(PANEL / resolution)
    height = HEADER + panel + CHART
    return 2 * panel, height + height % 2


def _x(t: float, steps: int, width: int) -> int:
    return LEFT + round(t * (width - LEFT - 7) / max(steps - 1, 1))


def _y(p: float) -> int:
    return 8 + round((1.0 - p) * (CHART - 44))


def kind_of(name: str) -> str:
    """The kind of a catalogue name (plans.catalogue: 'wait3', 'scale0.5x4', ...)."""
    return next(k for k in sorted(KINDS, key=len, reverse=True) if name.startswith(k))


def chart(ep: dict[str, np.ndarray], tau: float, width: int, names: list[str]) -> np.ndarray:
    import cv2

    steps = len(ep["chosen"])
    img = np.full((CHART, width, 3), 24, np.uint8)
    if 0.0 <= tau <= 1.0:
        for x in range(LEFT, width - 6, 8):
            cv2.line(img, (x, _y(tau)), (min(x + 4, width - 7), _y(tau)), GREY, 1)
    for i, name in enumerate(names):
        kind = kind_of(name)
        valid = np.flatnonzero(np.isfinite(ep["risk"][:, i]))
        if valid.size:
            pts = [(_x(t, steps, width), _y(float(ep["risk"][t, i]))) for t in valid]
            cv2.polylines(img, [np.array(pts, np.int32)], False, COLOURS[kind], 1, cv2.LINE_AA)
    for i, kind in enumerate(dict.fromkeys(kind_of(n) for n in names)):
        cv2.putText(img, kind, (2, 12 + 12 * i), FONT, 0.33, COLOURS[kind], 1, cv2.LINE_AA)
    for row, name in enumerate(("maneuver", "contact")):
        top = CHART - 30 + 14 * row
        cv2.putText(img, name, (2, top + 9), FONT, 0.33, WHITE, 1, cv2.LINE_AA)
        for t in range(steps):
            code = int(ep["maneuver"][t])
            on = code != 0 if name == "maneuver" else bool(ep["contact"][t])
            if on:
                colour = COLOURS[CODE_KIND[code]] if name == "maneuver" else RED
                x0, x1 = _x(t, steps, width), _x(t + 1, steps, width)
                cv2.rectangle(img, (x0, top), (max(x1 - 1, x0), top + 9), colour, -1)
    return img


def images(
    ep: dict[str, np.ndarray], title: str, tau: float, names: list[str]
) -> Iterator[np.ndarray]:
    """The BGR frames of one episode."""
    import cv2

    steps, r = ep["frame"].shape[0], ep["frame"].shape[-1]
    width, height = shape(r)
    panel = width // 2
    depth = ep["depth"].astype(np.float32)
    near = np.clip((depth.max() - depth) / max(float(np.ptp(depth)), 1e-6), 0, 1)
    depth_u8 = (near * 255).astype(np.uint8)
    base = chart(ep, tau, width, names)
    for t in range(steps):
        img = np.zeros((height, width, 3), np.uint8)
        views = (
            cv2.applyColorMap(depth_u8[t], cv2.COLORMAP_VIRIDIS),
            cv2.cvtColor(ep["frame"][t], cv2.COLOR_GRAY2BGR),
        )
        for i, im in enumerate(views):
            big = cv2.resize(im, (panel, panel), interpolation=cv2.INTER_NEAREST)
            img[HEADER : HEADER + panel, i * panel : (i + 1) * panel] = big
        if ep["contact"][t]:
            cv2.rectangle(img, (1, HEADER + 1), (width - 2, HEADER + panel - 2), RED, 3)
        chosen = int(ep["chosen"][t])
        name = names[chosen] if 0 <= chosen < len(names) else "its own plan"
        kind = kind_of(name) if 0 <= chosen < len(names) else "task"
        text = f"{title}  t={t} ({t / 5:.1f} s)  takes: {name}"
        cv2.putText(img, text, (4, 15), FONT, 0.4, COLOURS[kind], 1, cv2.LINE_AA)
        strip = base.copy()
        x = _x(t, steps, width)
        cv2.line(strip, (x, 2), (x, CHART - 3), WHITE, 1)
        img[HEADER + panel : HEADER + panel + CHART] = strip
        yield img


def main(args: argparse.Namespace) -> int:
    params = parse_params(args.params, "avoid_video")
    run = load_npz(args.run, RUN_SHAPES)
    n_episodes = run["chosen"].shape[1]
    if len(args.out) != n_episodes:
        raise InputError(
            f"--out: {len(args.out)} videos for the {n_episodes} episodes of {args.run}"
        )
    tau = float(run["setting"][0]) if "setting" in run else float("nan")
    controller = str(run.get("controller", "controller"))
    # the risk columns' candidates (runs before the catalogue: the four kinds, KINDS order)
    names = [str(n) for n in run["candidates"]] if "candidates" in run else list(KINDS[:4])
    if len(names) != run["risk"].shape[-1]:
        raise InputError(f"{args.run}: {run['risk'].shape[-1]} risk columns, {len(names)} names")
    with Stage("avoid_video", params, inputs=[args.run], outputs=args.out):
        for e, path in enumerate(args.out):
            ep = {k: run[k][0, e] for k in RUN_SHAPES}
            title = f"{controller} (tau {tau:.2f}, h {params['horizon']}) ep {e}"
            encode(path, images(ep, title, tau, names), shape(ep["frame"].shape[-1]), 5.0)
    return 0
