"""
A run's error summary reduced chunk by chunk, bit for bit that of its whole error series.

A 72 h run at 1 Hz output has 13 error series of 259 200 values (27 MB); a process that
steps twenty seeds on one truth would hold half a gigabyte of them only to take each one's
final, largest and RMS value at the end. :class:`ReducedErrors` takes them as the chunks
come and keeps a few hundred numbers per series instead, with results equal to
:meth:`~rins_core.nav_errors.ErrorSeries.summary` of the joined series:

- the final value and the signed largest-magnitude value (the first one, as ``np.argmax``)
  are exact in any order;
- numpy's sum over the rows of an ``(M, 3)`` array adds the rows one after the other, which
  a running sum repeats exactly;
- its sum of an ``(M,)`` array is pairwise (blocks of at most 128 values, each summed in 8
  interleaved partial sums, combined along a halving tree whose shape depends on ``M``
  only): :class:`PairwiseSum` sums each block as soon as its values are in and combines the
  blocks along the same tree at the end. The tree needs ``M`` in advance.

The tests compare every figure with numpy's for many lengths (the tree is numpy's
implementation, not its documented contract: a numpy upgrade that changed it would fail
them, never pass silently).
"""

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rins_core._jit import jit
from rins_core.nav_errors import ErrorFigure, ErrorSeries, ErrorSummary

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

PAIRWISE_BLOCK = 128
"""numpy's pairwise summation sums blocks of at most this many values directly."""
PAIRWISE_LANES = 8
"""Partial sums a block keeps (every 8th value in each); halving splits are multiples."""


def pairwise_blocks(n: int) -> IntArray:
    """The lengths of the blocks numpy's pairwise sum of ``n`` values sums directly, in order."""
    if n < 0:
        raise ValueError(f'n = {n!r}: allowed: >= 0')
    lengths: list[int] = []
    todo = [n]
    while todo:
        m = todo.pop()
        if m <= PAIRWISE_BLOCK:
            lengths.append(m)
            continue
        half = m // 2
        half -= half % PAIRWISE_LANES
        todo.extend((m - half, half))  # the left half is taken first
    return np.array(lengths, dtype=np.int64)


def _combine(n: int, sums: Iterator[float]) -> float:
    """The blocks' sums of ``n`` values added along numpy's halving tree."""
    if n <= PAIRWISE_BLOCK:
        return next(sums)
    half = n // 2
    half -= half % PAIRWISE_LANES
    left = _combine(half, sums)
    return left + _combine(n - half, sums)


@jit
def _block_sums(values: Array, lengths: IntArray) -> Array:
    """
    The direct sum of each block as numpy does it, per column.

    ``values`` (L, k) holds the blocks one after the other; returns (blocks, k).
    """
    out = np.empty((lengths.shape[0], values.shape[1]))
    for c in range(values.shape[1]):
        start = 0
        for b in range(lengths.shape[0]):
            n = lengths[b]
            a = values[start:start + n, c]
            if n < 8:
                res = 0.0
                for i in range(n):
                    res += a[i]
            else:
                r0, r1, r2, r3 = a[0], a[1], a[2], a[3]
                r4, r5, r6, r7 = a[4], a[5], a[6], a[7]
                i = 8
                while i < n - n % 8:
                    r0 += a[i]
                    r1 += a[i + 1]
                    r2 += a[i + 2]
                    r3 += a[i + 3]
                    r4 += a[i + 4]
                    r5 += a[i + 5]
                    r6 += a[i + 6]
                    r7 += a[i + 7]
                    i += 8
                res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
                while i < n:
                    res += a[i]
                    i += 1
            out[b, c] = res
            start += n
    return out


