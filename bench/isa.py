"""The benchmarks' ISA cap and the line each one prints first.

    python -m bench.run --isa avx2 ...     # make bench ISA=avx2
    python -m bench.speed --isa avx2 ...

`--isa avx2` makes a machine with AVX-512 / AMX / bf16 compute as an AVX2 one (dpm.hardware's
cap: oneDNN, ATen, MKL and dpm's native kernels), so that one machine measures both kinds of
CPU. The libraries read their variables once, when torch loads them, so the benchmark
re-executes itself with the cap's environment instead of setting it half-way.
"""

from __future__ import annotations

import argparse
import os
import sys

from dpm import hardware


def add_argument(ap: argparse.ArgumentParser) -> None:
    ap.add_argument(
        "--isa",
        choices=sorted(hardware.CAPS),
        help="compute as this ISA (oneDNN, ATen, MKL and the native kernels capped)",
    )


def apply(isa: str | None, module: str) -> None:
    """Re-execute `python -m module` with the cap's environment, unless it is already set."""
    if isa is None:
        return
    env = hardware.cap_env(isa)
    if all(os.environ.get(k) == v for k, v in env.items()):
        return
    argv = [sys.executable, "-m", module, *sys.argv[1:]]
    sys.stdout.flush()
    os.execve(sys.executable, argv, {**os.environ, **env})


def banner() -> str:
    """ISA level, whether it is capped, and the precision `pam.precision: auto` picks here."""
    chosen = hardware.choose("auto")
    return f"ISA: {hardware.isa_level()}; precision auto -> {chosen.precision} ({chosen.reason})"
