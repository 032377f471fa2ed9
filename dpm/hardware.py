"""What the machine computes natively, and the precision a PAM runs in because of it.

Why: bf16 autocast is 1.9-4.6x faster than fp32 for a PAM training step where the CPU has bf16
instructions (avx512_bf16, AMX) and 8-12x slower where it has not, because oneDNN and ATen then
emulate every bf16 product in fp32 with conversions around it (docs/performance.md). So
`pam.precision: auto`, the default, picks bf16 only where the hardware has it, and training,
evaluation, `dpm predict` and the stream all follow the same rule.

The ISA cap (`cap_env("avx2")`) makes a machine with AVX-512 / AMX compute as an AVX2 one:
oneDNN (ONEDNN_MAX_CPU_ISA), ATen's kernels (ATEN_CPU_CAPABILITY), MKL's GEMMs
(MKL_ENABLE_INSTRUCTIONS) and dpm's native kernels (DPM_NATIVE_ARCH) alike, so that one
machine measures both kinds (`python -m bench.run --isa avx2`). The choice below reads the
cap: under it, bf16 is not native.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from pathlib import Path

import torch

PRECISIONS = ("auto", "bf16", "fp32")
BF16_FLAGS = ("avx512_bf16", "amx_bf16")  # /proc/cpuinfo names of the bf16 instructions
# oneDNN's ISA names, lowest first; bf16 is native from avx512_core_bf16 on (AVX2_VNNI_2's bf16
# converts only)
ONEDNN_ISAS = ("sse41", "avx", "avx2", "avx2_vnni", "avx2_vnni_2", "avx512_core",
               "avx512_core_vnni", "avx512_core_bf16", "avx10_1_512", "avx512_core_fp16",
               "avx512_core_amx", "avx512_core_amx_fp16", "avx10_2_512", "avx10_2_512_amx_2",
               "default")  # fmt: skip
FIRST_BF16_ISA = ONEDNN_ISAS.index("avx512_core_bf16")
CAPS = {
    "avx2": {
        "ONEDNN_MAX_CPU_ISA": "AVX2",
        "ATEN_CPU_CAPABILITY": "avx2",
        "MKL_ENABLE_INSTRUCTIONS": "AVX2",  # MKL's sgemm (torch.mm / bmm) too
        "DPM_NATIVE_ARCH": "x86-64-v3",
    }
}
# PAM training step, quick architecture, bf16 autocast / plain fp32, on CPUs without bf16
# (docs/performance.md): an AMD EPYC (AVX2) and the AVX2 cap on an AMD EPYC with avx512_bf16
EMULATED_SLOWDOWN = "8-12x"
Flags = AbstractSet[str]  # CPU feature flags; tests inject their own


def cap_env(isa: str) -> dict[str, str]:
    """The environment that caps oneDNN, ATen, MKL and the native kernels at `isa` (set it
    before torch is imported: the libraries read it once)."""
    if isa not in CAPS:
        raise ValueError(f"ISA cap {isa!r}: one of {sorted(CAPS)}")
    return dict(CAPS[isa])


@functools.cache
def cpu_flags() -> frozenset[str]:
    """The CPU's feature flags as the kernel lists them (empty where there is no /proc)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith(("flags", "Features")):
                return frozenset(line.split(":", 1)[1].split())
    except OSError:
        pass
    return frozenset()


def onednn_cap() -> str | None:
    """The ISA oneDNN is capped at (ONEDNN_MAX_CPU_ISA, lower case), or None."""
    cap = os.environ.get("ONEDNN_MAX_CPU_ISA") or os.environ.get("DNNL_MAX_CPU_ISA")
    return cap.lower() if cap else None


def isa_level() -> str:
    """One line for a log or a benchmark header: ATen's vector level, oneDNN's cap, the bf16
    instructions the CPU has."""
    cap = onednn_cap()
    bf16 = sorted(set(BF16_FLAGS) & cpu_flags()) or ["no bf16 instructions"]
    capped = f"capped: oneDNN {cap}" if cap else "not capped"
    return f"ATen {torch.backends.cpu.get_cpu_capability()}, {capped}, CPU {', '.join(bf16)}"


def native_bf16(device_type: str = "cpu", flags: Flags | None = None) -> tuple[bool, str]:
    """(whether `device_type` computes bf16 natively, why). `flags`: the CPU's (tests inject)."""
    if device_type == "cuda":
        ok = torch.cuda.is_bf16_supported()
        return ok, "the GPU computes bf16" if ok else "the GPU has no bf16 support"
    have = sorted(set(BF16_FLAGS) & (cpu_flags() if flags is None else flags))
    if not have:
        return False, "the CPU has no bf16 instructions (no avx512_bf16 or amx_bf16)"
    cap = onednn_cap()
    if cap in ONEDNN_ISAS and ONEDNN_ISAS.index(cap) < FIRST_BF16_ISA:
        return False, f"the CPU has {', '.join(have)}, but oneDNN is capped at {cap}"
    return True, f"the CPU has {', '.join(have)}"


@dataclass(frozen=True)
class Choice:
    precision: str  # bf16 | fp32: what runs
    reason: str  # one line: why (logs, model headers, provenance)
    slow: bool = False  # bf16 asked for where it is emulated


def choose(requested: str, device_type: str = "cpu", flags: Flags | None = None) -> Choice:
    """The precision a training runs in for `pam.precision` = requested."""
    if requested not in PRECISIONS:
        raise ValueError(f"precision {requested!r}: one of {', '.join(PRECISIONS)}")
    if requested == "fp32":
        return Choice("fp32", "fp32 as configured")
    native, why = native_bf16(device_type, flags)
    if requested == "auto":
        return Choice("bf16" if native else "fp32", f"auto: {why}")
    if native:
        return Choice("bf16", f"bf16 as configured; {why}")
    return Choice(
        "bf16",
        f"bf16 as configured, emulated: {why}; measured {EMULATED_SLOWDOWN} slower than fp32 "
        "(pam.precision: auto picks fp32 here)",
        slow=True,
    )


def for_inference(trained: str, device_type: str = "cpu", flags: Flags | None = None) -> Choice:
    """The precision a model trained in `trained` runs in here: as trained, except that a bf16
    model runs in fp32 where bf16 is not native (the same weights; other rounding)."""
    if trained != "bf16":
        return Choice("fp32", "fp32 as trained")
    native, why = native_bf16(device_type, flags)
    if native:
        return Choice("bf16", f"bf16 as trained; {why}")
    return Choice("fp32", f"trained in bf16, run in fp32: {why}")
