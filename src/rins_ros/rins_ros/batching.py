"""
Work per message done a batch at a time: the per-call costs of the core paid per batch.

A node that takes samples one message at a time (the IMU simulator, the navigator) spends
most of its time in the fixed cost of each call into the core (argument checks, small
arrays, a compiled kernel's entry), not in the arithmetic. :class:`SampleBatcher` collects
what came and runs the node's work once :data:`BATCH_SAMPLES` are waiting, or at the next
tick of a :data:`BATCH_PERIOD_S` wall-clock timer, whichever is first. The core
gives the same bits whatever the batching (its chunking tests), so only the latency
changes: by at most the period, a small fraction of a sample period at the rates the live
system runs in real time.

Batching pays only in a burst (a time source at full speed, messages back to back). A
sample that comes :data:`PACED_GAP_S` or more after the node went idle (the end of the
previous :meth:`SampleBatcher.added`, work included) is part of a paced stream and is worked
on at once: held for the timer, paced samples went out in clumps that a best-effort
subscriber's short queue (SensorDataQoS keeps 5) dropped. The gap is counted from the end
of the previous call, not its start: a node whose work on one sample takes longer than the
gap (both simulators at 100 Hz, --rate max) found every sample of a burst "paced" that way,
worked one at a time, and so stayed slow.
"""

from collections.abc import Callable
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

BATCH_SAMPLES = 64
"""Samples that start a batch at once (a burst from a time source at full speed)."""

BATCH_PERIOD_S = 0.002
"""Period of the timer that works on what waits: the longest wall time a sample waits."""

PACED_GAP_S = 0.0002
"""Wall time from the end of one sample's call to the next sample above which the stream is
paced, not a burst: a node takes the queued messages of a burst within tens of microseconds
of each other, a paced stream even at 4 kHz comes slower."""


class SampleBatcher:
    """
    Runs ``work`` for what has come: at ``size`` samples, or at the next ``period_s`` tick.

    Parameters
    ----------
    node : the node (its steady timer polls the period)
    work : the node's processing of everything added since the last call
    size, period_s, paced_gap_s : see :data:`BATCH_SAMPLES`, :data:`BATCH_PERIOD_S`,
        :data:`PACED_GAP_S`
    clock : wall clock in seconds (a test's own)
    """

    def __init__(self, node: Node, work: Callable[[], None], *, size: int = BATCH_SAMPLES,
                 period_s: float = BATCH_PERIOD_S, paced_gap_s: float = PACED_GAP_S,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._work = work
        self._size = size
        self._paced_gap_s = paced_gap_s
        self._clock = clock
        self._idle_since = -float('inf')
        self._count = 0
        # A steady wall-clock timer: with use_sim_time a ROS timer would follow /clock.
        self._timer = node.create_timer(period_s, self.flush,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def pending(self) -> int:
        """Samples added and not yet worked on."""
        return self._count

    def added(self, count: int = 1) -> None:
        """``count`` more samples wait; work at once when the batch is full or paced."""
        self._count += count
        paced = self._clock() - self._idle_since >= self._paced_gap_s
        if paced or self._count >= self._size:
            self.flush()
        # Idle from here: what comes sooner than the gap waited in the queue meanwhile.
        self._idle_since = self._clock()

    def flush(self) -> None:
        """Work on everything waiting now (nothing when nothing waits)."""
        if self._count:
            self._count = 0
            self._work()
