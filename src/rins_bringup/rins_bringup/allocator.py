"""
glibc's allocator settings for the processes of the batch commands.

A run works in chunks whose temporaries are arrays of a few MB. glibc maps a block above its
mmap threshold (128 KiB at first, raised by each mapped block freed, but pinned there by a
trim threshold set in the environment, as Dask does for its workers) straight from the
kernel and hands it back when freed, so every chunk's arrays were page-faulted in again: on
these machines, where a fault costs about 2 microseconds, that is measurable (a 24 h
``rins simulate --no-bag``: 129 000 minor faults and 0.35 s of system time, against 51 000
and 0.21 s with these settings). With them, freed chunks are reused from the heap, and at
most :data:`TRIM_THRESHOLD` bytes of it are kept unreturned per arena; :data:`ARENA_MAX`
arenas keep the threads of a run from holding a heap each (``rins compare``, two mountings
in four threads: peak 424 MiB with an arena per thread, 374 MiB before and with two).
"""

import ctypes
import ctypes.util

MMAP_THRESHOLD = 32 * 2**20
"""Blocks from this size on are mapped from the kernel; smaller ones come from the heap."""
TRIM_THRESHOLD = 64 * 2**20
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
