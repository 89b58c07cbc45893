"""The pipeline stages: items in order in another thread, failures raised in the caller."""

from collections.abc import Iterator
import os
import sys
import threading

import pytest

from rins_core.pipeline import BackgroundWorker, map_ahead, run_ahead


class InjectedError(RuntimeError):
    pass


def test_run_ahead_yields_in_order_computed_in_another_thread() -> None:
    def produce() -> Iterator[tuple[int, str]]:
        for i in range(200):
            yield i, threading.current_thread().name

    seen = list(run_ahead(produce(), name='producer', depth=2))
    assert [i for i, _ in seen] == list(range(200))
    assert {name for _, name in seen} == {'producer'}


def test_run_ahead_raises_the_producers_failure_at_its_item() -> None:
    def produce() -> Iterator[int]:
        yield 0
        yield 1
        raise InjectedError('at 2')

    got = []
    with pytest.raises(InjectedError, match='at 2'):
        for i in run_ahead(produce(), name='failing producer'):
            got.append(i)
    assert got == [0, 1]


def test_a_consumer_that_stops_stops_the_producer() -> None:
    made = []

    def produce() -> Iterator[int]:
        for i in range(10**9):
            made.append(i)
            yield i

    for i in run_ahead(produce(), name='endless producer', depth=1):
        if i == 5:
            break
    # The generator's close joined the thread: it made at most the depth and one more.
    assert not any(t.name == 'endless producer' for t in threading.enumerate())
    assert len(made) <= 5 + 1 + 2
    with pytest.raises(ValueError, match='depth'):
        next(run_ahead(iter([1]), name='x', depth=0))


def test_items_are_handled_in_order_in_another_thread() -> None:
    seen: list[tuple[int, str]] = []
    worker = BackgroundWorker(lambda i: seen.append((i, threading.current_thread().name)),
                              name='test worker', depth=3)
    for i in range(100):
        worker.put(i)
    worker.close()
    assert [i for i, _ in seen] == list(range(100))
    assert {name for _, name in seen} == {'test worker'}
    worker.close()  # twice is fine


def test_a_failure_is_raised_in_the_caller_and_the_rest_is_dropped() -> None:
    seen: list[int] = []

    def work(i: int) -> None:
        if i == 3:
            raise InjectedError('item 3')
        seen.append(i)

    worker = BackgroundWorker(work, name='failing worker', depth=1)
    with pytest.raises(InjectedError, match='item 3'):
        for i in range(1000):
            worker.put(i)
    with pytest.raises(InjectedError):
        worker.put(1000)  # and at every later put
    worker.close()  # raised by put already: stopping is quiet
    assert seen == [0, 1, 2]
    # A failure no put has seen is raised by close.
    late = BackgroundWorker(work, name='failing worker', depth=8)
    for i in range(4):
        late.put(i)
    with pytest.raises(InjectedError):
        late.close()


def test_map_ahead_gives_the_results_in_order_from_several_threads() -> None:
    def work(i: int) -> tuple[int, str]:
        return i * i, threading.current_thread().name

    seen = list(map_ahead(work, list(range(101)), name='squares', workers=3, depth=1))
    assert [v for v, _ in seen] == [i * i for i in range(101)]
    # Item i is worker i % 3's.
    assert [name for _, name in seen] == [f'squares {i % 3}' for i in range(101)]


def test_map_ahead_raises_a_failure_at_its_item_and_stops_its_threads() -> None:
    def work(i: int) -> int:
        if i == 7:
            raise InjectedError('at 7')
        return i

    got = []
    with pytest.raises(InjectedError, match='at 7'):
        for v in map_ahead(work, list(range(50)), name='failing map', workers=2):
            got.append(v)
    assert got == list(range(7))
    assert not any(t.name.startswith('failing map') for t in threading.enumerate())
    with pytest.raises(ValueError, match='workers = 0'):
        next(map_ahead(work, [1], name='none', workers=0))


@pytest.mark.skipif(not sys.platform.startswith('linux'), reason='per-thread nice is Linux')
def test_a_lowered_stage_runs_at_the_lower_priority_and_the_caller_keeps_its_own() -> None:
    def priority() -> int:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    caller = priority()
    if caller > 19 - 5:
        pytest.skip(f'the test runs at nice {caller}: no room to lower a thread by 5')

    def produce() -> Iterator[int]:
        for _ in range(3):
            yield priority()

    assert list(run_ahead(produce(), name='lowered', nice=5)) == [caller + 5] * 3
    assert set(map_ahead(lambda _: priority(), [0, 1, 2, 3], name='lowered', workers=2,
                         nice=5)) == {caller + 5}
    assert list(run_ahead(produce(), name='as the caller')) == [caller] * 3
    assert priority() == caller
