"""Training throughput of the PAM implementations, side by side.

    python -m bench.speed --resolution 64 --channels 32 64 64 128   # thesis architecture
    python -m bench.speed --resolution 32 --channels 16 32 32       # quick profile

Times full training steps (batch gathering, forward, Eq. 3.8 loss, backward, Adam) on synthetic
episodes for: the plain model in fp32 (dpm/pam/cells.py, the reference), the fast path in fp32 and
in bf16 (window mode, the thesis' protocol), and sequence mode; prints samples/s and the ratio to
plain fp32. The implementations run interleaved, so load from other processes hits them alike;
both wall time and this process's CPU time are recorded (on a shared machine, CPU time is the
steadier measure of the work; with one thread it is what a free core would take).
"""

from __future__ import annotations

import argparse
import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import torch

from bench import isa
from dpm import hardware
from dpm.config import deterministic_torch
from dpm.memory import keep_freed_memory
from dpm.pam.data import Samples, normalisation
from dpm.pam.fast.pieces import PIECES
from dpm.pam.loss import weighted_bce
from dpm.pam.model import PAM, precision
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings


@dataclass(frozen=True)
class Variant:
    implementation: str  # fast | plain
    precision: str  # fp32 | bf16 | auto (what dpm.hardware picks here: the default)
    mode: str = "window"
    off: tuple[str, ...] = ()  # fast-path pieces switched off (dpm/pam/fast/pieces.py)
    fused_adam: bool | None = None  # None: as training does (fused on the fast path)


VARIANTS = {
    "plain fp32": Variant("plain", "fp32"),
    "fast fp32": Variant("fast", "fp32"),
    "fast fp32, winograd off": Variant("fast", "fp32", off=("winograd_hidden",)),
    "fast bf16": Variant("fast", "bf16"),
    "fast bf16 sequence": Variant("fast", "bf16", "sequence"),
    "fast auto (the default)": Variant("fast", "auto"),
}


@contextlib.contextmanager
def pieces_off(names: tuple[str, ...]) -> Iterator[None]:
    """The named fast-path pieces switched off for the block."""
    saved = {n: getattr(PIECES, n) for n in names}
    for n in names:
        setattr(PIECES, n, False)
    try:
        yield
    finally:
        for n, v in saved.items():
            setattr(PIECES, n, v)


def measure(
    args: argparse.Namespace, variants: dict[str, Variant] = VARIANTS
) -> dict[str, dict[str, float]]:
    """{variant: {"wall": samples/s, "cpu": samples/s}}."""
    torch.set_num_threads(args.threads)
    deterministic_torch()  # as train_pam runs
    keep_freed_memory()  # as every dpm stage runs; the plain model's steps get it too
    data, labels = synthetic_episodes(4, args.steps, args.resolution, seed=0)
    samples = Samples(data, labels, "D", 9, 10, normalisation(data))
    params = settings(
        {
            "window": 9,
            "horizons": 10,
            "pos_weight": 3,
            "channels": args.channels,
            "dense": [args.dense],
            "sa_hidden": args.sa_hidden,
        }
    )
    cfg = model_config(params, args.cell, "SA", "D", args.resolution)
    rng = np.random.default_rng(0)
    nets = {}
    for name, v in variants.items():
        torch.manual_seed(0)
        net = PAM(cfg, v.implementation)
        fused = net.runs_fast() if v.fused_adam is None else v.fused_adam
        nets[name] = (net, torch.optim.Adam(net.parameters(), lr=1e-3, fused=fused), v)
    chunks = samples.chunks(args.sequence_length)
    per_chunk = args.sequence_length - 9

    def one(name: str) -> int:
        net, opt, v = nets[name]
        with pieces_off(v.off):
            return step(net, opt, hardware.choose(v.precision).precision, v.mode)

    def step(net: PAM, opt: torch.optim.Optimizer, prec: str, mode: str) -> int:
        if mode == "sequence":
            n = max(1, round(args.batch_size / per_chunk))
            sel = chunks[rng.choice(len(chunks), n, replace=False)]
            f, sa, y, m = (
                torch.from_numpy(a) for a in samples.chunk_batch(sel, args.sequence_length)
            )
            with precision(prec):
                loss = weighted_bce(net(f, sa, all_steps=True), y, 3.0, m)
            count = int(m.sum())
        else:
            idx = rng.choice(len(samples), args.batch_size, replace=False)
            f, sa, y = (torch.from_numpy(a) for a in samples.batch(idx))
            with precision(prec):
                loss = weighted_bce(net(f, sa), y, 3.0)
            count = args.batch_size
        opt.zero_grad()
        loss.backward()
        opt.step()
        return count

    done = {k: 0 for k in nets}
    wall = {k: 0.0 for k in nets}
    cpu = {k: 0.0 for k in nets}
    for name in nets:  # warm-up (oneDNN primitive creation)
        one(name)
    for _ in range(args.rounds):
        for name in nets:
            t0, c0 = time.perf_counter(), time.process_time()
            done[name] += one(name)
            wall[name] += time.perf_counter() - t0
            cpu[name] += time.process_time() - c0
    return {k: {"wall": done[k] / wall[k], "cpu": done[k] / cpu[k]} for k in nets}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--resolution", type=int, default=64)
    ap.add_argument("--channels", type=int, nargs="+", default=[32, 64, 64, 128])
    ap.add_argument("--cell", default="ConvLSTM", choices=["ConvLSTM", "ConvGRU"])
    ap.add_argument("--dense", type=int, default=256)
    ap.add_argument("--sa-hidden", type=int, default=64)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--sequence-length", type=int, default=20)
    ap.add_argument("--steps", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), help="default: all")
    isa.add_argument(ap)
    args = ap.parse_args()
    isa.apply(args.isa, "bench.speed")
    print(isa.banner(), flush=True)
    names = ["plain fp32", *(n for n in args.variants or VARIANTS if n != "plain fp32")]
    rates = measure(args, {n: VARIANTS[n] for n in names})
    ref = rates["plain fp32"]
    print(
        f"{args.cell} {args.resolution}x{args.resolution} channels {args.channels}, "
        f"batch {args.batch_size}, {args.threads} thread(s); samples/s by CPU time (wall)"
    )
    for name, r in rates.items():
        print(
            f"  {name:20s} {r['cpu']:8.1f} ({r['wall']:7.1f})  {r['cpu'] / ref['cpu']:5.2f}x "
            f"({r['wall'] / ref['wall']:4.2f}x)"
        )


if __name__ == "__main__":
    main()