class PairwiseSum:
    """
    Per column, numpy's sum of ``n`` rows given in pieces, bit for bit, keeping one block.

    Each column is summed as numpy sums an ``(n,)`` array (pairwise).

    Parameters
    ----------
    n : how many rows will be given in all
    columns : values per row
    """

    def __init__(self, n: int, columns: int = 1) -> None:
        self.n = n
        self._lengths = pairwise_blocks(n)
        self._ends = np.cumsum(self._lengths)
        self._done = 0  # blocks summed
        self._sums: list[Array] = []
        self._pending: Array = np.empty((0, columns))
        self._given = 0

    def add(self, values: Array) -> None:
        """The next rows ((L, columns), or (L,) for one column), in order."""
        rows = values[:, None] if values.ndim == 1 else values
        given = self._given + rows.shape[0]
        if given > self.n:
            raise ValueError(f'{given} values given to a sum of {self.n}')
        start = self._given - self._pending.shape[0]  # the index of pending[0]
        pending = np.concatenate([self._pending, rows]) if self._pending.size else rows
        complete = int(np.searchsorted(self._ends, given, side='right'))
        if complete > self._done:
            used = int(self._ends[complete - 1]) - start
            self._sums.append(_block_sums(np.ascontiguousarray(pending[:used]),
                                          self._lengths[self._done:complete]))
            pending = pending[used:]
            self._done = complete
        self._pending = pending.copy()
        self._given = given

    def totals(self) -> Array:
        """The sum of each column, once all ``n`` rows are in."""
        if self._given != self.n:
            raise ValueError(f'{self._given} of the {self.n} values of the sum given')
        columns = self._pending.shape[1]
        if self.n == 0:
            return np.zeros(columns)
        sums = np.concatenate(self._sums)
        return np.array([_combine(self.n, iter(sums[:, c].tolist()))
                         for c in range(columns)])

    def total(self) -> float:
        """The sum of a one-column sum."""
        return float(self.totals()[0])


@jit
def _rows_reduce(x: Array, squares: Array, sequential: int, row_sums: Array,
                 largest_abs: Array, largest: Array) -> None:
    """
    Largest magnitudes per column (the first of equal ones) and running row sums.

    ``row_sums`` (of the first ``sequential`` columns of ``squares``) adds the rows in
    order, as numpy's sum over the rows of an ``(M, k)`` array does. A NaN is never the
    largest (a run whose solution is not finite fails before its errors are taken).
    """
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            a = abs(x[i, j])
            if a > largest_abs[j]:
                largest_abs[j] = a
                largest[j] = x[i, j]
        for j in range(sequential):
            row_sums[j] += squares[i, j]


@dataclass(frozen=True)
class ReducedSeries:
    """
    What a run keeps of its error series: the summary and a few samples of them.

    Attributes
    ----------
    summary : ErrorSummary, bit for bit ``ErrorSeries.summary()`` of the whole series
    horizontal_velocity_rms : float, m/s, ``sqrt(mean(vE^2 + vN^2))`` (numpy's sum)
    outputs : int, number of output times
    time : (K,) array, s, the kept output times
    lat_nmi, lon_nmi : (K,) arrays, the latitude and longitude errors at them
    """

    summary: ErrorSummary
    horizontal_velocity_rms: float
    outputs: int
    time: Array
    lat_nmi: Array
    lon_nmi: Array



# Columns of the matrix a chunk's errors are reduced as: the (M, 3) series first (numpy
# sums their rows in order), then the (M,) ones (pairwise sums).
_VECTORS = ('attitude', 'velocity')
_SCALARS = ('heading', 'pitch', 'roll', 'lat_nmi', 'lon_nmi')
_SEQUENTIAL = 3 * len(_VECTORS)
_VELOCITY_E = 3
_COLUMNS = _SEQUENTIAL + len(_SCALARS)


