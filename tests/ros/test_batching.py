"""The sample batcher: a burst is worked on a batch at a time, a paced stream at once."""

from collections.abc import Callable
from typing import Any

from rins_ros.batching import SampleBatcher


class FakeNode:
    """Just the timer a batcher makes (never fired here: the tests call flush)."""

    def create_timer(self, period_s: float, callback: Callable[[], None], **_: Any) -> None:
        self.timer = (period_s, callback)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def batcher(works: list[int], clock: FakeClock) -> tuple[SampleBatcher, list[int]]:
    """A batcher whose work records how many samples each call took."""
    counts: list[int] = []

    def work() -> None:
        counts.append(len(works) - sum(counts))

    return SampleBatcher(FakeNode(), work, size=8, period_s=0.002, paced_gap_s=0.0002,
                         clock=clock), counts  # type: ignore[arg-type]


def test_a_burst_is_worked_on_in_batches_and_the_rest_at_the_tick() -> None:
    clock, works = FakeClock(), []
    b, counts = batcher(works, clock)
    works.append(0)
    b.added()  # the first after a pause: at once
    for i in range(19):
        clock.now += 20e-6  # back to back, as a node takes a burst
        works.append(i)
        b.added()
    assert counts == [1, 8, 8] and b.pending == 3
    b.flush()  # the timer's tick
    assert counts == [1, 8, 8, 3] and b.pending == 0
    b.flush()  # nothing waits: no work
    assert counts == [1, 8, 8, 3]


def test_a_paced_stream_is_worked_on_sample_by_sample() -> None:
    clock, works = FakeClock(), []
    b, counts = batcher(works, clock)
    for i in range(10):
        clock.now += 0.002  # 500 Hz paced (a 100 Hz run at 5x real time)
        works.append(i)
        b.added()
    assert counts == [1] * 10 and b.pending == 0


def test_a_burst_stays_batched_when_the_work_takes_longer_than_the_gap() -> None:
    clock, works = FakeClock(), []
    counts: list[int] = []

    def work() -> None:
        counts.append(len(works) - sum(counts))
        clock.now += 1e-3 * counts[-1]  # 1 ms of work per sample, far above the gap

    b = SampleBatcher(FakeNode(), work, size=8, period_s=0.002, paced_gap_s=0.0002,
                      clock=clock)  # type: ignore[arg-type]
    for i in range(17):
        clock.now += 20e-6  # queued meanwhile: taken back to back after the work
        works.append(i)
        b.added()
    # Measured from the start of the previous call, every gap would exceed 1 ms: one at a
    # time, 17 calls.
    assert counts == [1, 8, 8] and b.pending == 0
