"""Building and calling dpm/pam/gates.c, the fused gate kernels (issue 6; used by fused.py),
dpm/pam/frames.c, the frames' conv (frames.py), and dpm/pam/patches.c, the small maps' conv
patches (hidden.py): one library.

Built once per machine with the system C compiler (`cc`, or $CC; -O3 -march=native; about a
second), cached under $DPM_CACHE or ~/.cache/dpm keyed by the source, the flags, the compiler and
the CPU (so a cluster's different nodes never share a binary built for another CPU), written
atomically (parallel jobs may build at once), and called through ctypes: no torch headers, so
no minute-long extension build and nothing to install. Without a compiler `library()` is None
after one line on stderr, and the cells use torch ops (dpm/pam/cells.py); DPM_FUSED=0 does the
same on purpose (benchmarks, A/B checks).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

SOURCES = tuple(Path(__file__).with_name(f) for f in ("gates.c", "frames.c", "patches.c"))
HEADERS = (Path(__file__).with_name("bf16.h"),)  # in the build key, not on the command line
FLAGS = ["-O3", "-march=native", "-ffast-math", "-fopenmp-simd", "-mprefer-vector-width=512"]
# -ffast-math lets gcc call glibc's vectorised expf / tanhf (libmvec). The gate kernels have
# no reductions, and frames.c's dot products are explicit fused multiply-adds in tap order with
# the taps as the outer loop, so it changes no order of any sum (frames.c's bits are tested).

_lib: Any = None
_tried = False


def _cpu_key() -> str:
    try:
        flags = next(
            line
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith("flags")
        )
    except (OSError, StopIteration):
        flags = platform.processor()
    return flags


def build() -> Path:
    """The cached shared library for this source, compiler and CPU (compiled if missing)."""
    cc = os.environ.get("CC", "cc")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout
    key = hashlib.sha256(
        b"\0".join(
            [
                *(source.read_bytes() for source in SOURCES + HEADERS),
                " ".join(FLAGS).encode(),
                version.encode(),
                _cpu_key().encode(),
            ]
        )
    ).hexdigest()[:16]
    cache = Path(os.environ.get("DPM_CACHE", Path.home() / ".cache" / "dpm")) / "kernels"
    lib = cache / f"gates-{key}.so"
    if lib.exists():
        return lib
    cache.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=cache, prefix=".gates-", suffix=".so")
    os.close(fd)
    try:
        cmd = [cc, *FLAGS, "-fPIC", "-shared", "-o", tmp, *map(str, SOURCES), "-lm"]
        subprocess.run(cmd, capture_output=True, text=True, check=True)
        os.replace(tmp, lib)  # atomic: parallel jobs may build it at the same time
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def library() -> Any:
    """The loaded kernel library, or None (no compiler, or DPM_FUSED=0)."""
    global _lib, _tried
    if os.environ.get("DPM_FUSED", "1") == "0":
        return None
    if not _tried:
        _tried = True
        try:
            _lib = ctypes.CDLL(str(build()))
        except (OSError, subprocess.CalledProcessError, FileNotFoundError) as err:
            detail = getattr(err, "stderr", "") or err
            names = ", ".join(source.name for source in SOURCES)
            print(
                f"dpm: could not build {names} ({str(detail).strip()[:200]}); "
                "using torch ops for the gate arithmetic and the frames' conv (slower, same "
                "equations)",
                file=sys.stderr,
            )
            _lib = None
    return _lib


SUFFIX = {torch.float32: "f32", torch.bfloat16: "bf16"}


def usable(gx: Tensor) -> bool:
    """Whether the fused kernels take this conv output (CPU, fp32 or bf16)."""
    return gx.device.type == "cpu" and gx.dtype in SUFFIX and library() is not None


_functions: dict[str, Any] = {}  # symbol -> the library's function, argument types set


def call(name: str, dtype: torch.dtype, *args: Any) -> None:
    """gates.c's `name`_f32/_bf16 on args: ints, tensors (their address), (tensor, offset in
    elements) or None (NULL). A tensor must be laid out as the kernel reads it: a contiguous
    [M, K] or an [N, K, H, W] in channels_last memory (both: rows of K). `args` references
    every tensor until the call returns, so a temporary passed in (e.g. `dense(x)`) is not
    freed between taking its address and the call."""
    symbol = f"{name}_{SUFFIX[dtype]}"
    cargs = []
    for arg in args:
        if arg is None or isinstance(arg, int):
            cargs.append(arg)
            continue
        t, offset = arg if isinstance(arg, tuple) else (arg, 0)
        if t.dtype not in (torch.float32, dtype):  # a wrong width would read past the end
            raise ValueError(f"gates {symbol}: got a {t.dtype} tensor")
        cl = t.dim() == 4
        if not (t.is_contiguous(memory_format=torch.channels_last) if cl else t.is_contiguous()):
            raise ValueError(f"gates {symbol}: a tensor of strides {t.stride()} is not rows")
        cargs.append(t.data_ptr() + offset * t.element_size())
    fn = _functions.get(symbol)
    if fn is None:  # argument types from the first call: ints are longs, the rest pointers
        fn = getattr(library(), symbol)
        fn.argtypes = [ctypes.c_long if isinstance(a, int) else ctypes.c_void_p for a in args]
        fn.restype = None
        _functions[symbol] = fn
    fn(*cargs)
