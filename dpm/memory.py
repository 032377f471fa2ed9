"""Process-wide allocator setting shared by every dpm stage.

Why: torch's CPU tensors come from malloc. glibc serves blocks above its mmap threshold with a
fresh mmap and gives them back on free, and it trims the heap's free top back to the OS; either
way the next step's activations (a quick PAM step allocates and frees blocks of 1-21 MB every
step) land on new pages, and the kernel zero-fills every 4 KiB page on first touch: thousands
of page faults a quick ConvLSTM training step.
Keeping freed blocks below 32 MB in the heap (glibc's largest allowed mmap threshold) and
never trimming it makes the steps reuse warm pages; the peak memory is what the process held
at its peak anyway. Other allocators / platforms: nothing to do, and nothing is done.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

# glibc's malloc.h parameter numbers
M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3
MMAP_THRESHOLD = 32 << 20  # glibc's maximum (HEAP_MAX_SIZE / 2 on 64-bit)
TRIM_THRESHOLD = 2**31 - 1  # an int: "never" for dpm's jobs


def keep_freed_memory() -> bool:
    """Ask glibc to keep freed blocks for reuse; True when it took both settings."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    except OSError:
        return False
    # mallopt returns 1 on success; fixing either value turns off glibc's dynamic adjustment
    return bool(libc.mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD)) and bool(
        libc.mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD)
    )
