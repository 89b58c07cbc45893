"""
``rins record``: a lossless rosbag2 recorder built on rclpy and rosbags.

Subscribes to the given topics with reliable, keep-all QoS and writes the serialised
messages as they come off the wire (no deserialisation) into a bag (version 9, Jazzy types,
MCAP by default). The bag time of a message is its header stamp, read from the CDR bytes
(every type on the rins topic contract starts with a ``std_msgs/Header`` or, for
``/clock``, a ``builtin_interfaces/Time``).

Start-up order matters for losslessness: the subscription to ``/turntable/joint_states``
(the time source's topic) is created last, once every other recorded topic has a publisher
matched. A time source that waits for its subscribers (``wait_for_subscribers``) therefore
starts only when the recorder already listens to everything downstream.

On SIGINT or SIGTERM the recorder first takes what is already queued for it (until no
message has come for :data:`DRAIN_QUIET_S`), then closes the bag: every message that reached
it before is in it. ``rins launch`` stops the recorder last, after every node has had its
last messages acknowledged, so the bag ends with everything the nodes published.
"""

import argparse
from collections.abc import Sequence
from pathlib import Path
import struct
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from rins_bringup.bag import STORAGES, TYPESTORE, BagWriter
from rins_bringup.cli_support import new_output_path
from rins_ros.node_main import init_without_signal_handlers, spin_until_stopped
from rins_ros.progress import ProgressReporter
from rins_ros.topics import (
    IMU_RAW,
    JOINT_STATES,
    LOSSLESS,
    contract_type,
    message_class,
    recorded_topics,
)

TIME_SOURCE_TOPIC = JOINT_STATES.resolve()

DRAIN_QUIET_S = 0.1
"""After a stop signal, the recorder closes once no message has come for this long."""

DRAIN_LIMIT_S = 2.0
"""... or after this long, if some publisher is still there and publishing (with every
publisher gone, the queues are finite and are drained whatever it takes)."""

_STAMP = struct.Struct('<iI')  # sec, nanosec right after the 4-byte CDR encapsulation


def stamp_is_first_field(msgtype: str) -> bool:
    """Whether a type begins with a Header or a Time (so the stamp sits at bytes 4..12)."""
    fields = TYPESTORE.fielddefs[msgtype][1]
    if not fields:
        return False
    first = fields[0][1]
    nested = first[1] if isinstance(first, tuple) and len(first) > 1 else None
    name = nested[0] if isinstance(nested, tuple) else nested
    return name in ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


def stamp_of(data: bytes) -> int:
    """Header stamp (ns) of a serialised message whose first field is a Header or Time."""
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


