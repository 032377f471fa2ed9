"""Ablation of the PAM's fast path: each piece switched off in turn (docs/performance.md).

    python -m bench.ablation                  # both scales, both cells
    python -m bench.ablation --scales quick --rounds 4

Training steps (bench.speed: synthetic episodes, batch 32, one thread, the variants interleaved so
that load from other processes hits them alike; samples/s by CPU time) for: the plain model in
fp32 and under bf16 autocast, the fast path in fp32 and bf16, and fast bf16 with one optional
piece off (dpm/pam/fast/pieces.py) or with Adam's per-parameter loop. Then inference: windows/s
of `predict` with and without the shared windows, and the stream's update (ms, median) with and
without its packed weights. Every ratio is to fast bf16 with every piece on.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np
import torch

from bench import isa
from bench.speed import Variant, measure, pieces_off
from bench.streaming import measure as stream_measure
from bench.train import QUICK, THESIS, speed_args
from dpm.pam.data import normalisation
from dpm.pam.inference import predict
from dpm.pam.model import PAM
from dpm.pam.synthetic import synthetic_episodes
from dpm.pam.train import model_config, settings

TRAINING_PIECES = (
    "hidden_weight_grad",
    "frames_gemm",
    "frames_kernel",
    "small_map_grad",
)
VARIANTS: dict[str, Variant] = {
    "plain fp32": Variant("plain", "fp32"),
    "plain bf16": Variant("plain", "bf16"),
    "fast fp32": Variant("fast", "fp32"),
    "fast bf16": Variant("fast", "bf16"),
    **{f"fast bf16, {p} off": Variant("fast", "bf16", off=(p,)) for p in TRAINING_PIECES},
    "fast bf16, Adam unfused": Variant("fast", "bf16", fused_adam=False),
    # fp32 only (the Winograd hidden convs never run under bf16 autocast)
    "fast fp32, winograd_hidden off": Variant("fast", "fp32", off=("winograd_hidden",)),
}
SCALES = {"quick": QUICK, "thesis": THESIS}


def training(scale: str, cell: str, rounds: int, names: list[str]) -> dict[str, float]:
    """samples/s by CPU time of fast bf16 and the named variants, interleaved."""
    variants = {n: VARIANTS[n] for n in ["fast bf16", *names] if n in VARIANTS}
    args = speed_args(SCALES[scale], cell, rounds)
    return {name: r["cpu"] for name, r in measure(args, variants).items()}


def prediction(scale: str, cell: str, repeats: int = 3) -> dict[str, float]:
    """windows/s of predict (bf16, CPU time) with and without the shared windows."""
    arch = SCALES[scale]
    torch.set_num_threads(1)
    data, _ = synthetic_episodes(2, 120, arch["resolution"], seed=0)
    p = settings({"window": 9, "horizons": 10, "channels": arch["channels"],
                  "dense": [arch["dense"]], "sa_hidden": arch["sa_hidden"]})
    cfg = model_config(p, cell, "SA", "D", arch["resolution"])
    torch.manual_seed(0)
    model = PAM(cfg, "fast").eval()
    header: dict[str, Any] = {"modality": "D", "window": 9, "horizons": 10, "mode": "window",
                              "conditioning": "SA", "normalisation": normalisation(data),
                              "precision": "bf16"}
    cpu = {"on": [], "off": []}
    for _ in range(repeats):
        for state in ("on", "off"):
            with pieces_off(("sliding_windows",) if state == "off" else ()):
                c0 = time.process_time()
                n = len(predict(model, header, data)["prob"])
                cpu[state].append(n / (time.process_time() - c0))
    return {k: float(np.median(v)) for k, v in cpu.items()}


def streaming(scale: str, cell: str) -> dict[str, float]:
    arch = SCALES[scale]
    out = {}
    for state in ("on", "off"):
        with pieces_off(("packed_stream",) if state == "off" else ()):
            r = stream_measure(f"{cell}-SA-D", arch["resolution"], tuple(arch["channels"]),
                               arch["dense"], precisions=("bf16",))
        out[state] = r["bf16"]["cpu_median_ms"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", nargs="+", default=list(SCALES), choices=list(SCALES))
    ap.add_argument("--cells", nargs="+", default=["ConvLSTM", "ConvGRU"])
    ap.add_argument("--rounds", type=int, default=3, help="per variant (x5 at the quick scale)")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), help="training variants")
    ap.add_argument("--no-inference", action="store_true", help="training steps only")
    isa.add_argument(ap)
    args = ap.parse_args()
    isa.apply(args.isa, "bench.ablation")
    print(isa.banner(), flush=True)
    for scale in args.scales:
        for cell in args.cells:
            rates = training(scale, cell, args.rounds, args.variants)
            base = rates["fast bf16"]
            print(f"\n{scale} {cell}: training samples/s (CPU time), ratio to fast bf16")
            print("| variant | samples/s | / fast bf16 |\n|---|---:|---:|")
            for name, r in rates.items():
                print(f"| {name} | {r:.1f} | {r / base:.3f} |")
            if args.no_inference:
                continue
            pred = prediction(scale, cell)
            print(f"| predict windows/s, shared windows on / off | {pred['on']:.0f} / "
                  f"{pred['off']:.0f} | {pred['off'] / pred['on']:.3f} |")
            stream = streaming(scale, cell)
            print(f"| stream update ms, packed on / off | {stream['on']:.2f} / "
                  f"{stream['off']:.2f} | {stream['on'] / stream['off']:.3f} |", flush=True)


if __name__ == "__main__":
    main()
