"""
Back-pressure for simulated time: consumers report how far they are, the time source waits.

Each consumer (the IMU simulator, the navigator, the recorder) publishes on
:data:`PROGRESS_TOPIC` a ``std_msgs/Header`` with its name in ``frame_id`` and the stamp of
the last sample it has completely processed. The time source (the turntable) publishes a
sample only while it is at most a window of samples ahead of the slowest consumer, so in
``max`` mode the pipeline runs as fast as its slowest member and nothing is ever dropped.
"""

from collections.abc import Iterable

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header

from rins_ros.ros_conversions import ns_from_time, time_from_ns

PROGRESS_TOPIC = '/rins/progress'

# Only the latest report of each consumer matters; keep-last never blocks a consumer.
PROGRESS_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.RELIABLE,
                          history=HistoryPolicy.KEEP_LAST)


class ProgressReporter:
    """Publishes ``name``'s progress (the stamp of the last sample it finished)."""

    def __init__(self, node: Node, name: str) -> None:
        self._name = name
        self._pub = node.create_publisher(Header, PROGRESS_TOPIC, PROGRESS_QOS)

    def report(self, stamp_ns: int) -> None:
        """Tell the time source that every sample up to ``stamp_ns`` is done."""
        self._pub.publish(Header(stamp=time_from_ns(stamp_ns), frame_id=self._name))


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
        if self.consumers:
            node.create_subscription(Header, PROGRESS_TOPIC, self._on_report, PROGRESS_QOS)

    def _on_report(self, msg: Header) -> None:
        if msg.frame_id in self.consumers:
            stamp = ns_from_time(msg.stamp)
            self._done[msg.frame_id] = max(stamp, self._done.get(msg.frame_id, -1))

    def slowest_ns(self) -> int | None:
        """Stamp every consumer has finished (-1 before all reported; None: no consumers)."""
        if not self.consumers:
            return None
        return min(self._done.get(c, -1) for c in self.consumers)

    def lagging(self) -> dict[str, int]:
        """Each consumer's last reported stamp (-1: nothing yet), for messages."""
        return {c: self._done.get(c, -1) for c in self.consumers}
