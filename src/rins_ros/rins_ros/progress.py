"""
Back-pressure for simulated time: consumers report how far they are, the time source waits.

Each consumer (the IMU simulator, the navigator, the recorder) publishes on
:data:`rins_ros.topics.PROGRESS` a ``std_msgs/Header`` with its name in ``frame_id`` and the
stamp of the last sample it has completely processed. The time source (the turntable) publishes a
sample only while it is at most a window of samples ahead of the slowest consumer, so in
``max`` mode the pipeline runs as fast as its slowest member and nothing is ever dropped.
"""

from collections.abc import Callable, Iterable
import time

from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Header

from rins_ros.ros_conversions import time_from_ns
from rins_ros.topics import PROGRESS, PROGRESS_MONITOR_QOS, PROGRESS_QOS

REPORT_INTERVAL_S = 0.02
"""Most one consumer reports per wall second is 1 / this."""

STARTUP_GRACE_S = 60.0
"""Extra wall time a consumer has for its first sample before it counts as stalled."""

READY_NS = -1_000_000_000
"""Reported stamp meaning "listening, nothing processed yet" (sec = -1)."""

FIRST_SAMPLE_NS = 0
"""Stamp of the time source's first sample (joint state 0). It only starts a consumer: the
first one it computes is the next, when it may still be loading or compiling its kernels."""


def full_name(node: Node) -> str:
    """A node's name as consumers are named: with its namespace, without a leading slash."""
    return node.get_fully_qualified_name().lstrip('/')


class ProgressReporter:
    """
    Publishes ``name``'s progress (the stamp of the last sample it finished).

    It first announces readiness (:data:`READY_NS`) once every subscription of the node has
    a matched publisher and ``ready_check`` (if given) holds, so the time source can wait
    for its consumers by name rather than by subscriber count (which any bystander, such as
    a visualiser, would inflate). The check runs on a steady wall-clock timer: with
    ``use_sim_time`` a ROS timer would wait for a /clock that has not started yet.

    Subscriptions on ``optional_topics`` (inputs that may never have a publisher, such as
    the navigator's aiding topics) are not waited for: a consumer waiting for them would
    never announce itself, and the time source would never start.
    """

    def __init__(self, node: Node, name: str,
                 ready_check: Callable[[], bool] | None = None,
                 optional_topics: Iterable[str] = ()) -> None:
        self._node = node
        self._name = name
        self._ready_check = ready_check
        self._optional = {node.resolve_topic_name(t) for t in optional_topics}
        self._pub = node.create_publisher(Header, PROGRESS.name, PROGRESS_QOS)
        self._reported = False
        self._pending: int | None = None
        self._last_sent = 0.0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = node.create_timer(0.05, self._announce_when_ready, clock=steady)
        # Reports are throttled (see report); this flushes the last one.
        self._flush_timer = node.create_timer(REPORT_INTERVAL_S, self._flush, clock=steady)

    def _announce_when_ready(self) -> None:
        if self._ready_check is not None and not self._ready_check():
            return
        subscriptions = [s for s in self._node.subscriptions
                         if s.topic_name != PROGRESS.name and s.topic_name not in self._optional]
        if all(s.get_publisher_count() > 0 for s in subscriptions):
            self._timer.cancel()
            if not self._reported:
                self._pub.publish(Header(stamp=Time(sec=-1, nanosec=0), frame_id=self._name))

    def report(self, stamp_ns: int) -> None:
        """
        Tell the time source that every sample up to ``stamp_ns`` is done.

        At most one report per :data:`REPORT_INTERVAL_S` of wall time goes out; a newer
        stamp waits for the flush timer. The time source only needs to know roughly how far
        each consumer is (its window is hundreds of samples), and a report per sample from
        every consumer would cost it more than the samples themselves.
        """
        self._reported = True
        self._pending = stamp_ns
        if time.monotonic() - self._last_sent >= REPORT_INTERVAL_S:
            self._flush()

    def _flush(self) -> None:
        if self._pending is not None:
            self._pub.publish(Header(stamp=time_from_ns(self._pending), frame_id=self._name))
            self._pending = None
            self._last_sent = time.monotonic()


class ProgressMonitor:
    """
    Tracks the progress reported by the named consumers.

    Parameters
    ----------
    node : the time source's node
    consumers : names whose reports count; an empty list means no back-pressure
    """

    def __init__(self, node: Node, consumers: Iterable[str]) -> None:
        self.consumers = tuple(c for c in consumers if c)
        self._done: dict[str, int] = {}
        self._moved: dict[str, float] = {}
        if self.consumers:
            node.create_subscription(Header, PROGRESS.name, self._on_report,
                                     PROGRESS_MONITOR_QOS)

    def _on_report(self, msg: Header) -> None:
        if msg.frame_id in self.consumers:
            stamp = int(msg.stamp.sec) * 1_000_000_000 + int(msg.stamp.nanosec)
            if stamp > self._done.get(msg.frame_id, READY_NS - 1):
                self._done[msg.frame_id] = stamp
                self._moved[msg.frame_id] = time.monotonic()

    def all_ready(self) -> bool:
        """Whether every consumer has announced itself (or reported progress)."""
        return all(c in self._done for c in self.consumers)

    def slowest_ns(self) -> int | None:
        """Stamp every consumer has finished (-1 before all reported; None: no consumers)."""
        if not self.consumers:
            return None
        return min(self._done.get(c, -1) for c in self.consumers)

    def stalled(self, published_ns: int, timeout_s: float) -> dict[str, float]:
        """
        Consumers behind ``published_ns`` quiet for over ``timeout_s`` (wall): quiet time.

        Until it has finished a sample after :data:`FIRST_SAMPLE_NS` a consumer gets
        :data:`STARTUP_GRACE_S` more: it may be compiling its kernels (numba, on a first run
        without a cache), or loading them from the cache on a busy machine.
        """
        now = time.monotonic()
        quiet = {c: now - self._moved[c] for c in self.consumers
                 if c in self._moved and self._done[c] < published_ns}
        return {c: q for c, q in quiet.items()
                if q > timeout_s + (STARTUP_GRACE_S if self._done[c] <= FIRST_SAMPLE_NS
                                    else 0.0)}

    def lagging(self) -> dict[str, int]:
        """Each consumer's last reported stamp (-1: nothing yet), for messages."""
        return {c: self._done.get(c, -1) for c in self.consumers}
