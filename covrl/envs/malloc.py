"""Keep glibc from returning large freed blocks to the OS on every step.

Each step allocates and frees a few tensors of ``B * N * H * W`` floats. glibc serves a block
over its mmap threshold with ``mmap`` and unmaps it on free, so every step pays for fresh,
zeroed pages. The threshold rises by itself to the largest block freed so far, but not above
:data:`MMAP_THRESHOLD_MAX`, so only maps of at least that size pay on every step; for them
:func:`keep_freed_memory` turns ``mmap`` off for the heap and raises the trim threshold, which
keeps those pages mapped. Freed memory then stays with the process, which raises its peak
resident memory a little. Training tunes at any ``B`` (:func:`covrl.runs.start`): its update
copies blocks of tens of MB (minibatches, the value passes' inputs) that glibc would otherwise
map and unmap each time, 12-18% of a paper-recipe iteration at ``B = 10``
(``docs/performance.md``, "Memory"); a small evaluation is left to glibc.
``benchmarks/env_throughput.py`` measures the gain (it sets ``COVRL_NO_MALLOC_TUNING=1`` in a
child process to get the untuned baseline). A no-op off glibc.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools
import os

M_TRIM_THRESHOLD = -1
M_MMAP_MAX = -4
MMAP_THRESHOLD_MAX = 32 * 2**20  # glibc's DEFAULT_MMAP_THRESHOLD_MAX on 64-bit


def map_bytes(num_envs: int, n_agents: int, grid_size) -> int:
    """Bytes of one float32 map of the step, ``[B, N, H, W]``."""
    w, h = grid_size
    return 4 * num_envs * n_agents * w * h


def keep_freed_memory(step_map_bytes: int | None = None) -> bool:
    """Tune glibc's malloc (once per process) if one map of the step is at least
    :data:`MMAP_THRESHOLD_MAX` bytes, or unconditionally with None; True if it took effect."""
    if step_map_bytes is not None and step_map_bytes < MMAP_THRESHOLD_MAX:
        return False
    return _tune()


@functools.cache
def _tune() -> bool:
    if os.environ.get("COVRL_NO_MALLOC_TUNING") == "1":
        return False
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(M_MMAP_MAX, 0)) and bool(mallopt(M_TRIM_THRESHOLD, 2**31 - 1))
