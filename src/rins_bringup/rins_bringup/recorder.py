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

Faults: what is written goes to the operating system chunk by chunk, at least every
:data:`FLUSH_PERIOD_S`, so a recorder killed outright (``kill -9``) loses at most that much
and ``rins bag reindex`` recovers the rest; ``--max-bag-size`` / ``--max-bag-duration``
split the bag into files, so a fault costs at most the last one. When the free space of the
bag's file system falls below ``--min-free-space`` the recorder closes the bag cleanly and
exits with status 1 and a message saying so; a write the file system refuses all the same
(the guard off, or the disk filled by someone else between two checks) stops it the same
way, the bag left for ``rins bag reindex``.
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

from rins_bringup.bag import RECORDER_CHUNK_BYTES, STORAGES, TYPESTORE, BagError, BagWriter
from rins_bringup.cli_support import EXIT_FAILED, UsageError, new_output_path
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

FLUSH_PERIOD_S = 0.5
"""Wall seconds between two hand-overs of the bag's open chunk to the operating system."""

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
                 max_bag_size: int = 0, max_bag_duration_ns: int = 0,
                 min_free_bytes: int = 0, **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self._bag = BagWriter(out, storage=storage,  # type: ignore[arg-type]
                              max_bag_size=max_bag_size,
                              max_bag_duration_ns=max_bag_duration_ns,
                              chunk_bytes=RECORDER_CHUNK_BYTES, min_free_bytes=min_free_bytes)
        self.failure: str | None = None
        """Why the recorder stopped by itself (the disk filled), None while it records."""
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
        self._flush_timer = self.create_timer(FLUSH_PERIOD_S, self._flush)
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
                try:
                    self._bag.write(topic, stamp, data)
                except BagError as exc:  # the disk filled: the writer has given up the bag
                    self._stop_recording(str(exc))
                    return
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

    def _flush(self) -> None:
        if self._closed:
            return
        try:
            self._bag.flush()
        except BagError as exc:
            self._stop_recording(str(exc))

    def _stop_recording(self, why: str) -> None:
        self._closed = True
        self.failure = why
        self.get_logger().error(f'recording stopped: {why}')

    def drain(self, executor: SingleThreadedExecutor) -> None:
        """Take and write what is queued, until the topics have been quiet a while."""
        start = time.monotonic()
        quiet_since: float | None = None
        while executor.context.ok() and self.failure is None:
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
            try:
                self._bag.close()
            except BagError as exc:  # the disk filled while closing: the bag is unfinished
                self._stop_recording(str(exc))


def record_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--topics', nargs='+', default=list(recorded_topics()),
                        help='topics to record (default: the whole rins topic contract)')
    parser.add_argument('--out', required=True, metavar='DIR', help='bag directory to create')
    parser.add_argument('--storage', choices=STORAGES, default='mcap',
                        help='storage plugin (default mcap)')
    parser.add_argument('--progress-topic', default=IMU_RAW.resolve(),
                        help='report progress of this topic on /rins/progress for the time '
                        "source's back-pressure ('' for none)")
    add_split_options(parser)


def add_split_options(parser: argparse.ArgumentParser) -> None:
    """Bag splitting and the disk-space guard, as ``rins record`` and ``rins launch`` take them."""
    parser.add_argument('--max-bag-size', type=int, default=0, metavar='BYTES',
                        help='start a new bag file once the current one is this large '
                        '(0: one file; MCAP only)')
    parser.add_argument('--max-bag-duration', type=float, default=0.0, metavar='S',
                        help='start a new bag file once the current one spans this many '
                        'seconds of bag time (0: one file; MCAP only)')
    parser.add_argument('--min-free-space', type=float, default=64.0, metavar='MIB',
                        help='close the bag cleanly and stop when its file system has less '
                        'free space than this (default 64 MiB; 0: no check)')


def split_options(args: argparse.Namespace) -> dict[str, int]:
    """The writer settings of :func:`add_split_options`, checked (UsageError)."""
    if args.max_bag_size < 0:
        raise UsageError(f'--max-bag-size {args.max_bag_size}: allowed: >= 0 bytes')
    for option, value in (('--max-bag-duration', args.max_bag_duration),
                          ('--min-free-space', args.min_free_space)):
        if not (value >= 0 and value < float('inf')):
            raise UsageError(f'{option} {value!r}: allowed: a finite number >= 0')
    if getattr(args, 'storage', 'mcap') != 'mcap' and (args.max_bag_size
                                                       or args.max_bag_duration):
        raise UsageError('--max-bag-size / --max-bag-duration: allowed with --storage mcap '
                         'only')
    return {'max_bag_size': int(args.max_bag_size),
            'max_bag_duration_ns': round(args.max_bag_duration * 1e9),
            'min_free_bytes': round(args.min_free_space * 2**20)}


def record_run(args: argparse.Namespace) -> int:
    out = new_output_path(args.out, option='--out')
    writer_options = split_options(args)
    stop = init_without_signal_handlers(['rins', *getattr(args, 'ros_args', [])])
    recorder = Recorder(args.topics, out, storage=args.storage,
                        progress_topic=args.progress_topic or None, **writer_options)
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    started = time.monotonic()
    try:
        spin_until_stopped(executor, stop, until=lambda: recorder.failure is not None)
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
    if recorder.failure is not None:
        print(f'rins record: failed: {recorder.failure}', file=sys.stderr)
        return EXIT_FAILED
    return 0
