"""
glibc's allocator settings for ``rins simulate`` and the sweep's workers (one run a process).

A run works in chunks whose temporaries are arrays of a few MB. glibc maps a block above its
mmap threshold (128 KiB at first, raised by each mapped block freed, but pinned there by a
trim threshold set in the environment, as Dask does for its workers) straight from the
kernel and hands it back when freed, and trims its heaps as soon as their top is free, so a
chunk's arrays were page-faulted in again chunk after chunk: a 72 h ``rins simulate`` with
its bag had 332 000 minor faults and 0.58 s of system time, against 63 000 and 0.32 s with
these settings (quiet machine). With them, freed chunks are reused from the heap; at most
:data:`TRIM_THRESHOLD` bytes of a heap's top are kept unreturned, and :data:`ARENA_MAX`
heaps serve all threads, so the memory kept stays small (peak 316 against 305 MiB for that
run, ``rins compare`` 394 against 368 MiB; with thresholds of 32 MiB and 64 MiB,
411 MiB).
"""

import ctypes
import ctypes.util

MMAP_THRESHOLD = 8 * 2**20
"""Blocks from this size on are mapped from the kernel; smaller ones come from the heap."""
TRIM_THRESHOLD = 16 * 2**20
"""Free memory at a heap's top beyond this is returned to the kernel."""
ARENA_MAX = 2
"""Heaps the threads share (glibc's default: eight per core)."""
ENVIRONMENT = {'MALLOC_MMAP_THRESHOLD_': str(MMAP_THRESHOLD),
               'MALLOC_TRIM_THRESHOLD_': str(TRIM_THRESHOLD),
               'MALLOC_ARENA_MAX': str(ARENA_MAX)}
"""The same settings for a process about to start (glibc reads them at its start)."""

_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3
_M_ARENA_MAX = -8
"""mallopt(3) parameters (malloc.h)."""


def reuse_freed_chunks() -> bool:
    """
    Apply the settings to this process (from now on); False where the C library is not glibc.

    Call it before the work starts: blocks mapped earlier are handed back as before.
    """
    name = ctypes.util.find_library('c')
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
    mallopt.restype = ctypes.c_int
    return all([mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1,
                mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1,
                mallopt(_M_ARENA_MAX, ARENA_MAX) == 1])
