"""Keep freed memory in the process for reuse (glibc), so that a run pays no fresh page faults.

Why: one default run allocates about 4.5 MB of arrays (the sampled reference and the records)
and frees the previous run's as many. With glibc's defaults a run reuses that memory as long as
its largest array (the records' one block, :func:`wmr_core.simulation._records`) is the largest
the process freed lately: glibc then serves it from the heap and keeps up to twice it of freed
heap. Where that heuristic does not hold (runs of very different lengths, other large arrays
freed in between), glibc returns the memory to the operating system, every run touches fresh
pages, and page faults are expensive in a virtual machine (``bench/bench_simulate.py`` and
``bench/bench_c_reference.py`` print a run's time both ways; docs/performance-history.md).

It is an explicit opt-in for the whole process: a library must not change its host's allocator
behind its back, so nothing in :mod:`wmr_core` calls :func:`keep_freed_memory` (not even
:func:`wmr_core.warm_up`). Whoever owns the process and runs many simulations calls it once: the
lab server (it re-simulates on every slider event), the benchmarks, a sweep, a library user.

The trim threshold is 32 MB, about ten runs' worth: enough that a run reuses the memory the last
one freed, small enough that every thread's heap hands back anything beyond it (the thresholds
compared, and the soak's memory with a larger one: docs/performance-history.md).
Outside glibc this is a no-op.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import platform

__all__ = ["keep_freed_memory", "release_freed_memory"]

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


def _glibc():
    """glibc through ctypes, or None elsewhere."""
    if platform.system() != "Linux" or platform.libc_ver()[0] != "glibc":
        return None
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
        libc.malloc_trim.argtypes = [ctypes.c_size_t]
        return libc
    except (OSError, AttributeError):
        return None


_LIBC = _glibc()


def keep_freed_memory(mmap_threshold: int = 64 * 2**20, trim_threshold: int = 32 * 2**20) -> bool:
    """Ask glibc to serve arrays below ``mmap_threshold`` from the heap and to keep up to
    ``trim_threshold`` bytes of freed heap for reuse. Returns True if glibc accepted both."""
    if _LIBC is None:
        return False
    return bool(_LIBC.mallopt(_M_MMAP_THRESHOLD, int(mmap_threshold))) and bool(
        _LIBC.mallopt(_M_TRIM_THRESHOLD, int(trim_threshold))
    )


def release_freed_memory() -> bool:
    """Hand every arena's free pages back to the system now (``malloc_trim``); True if any were."""
    return False if _LIBC is None else bool(_LIBC.malloc_trim(0))
