"""FLOPs of one PAM training sample (forward + backward), from the model config.

    python -m bench.flops                                   # quick and thesis, both cells
    python -m bench.flops --scales quick --cells ConvLSTM --rate "fast fp32=84.5"

Counts the multiply-adds (2 FLOPs each) of the layout of dpm/pam/cells.py and model.py, as the
direct convs would do them: per layer the input-path conv x2h (Cin -> G*C, 5x5, stride 2, all
T = window + 1 frames) and the hidden path (C -> G*C, 5x5, stride 1, at the output map; the
T - 1 steps after the first, whose H_0 = 0 makes it zero: the plain loop computes it anyway,
the fast path skips it), the dense head and the SA encoder (GRU). Backward: each conv's weight
gradient and input gradient cost a forward each, except the first layer's input gradient (the
frames need none). Winograd (dpm/pam/fast/winograd.py) does fewer multiplications for the
same function; the count here is the direct conv's, the work the model defines.

With --rate NAME=SAMPLES_PER_S (bench.speed's CPU-time rate), prints GFLOP/s and its share of
one core's fp32 FMA peak for AVX2: 8 lanes x 2 FMA pipes x 2 FLOPs x the clock (`cpu MHz` of
/proc/cpuinfo unless --ghz).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

from bench.train import QUICK, THESIS
from dpm.pam.model import ACTION_DIM, STATE_DIM, PAMConfig

KERNEL_TAPS = 25  # 5x5
GATES = {"ConvLSTM": 4, "ConvGRU": 3}
SCALES = {"quick": QUICK, "thesis": THESIS}


@dataclass
class Part:
    name: str
    forward: float  # FLOPs per sample
    backward: float


def parts(cfg: PAMConfig) -> list[Part]:
    """The model's FLOPs per training sample, part by part."""
    steps, g = cfg.window + 1, GATES[cfg.cell]
    out: list[Part] = []
    r, cin = cfg.resolution, cfg.in_channels
    for n, (c, s) in enumerate(zip(cfg.channels, cfg.strides or [], strict=True)):
        r = (r + 4 - 5) // s + 1
        x2h = 2 * KERNEL_TAPS * cin * g * c * r * r * steps
        out.append(Part(f"L{n + 1} input {cin}->{g * c} @{r}x{r} s{s}", x2h, x2h * (2 if n else 1)))
        hid = 2 * KERNEL_TAPS * c * g * c * r * r * (steps - 1)
        out.append(Part(f"L{n + 1} hidden {c}->{g * c} @{r}x{r} s1", hid, 2 * hid))
        cin = c
    feat = cfg.channels[-1] * cfg.feature_resolution**2 + cfg.sa_hidden
    head = 0
    for width in [*cfg.dense, cfg.horizons]:
        head += 2 * feat * width
        feat = width
    out.append(Part("dense head", head, 2 * head))
    sa_in, hid = STATE_DIM + ACTION_DIM, cfg.sa_hidden
    sa = 2 * 3 * (sa_in * hid + hid * hid) * steps  # GRU: 3 gates
    out.append(Part("SA encoder (GRU)", sa, 2 * sa))
    return out


def config(scale: str, cell: str) -> PAMConfig:
    a = SCALES[scale]
    return PAMConfig(cell, "SA", "D", a["resolution"], 9, 10, list(a["channels"]),
                     dense=[a["dense"]], sa_hidden=a["sa_hidden"])  # fmt: skip


def clock_ghz() -> float:
    """The first `cpu MHz` of /proc/cpuinfo, in GHz (0 where there is none)."""
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("cpu MHz"):
            return float(line.split(":")[1]) / 1000
    return 0.0


def avx2_peak(ghz: float) -> float:
    """One core's fp32 FMA peak with AVX2, GFLOP/s: 8 lanes x 2 pipes x 2 FLOPs x clock."""
    return 8 * 2 * 2 * ghz


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scales", nargs="+", default=list(SCALES), choices=list(SCALES))
    ap.add_argument("--cells", nargs="+", default=list(GATES), choices=list(GATES))
    ap.add_argument("--rate", action="append", default=[], help="NAME=SAMPLES_PER_S")
    ap.add_argument("--ghz", type=float, default=None, help="default: cpu MHz of /proc/cpuinfo")
    args = ap.parse_args()
    ghz = args.ghz or clock_ghz()
    peak = avx2_peak(ghz)
    for scale in args.scales:
        for cell in args.cells:
            ps = parts(config(scale, cell))
            total = sum(p.forward + p.backward for p in ps)
            convs = [p for p in ps if p.name.startswith("L")]
            hidden = sum(p.forward + p.backward for p in convs if " hidden " in p.name)
            print(f"\n{scale} {cell}: MFLOP per training sample")
            print("| part | forward | backward | total | share |\n|---|---:|---:|---:|---:|")
            for p in ps:
                t = p.forward + p.backward
                print(f"| {p.name} | {p.forward / 1e6:.1f} | {p.backward / 1e6:.1f} | "
                      f"{t / 1e6:.1f} | {t / total:.1%} |")  # fmt: skip
            fwd = sum(p.forward for p in ps)
            print(f"| total | {fwd / 1e6:.1f} | {(total - fwd) / 1e6:.1f} | {total / 1e6:.1f} | "
                  f"100% (hidden convs {hidden / total:.1%}) |")  # fmt: skip
            if args.rate:
                print(f"\nAVX2 fp32 peak at {ghz:.3f} GHz: {peak:.1f} GFLOP/s per core")
                print("| variant | samples/s | GFLOP/s | share of peak |\n|---|---:|---:|---:|")
            for item in args.rate:
                name, rate = item.rsplit("=", 1)
                gflops = total * float(rate) / 1e9
                print(f"| {name} | {float(rate):.1f} | {gflops:.1f} | {gflops / peak:.0%} |")


if __name__ == "__main__":
    main()
