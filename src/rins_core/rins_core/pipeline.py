"""
Stages of a pipeline in threads of their own, beside the caller's (both cores on one run).

The compiled kernels release the GIL (:mod:`rins_core._jit`), and so do numpy's bulk
operations, its random generators and zstd: a stage in another thread takes the other
core's share while the caller computes. Each stage keeps the order of its items and runs
the same operations on them as the caller would, so the results are the same bits.

- :func:`run_ahead`: iterate a producer in a thread, a bounded number of items ahead of the
  consumer (the truth and errors of the next chunk while the caller navigates this one);
- :func:`map_ahead`: a function of independent items in several threads, in order (the
  truth, a function of the sample index alone, whose chunks need no state from the last);
- :class:`BackgroundWorker`: hand items to a consumer in a thread (a bag written while the
  run goes on).

A failure in a stage is raised in the caller, never lost.
"""

from collections.abc import Callable, Generator, Iterable, Sequence
import os
import queue
import sys
import threading
from typing import Any, TypeVar

T = TypeVar('T')
A = TypeVar('A')

_ITEM, _END, _ERROR = 'item', 'end', 'error'
_STOP = object()
_POLL_S = 0.05
"""How often a stage blocked on a full queue looks whether the consumer has gone."""


def lower_thread_priority(nice: int) -> None:
    """
    Lower the calling thread's scheduling priority by ``nice`` (Linux; elsewhere nothing).

    Linux keeps a nice value per thread, and raising one's own needs no privilege. Only
    this thread is affected, not the process (which ``os.setpriority`` would change on
    other systems, hence the check).
    """
    if nice > 0 and sys.platform.startswith('linux'):
        tid = threading.get_native_id()
        os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + nice)


def run_ahead(items: Iterable[T], *, name: str, depth: int = 1,
              nice: int = 0) -> Generator[T, None, None]:
    """
    The items of ``items``, computed in a thread at most ``depth`` items ahead of the caller.

    Parameters
    ----------
    items : the producer (an iterator whose work is done in the thread)
    name : the thread's name (for tracebacks and debuggers)
    depth : finished items that may wait for the caller (memory stays bounded)
    nice : how much lower the thread's priority is than the caller's
        (:func:`lower_thread_priority`): a stage that only has to stay ahead of a slower
        consumer, whose thread then gets a core whenever it can run

    Yields
    ------
    The items in order. An exception of the producer is raised here, at the item where it
    happened; a caller that stops early (breaks, or fails) stops the producer.
    """
    if depth < 1:
        raise ValueError(f'depth = {depth!r}: allowed: >= 1')
    handoff: queue.Queue[tuple[str, Any]] = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def put(entry: tuple[str, Any]) -> bool:
        while not stop.is_set():
            try:
                handoff.put(entry, timeout=_POLL_S)
                return True
            except queue.Full:
                continue
        return False

    def produce() -> None:
        lower_thread_priority(nice)
        iterator = iter(items)
        try:
            for item in iterator:
                if not put((_ITEM, item)):
                    return
        except BaseException as exc:  # noqa: BLE001 - handed to the caller
            put((_ERROR, exc))
            return
        finally:
            # A producer that is itself a pipeline (a generator over run_ahead) stops its
            # own stages here, in its thread, not whenever it is garbage collected.
            close = getattr(iterator, 'close', None)
            if close is not None:
                close()
        put((_END, None))

    thread = threading.Thread(target=produce, name=name, daemon=True)
    thread.start()
    try:
        while True:
            kind, value = handoff.get()
            if kind == _END:
                return
            if kind == _ERROR:
                raise value
            yield value
    finally:
        stop.set()
        thread.join()


def map_ahead(function: Callable[[A], T], items: Sequence[A], *, name: str, workers: int = 2,
              depth: int = 1, nice: int = 0) -> Generator[T, None, None]:
    """
    ``function(item)`` of every item, computed in ``workers`` threads ahead of the caller.

    Worker ``w`` computes items ``w, w + workers, ...`` (each a :func:`run_ahead` of its
    share), so the threads share a stage that one thread alone would make the slowest of a
    pipeline; the caller gets the results in order. For items that need nothing of each
    other: the results are those of calling ``function`` on each in turn.

    Parameters
    ----------
    function : the work on one item (run in the threads; it must not change shared state)
    items : the items, in the order of the results
    name : the threads' name (worker ``w`` is ``name`` and `` w``)
    workers : threads (>= 1)
    depth : finished items per thread that may wait for the caller
    nice : as :func:`run_ahead`

    Yields
    ------
    ``function(items[i])`` for i in order. A failure is raised here at its item; a caller
    that stops early stops every thread.
    """
    if workers < 1:
        raise ValueError(f'workers = {workers!r}: allowed: >= 1')
    streams = [run_ahead((function(item) for item in items[w::workers]),
                         name=f'{name} {w}' if workers > 1 else name, depth=depth,
                         nice=nice)
               for w in range(workers)]
    try:
        for i in range(len(items)):
            yield next(streams[i % workers])
    finally:
        for stream in streams:
            stream.close()


class BackgroundWorker:
    """
    Calls ``function(item)`` for every item :meth:`put`, in order, in a thread of its own.

    The caller hands items over with :meth:`put` and goes on. A bounded queue keeps the
    caller at most ``depth`` items ahead (memory stays bounded). An exception in the worker
    stops it; it is raised in the caller at every later ``put`` and at :meth:`close`
    (unless a ``put`` raised it already), so nothing fails silently.

    Parameters
    ----------
    function : what to do with an item
    name : the thread's name (for tracebacks and debuggers)
    depth : items the caller may be ahead of the worker
    """

    def __init__(self, function: Callable[[Any], None], *, name: str, depth: int = 2) -> None:
        self._function = function
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._reported = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self._error is not None:
                continue  # after a failure: drain, so that the caller never blocks
            try:
                self._function(item)
            except BaseException as exc:  # noqa: BLE001 - handed to the caller
                self._error = exc

    def _raise(self, *, once: bool) -> None:
        if self._error is not None and not (once and self._reported):
            self._reported = True
            raise self._error

    def put(self, item: Any) -> None:
        """Queue an item (waits while the worker is ``depth`` behind); raise its failure."""
        self._raise(once=False)
        self._queue.put(item)

    def close(self) -> None:
        """
        Finish every queued item and stop the thread; raise a failure of the worker.

        A failure :meth:`put` has raised already is not raised again (``close`` in a
        ``finally`` would only repeat it).
        """
        if not self._closed:
            self._closed = True
            self._queue.put(_STOP)
            self._thread.join()
        self._raise(once=True)
