"""Keep glibc from returning large freed blocks to the OS on every step.

Each step allocates and frees a few tensors of ``B * N * H * W`` floats. glibc serves blocks
over ``M_MMAP_THRESHOLD`` with ``mmap`` and unmaps them on free, so every step pays for fresh,
zeroed pages. Turning ``mmap`` off for the heap and raising the trim threshold keeps those
pages mapped; ``benchmarks/env_throughput.py`` measures the gain (it sets
``COVRL_NO_MALLOC_TUNING=1`` in a child process to get the untuned baseline). A no-op off glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4


@functools.cache
def keep_freed_memory() -> bool:
    """Tune glibc's malloc once per process; True if it took effect."""
    if os.environ.get("COVRL_NO_MALLOC_TUNING") == "1":
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, 2**31 - 1))
