"""
Typed wrapper around numba's ``njit``, so compiled kernels keep their signatures for mypy.

Kernels are compiled on first use and cached on disk next to the source (``cache=True``),
so later processes load them in milliseconds. The cache of a kernel is invalidated by a change
of its own file only: a kernel that calls another module's kernel (the strapdown calling the
interval sums of ``_filter_kernels``) keeps the old callee compiled into it. After editing a
callee, delete ``src/*/*/__pycache__/*.nbi`` and ``*.nbc`` (or touch the caller's file); a fresh
clone compiles everything. They release the GIL while they run
(``nogil=True``), so threads running kernels (a run's truth beside its navigation, two
mountings side by side) use several cores in one process; a kernel touches only the arrays
it is given, and the callers give each thread its own.
"""

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar('F', bound=Callable[..., Any])


def jit(function: F) -> F:
    """
    Compile ``function`` in nopython mode with on-disk caching.

    ``fastmath`` stays off: reassociation would change results in the last bits between
    call sites, and bit-identical results across runs are promised.
    """
    return cast(F, numba.njit(cache=True, nogil=True)(function))


def jit_inline(function: F) -> F:
    """
    :func:`jit`, and inlined into every compiled caller by numba itself.

    For a stage that LLVM's cost model would leave as a call in a per-sample loop. Only for
    functions of numbers and tuples: an array argument would be reference-counted at every
    inlined call.
    """
    return cast(F, numba.njit(cache=True, nogil=True, inline='always')(function))
