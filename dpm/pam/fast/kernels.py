"""Building, loading and calling the native kernels in native/: gates.c (the gate arithmetic,
fused.py) and frames.c (the frames' conv, frames.py), one shared library.

`make install` builds it (`python -m dpm.pam.fast`); a run only loads it, and builds it
only when its cache is gone. Built with the system C compiler (`cc`, or $CC), cached under
$DPM_CACHE or ~/.cache/dpm by a key over the sources, the flags, the compiler and the CPU (so the
nodes of a cluster never share a binary built for another CPU), written atomically (parallel jobs
may build at once) and called through ctypes: no torch headers, no extension build. On x86 the
flags target the build machine's vector units; elsewhere, or when those flags fail, a portable
set. Without a compiler `library()` is None after one logged warning, and every model runs the
plain cells (dpm/pam/cells.py).
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

log = logging.getLogger(__name__)

NATIVE = Path(__file__).with_name("native")
SOURCES = tuple(NATIVE / f for f in ("gates.c", "frames.c"))
HEADERS = (NATIVE / "bf16.h",)  # in the build key, not on the command line
# -ffast-math lets gcc call glibc's vectorised expf / tanhf (libmvec). The gate kernels have no
# reductions, and frames.c's dot products are explicit fused multiply-adds in tap order with the
# taps as the outer loop, so it reorders no sum (frames.c's bits are tested).
PORTABLE = ["-O3", "-ffast-math", "-fopenmp-simd"]

_lib: Any = None
_key: str | None = None
_tried = False


def flags() -> list[str]:
    """The compiler flags for this CPU (the first choice; build() falls back to PORTABLE). On
    x86 -march=native, or $DPM_NATIVE_ARCH (x86-64-v3: an AVX2 machine, dpm.hardware's ISA cap)."""
    if platform.machine().lower() not in ("x86_64", "amd64"):
        return PORTABLE
    arch = os.environ.get("DPM_NATIVE_ARCH", "native")
    return [*PORTABLE, f"-march={arch}", "-mprefer-vector-width=512"]


def _cpu_key() -> str:
    try:
        return next(
            line
            for line in Path("/proc/cpuinfo").read_text().splitlines()
            if line.startswith(("flags", "Features"))
        )
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def _cache() -> Path:
    return Path(os.environ.get("DPM_CACHE", Path.home() / ".cache" / "dpm")) / "kernels"


def _key_for(cc: str, version: str, flag_set: list[str]) -> str:
    parts = [source.read_bytes() for source in SOURCES + HEADERS]
    parts += [" ".join(flag_set).encode(), version.encode(), _cpu_key().encode()]
    return hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]


def build() -> tuple[Path, str]:
    """(the cached shared library, its key), compiled if missing; raises when it cannot be."""
    cc = os.environ.get("CC", "cc")
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True).stdout
    cache = _cache()
    errors = []
    for flag_set in dict.fromkeys((tuple(flags()), tuple(PORTABLE))):
        key = _key_for(cc, version, list(flag_set))
        lib = cache / f"kernels-{key}.so"
        if lib.exists():
            return lib, key
        cache.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=cache, prefix=".kernels-", suffix=".so")
        os.close(fd)
        try:
            cmd = [cc, *flag_set, "-fPIC", "-shared", "-o", tmp, *map(str, SOURCES), "-lm"]
            run = subprocess.run(cmd, capture_output=True, text=True)
            if run.returncode == 0:
                os.replace(tmp, lib)  # atomic: parallel jobs may build it at the same time
                return lib, key
            errors.append(run.stderr.strip()[:200])
            log.warning("native kernels: %s failed with %s; trying portable flags", cc, flag_set)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    raise subprocess.CalledProcessError(1, cc, stderr="; ".join(errors))


def library() -> Any:
    """The loaded kernel library, or None (no compiler, or no build succeeded)."""
    global _lib, _key, _tried
    if not _tried:
        _tried = True
        try:
            path, key = build()
            _lib, _key = ctypes.CDLL(str(path)), key
        except (OSError, subprocess.CalledProcessError) as err:
            detail = getattr(err, "stderr", "") or err
            names = ", ".join(source.name for source in SOURCES)
            log.warning(
                "dpm: could not build %s (%s); models run the plain cells (slower, same "
                "equations)",
                names,
                str(detail).strip()[:200],
            )
            _lib = None
    return _lib


def key() -> str | None:
    """The loaded library's build key (recorded in provenance), or None without one."""
    library()
    return _key


SUFFIX = {torch.float32: "f32", torch.bfloat16: "bf16"}


def usable(gx: Tensor) -> bool:
    """Whether the kernels take this tensor (CPU, fp32 or bf16, the library loaded)."""
    return gx.device.type == "cpu" and gx.dtype in SUFFIX and library() is not None


_functions: dict[str, Any] = {}  # symbol -> the library's function, argument types set


def call(name: str, dtype: torch.dtype, *args: Any) -> None:
    """The kernel `name`_f32/_bf16 on args: ints, tensors (their address), (tensor, offset in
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
            raise ValueError(f"kernel {symbol}: got a {t.dtype} tensor")
        cl = t.dim() == 4
        if not (t.is_contiguous(memory_format=torch.channels_last) if cl else t.is_contiguous()):
            raise ValueError(f"kernel {symbol}: a tensor of strides {t.stride()} is not rows")
        cargs.append(t.data_ptr() + offset * t.element_size())
    fn = _functions.get(symbol)
    if fn is None:  # argument types from the first call: ints are longs, the rest pointers
        fn = getattr(library(), symbol)
        fn.argtypes = [ctypes.c_long if isinstance(a, int) else ctypes.c_void_p for a in args]
        fn.restype = None
        _functions[symbol] = fn
    fn(*cargs)


def main() -> int:
    """`python -m dpm.pam.fast` (make install): build or find the library, say which."""
    logging.basicConfig(format="%(message)s", level=logging.INFO)
    if library() is None:
        print("dpm: native kernels not built: models will run the plain cells", file=sys.stderr)
        return 0  # a missing compiler is a slower install, not a failed one
    print(f"dpm: native kernels {key()} (cached in {_cache()})")
    return 0