class Recorder(Node):
    """
    Records ``topics`` into a new bag at ``out``.

    Parameters
    ----------
    topics : topic names; types from the contract, else from the graph
    out : bag directory (must not exist)
    storage : 'mcap' or 'sqlite3'
    progress_topic : report the stamps recorded on this topic on /rins/progress as
        ``recorder`` (the time source's back-pressure)
    """

    def __init__(self, topics: Sequence[str], out: str | Path, *, storage: str = 'mcap',
                 progress_topic: str | None = IMU_RAW.resolve(), name: str = 'rins_recorder',
                 **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self._bag = BagWriter(out, storage=storage)  # type: ignore[arg-type]
        self._topics = list(dict.fromkeys(topics))
        self._types: dict[str, str] = {}
        self._subscribed: set[str] = set()
        self._subs: list[object] = []
        self._counts: dict[str, int] = {}
        self._progress_topic = progress_topic
        # Ready only once it also listens to the time source's topic, subscribed last.
        self._progress = ProgressReporter(
            self, 'recorder', ready_check=lambda: TIME_SOURCE_TOPIC in self._subscribed
        ) if progress_topic else None
        self._closed = False
        self._timer = self.create_timer(0.02, self._subscribe_pending)
        self._subscribe_pending()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return dict(self._counts)

    def _type_of(self, topic: str) -> str | None:
        known = contract_type(topic)
        if known is not None:
            return known
        for name, types in self.get_topic_names_and_types():
            if name == topic and types:
                return str(types[0])
        return None

    def _subscribe(self, topic: str, msgtype: str) -> None:
        self._types[topic] = msgtype
        self._bag.add_topic(topic, msgtype)
        with_stamp = stamp_is_first_field(msgtype)
        self._counts[topic] = 0

        def on_message(data: bytes, topic: str = topic, with_stamp: bool = with_stamp) -> None:
            stamp = stamp_of(data) if with_stamp else self.get_clock().now().nanoseconds
            if not self._closed:
                self._bag.write(topic, stamp, data)
                self._counts[topic] += 1
                if self._progress is not None and topic == self._progress_topic:
                    self._progress.report(stamp)

        self._subs.append(self.create_subscription(
            message_class(msgtype), topic, on_message, LOSSLESS, raw=True))
        self._subscribed.add(topic)

    def _subscribe_pending(self) -> None:
        """Subscribe each topic as its type becomes known; the time source's last."""
        for topic in self._topics:
            if topic in self._subscribed or topic == TIME_SOURCE_TOPIC:
                continue
            msgtype = self._type_of(topic)
            if msgtype is not None:
                self._subscribe(topic, msgtype)
        others = [t for t in self._topics if t != TIME_SOURCE_TOPIC]
        ready = all(t in self._subscribed for t in others) and all(
            sub.get_publisher_count() > 0  # type: ignore[attr-defined]
            for sub in self._subs)
        if TIME_SOURCE_TOPIC in self._topics and TIME_SOURCE_TOPIC not in self._subscribed \
                and ready:
            self._subscribe(TIME_SOURCE_TOPIC, JOINT_STATES.msgtype)
        if all(t in self._subscribed for t in self._topics):
            self._timer.cancel()

    def drain(self, executor: SingleThreadedExecutor) -> None:
        """Take and write what is queued, until the topics have been quiet a while."""
        start = time.monotonic()
        quiet_since: float | None = None
        while executor.context.ok():
            total = sum(self._counts.values())
            executor.spin_once(timeout_sec=0.02)
            if sum(self._counts.values()) != total:
                quiet_since = None
                continue
            # Quiet is measured between callbacks that wrote nothing, not from the last
            # message: a process descheduled for a while must still look at its queue.
            now = time.monotonic()
            if quiet_since is None:
                quiet_since = now
            elif now - quiet_since >= DRAIN_QUIET_S:
                return
            if now - start >= DRAIN_LIMIT_S and any(
                    sub.get_publisher_count() > 0  # type: ignore[attr-defined]
                    for sub in self._subs):
                return

    def close(self) -> None:
        """Close the bag (index, metadata): safe to call twice."""
        if not self._closed:
            self._closed = True
            self._bag.close()


def record_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--topics', nargs='+', default=list(recorded_topics()),
                        help='topics to record (default: the whole rins topic contract)')
    parser.add_argument('--out', required=True, metavar='DIR', help='bag directory to create')
    parser.add_argument('--storage', choices=STORAGES, default='mcap',
                        help='storage plugin (default mcap)')
    parser.add_argument('--progress-topic', default=IMU_RAW.resolve(),
                        help='report progress of this topic on /rins/progress for the time '
                        "source's back-pressure ('' for none)")


def record_run(args: argparse.Namespace) -> int:
    out = new_output_path(args.out, option='--out')
    stop = init_without_signal_handlers(['rins', *getattr(args, 'ros_args', [])])
    recorder = Recorder(args.topics, out, storage=args.storage,
                        progress_topic=args.progress_topic or None)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    started = time.monotonic()
    try:
        spin_until_stopped(executor, stop)
        recorder.drain(executor)
    except ExternalShutdownException:
        pass
    finally:
        recorder.close()
        counts = recorder.counts
        executor.shutdown()
        recorder.destroy_node()
        rclpy.try_shutdown()
    total = sum(counts.values())
    print(f'rins record: {total} messages in {time.monotonic() - started:.1f} s -> {out}: '
          + ', '.join(f'{t} {n}' for t, n in counts.items()), file=sys.stderr)
    return 0