class ReducedErrors:
    """
    A run's error series reduced as its chunks come (:class:`ReducedSeries` at the end).

    Parameters
    ----------
    outputs : the number of output times the run will have (the pairwise tree's length)
    keep : ``keep(outputs, dt)`` the output indices whose time and latitude and longitude
        errors to keep, ``dt`` the difference of the first two output times (called once
        two outputs are in)
    """

    def __init__(self, outputs: int, keep: Callable[[int, float], IntArray]) -> None:
        self.outputs = outputs
        self._keep = keep
        # The (M,) series and the horizontal velocity's squares, pairwise.
        self._pairwise = PairwiseSum(outputs, len(_SCALARS) + 1)
        self._row_sums = np.zeros(_SEQUENTIAL)
        self._largest_abs = np.full(_COLUMNS, -1.0)
        self._largest = np.zeros(_COLUMNS)
        self._final: Array | None = None
        self._kept: IntArray | None = None
        self._seen = 0
        self._head: list[tuple[Array, Array, Array]] = []
        self._time: list[Array] = []
        self._lat: list[Array] = []
        self._lon: list[Array] = []

    def add(self, time: Array, errors: ErrorSeries) -> None:
        """The next chunk's output times and errors."""
        m = time.shape[0]
        if m == 0:
            return
        x = np.column_stack([getattr(errors, n) for n in (*_VECTORS, *_SCALARS)])
        squares = x * x
        # np.sum(v * v, axis=1) of (vE, vN): one addition per row, the same one.
        horizontal = squares[:, _VELOCITY_E] + squares[:, _VELOCITY_E + 1]
        self._pairwise.add(np.column_stack([squares[:, _SEQUENTIAL:], horizontal]))
        _rows_reduce(x, squares, _SEQUENTIAL, self._row_sums, self._largest_abs,
                     self._largest)
        self._final = x[-1].copy()
        if self._kept is None:
            # The rule needs the first two output times; until then the outputs wait.
            self._head.append((time, errors.lat_nmi, errors.lon_nmi))
            head = sum(t.shape[0] for t, _, _ in self._head)
            if head < min(2, self.outputs):
                return
            time, lat, lon = (np.concatenate(parts) for parts in zip(*self._head,
                                                                      strict=True))
            self._head.clear()
            dt = float(time[1] - time[0]) if self.outputs > 1 else 1.0
            self._kept = np.asarray(self._keep(self.outputs, dt), dtype=np.int64)
            m = time.shape[0]
        else:
            lat, lon = errors.lat_nmi, errors.lon_nmi
        lo, hi = np.searchsorted(self._kept, [self._seen, self._seen + m])
        local = self._kept[lo:hi] - self._seen
        self._time.append(time[local])
        self._lat.append(lat[local])
        self._lon.append(lon[local])
        self._seen += m

    def result(self) -> ReducedSeries:
        """The reduced series, once all ``outputs`` are in."""
        if self._head or self._seen != self.outputs or self._final is None:
            given = self._seen + sum(t.shape[0] for t, _, _ in self._head)
            raise ValueError(f'{given} of the {self.outputs} outputs of the run given')
        n = self.outputs
        sums = self._pairwise.totals()
        rms_vectors = np.sqrt(self._row_sums / n)
        figures: dict[str, ErrorFigure] = {}
        for i, name in enumerate(_VECTORS):
            part = slice(3 * i, 3 * i + 3)
            figures[name] = ErrorFigure(final=self._final[part].copy(),
                                        max=self._largest[part].copy(),
                                        rms=rms_vectors[part].copy())
        for i, name in enumerate(_SCALARS):
            column = _SEQUENTIAL + i
            # As np.mean and np.sqrt of an (M,) array give them: float64 scalars.
            figures[name] = ErrorFigure(final=self._final[column],
                                        max=np.asarray(self._largest[column]),
                                        rms=np.sqrt(sums[i] / np.float64(n)))
        return ReducedSeries(
            summary=ErrorSummary(**figures),
            horizontal_velocity_rms=float(np.sqrt(sums[-1] / np.float64(n))),
            outputs=n, time=np.concatenate(self._time),
            lat_nmi=np.concatenate(self._lat), lon_nmi=np.concatenate(self._lon))
