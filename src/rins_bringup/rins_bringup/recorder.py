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

On SIGINT or SIGTERM the recorder first takes what is already queued for it, and goes on
while the publishers of its topics are still there (:func:`rins_ros.node_main.drain`),
then closes the bag: every message that reached it before is in it. ``rins launch`` stops
the recorder last, after every node has had its last messages acknowledged, so the bag ends
with everything the nodes published.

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
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile

from rins_bringup.bag import RECORDER_CHUNK_BYTES, STORAGES, TYPESTORE, BagError, BagWriter
from rins_bringup.cli_support import EXIT_FAILED, UsageError, new_output_path
from rins_ros.cdr import stamp_ns
from rins_ros.node_main import (
    drain,
    init_without_signal_handlers,
    make_executor,
    spin_until_stopped,
)
from rins_ros.progress import ProgressReporter
from rins_ros.topics import (
    IMU_RAW,
    JOINT_STATES,
    LOSSLESS,
    contract_topic,
    contract_type,
    message_class,
    recorded_topics,
)

TIME_SOURCE_TOPIC = JOINT_STATES.resolve()

FLUSH_PERIOD_S = 0.5
"""Wall seconds between two hand-overs of the bag's open chunk to the operating system."""

_STAMPED = ('std_msgs/msg/Header', 'builtin_interfaces/msg/Time')


def _first_field_type(msgtype: str) -> tuple[str | None, bool]:
    """The type name of a message's first field, and whether it is a sequence of it."""
    fields = TYPESTORE.fielddefs[msgtype][1]
    if not fields:
        return None, False
    kind, detail = fields[0][1][0], fields[0][1][1]
    if kind == 4 and isinstance(detail, tuple):  # a sequence: (element, bound)
        element = detail[0]
        name = element[1] if isinstance(element, tuple) else element
        return (name[0] if isinstance(name, tuple) else name), True
    return (detail[0] if isinstance(detail, tuple) else detail), False


def stamp_offset(msgtype: str) -> int | None:
    """
    Where a serialised message carries its stamp, or None if it has none.

    At bytes 4..12 for a type that begins with a Header or a Time; at 8..16 for a sequence of
    stamped messages (``tf2_msgs/TFMessage``: the first transform's), when not empty.
    """
    first, sequence = _first_field_type(msgtype)
    if first in _STAMPED and not sequence:
        return 4
    if sequence and first is not None and first in TYPESTORE.fielddefs and \
            _first_field_type(first) == ('std_msgs/msg/Header', False):
        return 8
    return None


class Recorder(Node):
    """
    Records ``topics`` into a new bag at ``out``.

    Parameters
    ----------
    topics : topic names; types from the contract, else from the graph
    out : bag directory (must not exist)
    storage : 'mcap' or 'sqlite3'
    progress_topics : report on /rins/progress the stamp that these topics have all been
        recorded up to (several: one per instance of the IMU), as
        ``recorder`` (the time source's back-pressure)
    """

    def __init__(self, topics: Sequence[str], out: str | Path, *, storage: str = 'mcap',
                 progress_topics: Sequence[str] = (IMU_RAW.resolve(),),
                 name: str = 'rins_recorder',
                 max_bag_size: int = 0, max_bag_duration_ns: int = 0,
                 min_free_bytes: int = 0, **kwargs: object) -> None:
        super().__init__(name, **kwargs)  # type: ignore[arg-type]
        self._bag = BagWriter(out, storage=storage,  # type: ignore[arg-type]
                              max_bag_size=max_bag_size,
                              max_bag_duration_ns=max_bag_duration_ns,
                              chunk_bytes=RECORDER_CHUNK_BYTES, min_free_bytes=min_free_bytes)
        self.failure: str | None = None
        self._newest = 0
        """Why the recorder stopped by itself (the disk filled), None while it records."""
        self._topics = list(dict.fromkeys(topics))
        self._types: dict[str, str] = {}
        self._subscribed: set[str] = set()
        self._subs: list[object] = []
        self._counts: dict[str, int] = {}
        self._progress_stamps: dict[str, int] = {t: -1 for t in progress_topics}
        # Ready only once it also listens to the time source's topic, subscribed last.
        self._progress = ProgressReporter(
            self, 'recorder', ready_check=lambda: TIME_SOURCE_TOPIC in self._subscribed
        ) if progress_topics else None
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
        offset = stamp_offset(msgtype)
        self._counts[topic] = 0

        def on_message(data: bytes, topic: str = topic, offset: int | None = offset) -> None:
            # Bag time is the message's stamp; a message without one (robot_description, an
            # empty TFMessage) gets the newest stamp recorded so far, so the bag stays in
            # simulated time.
            if offset is not None and len(data) >= offset + 8:
                stamp = stamp_ns(data, offset)
                self._newest = max(self._newest, stamp)
            else:
                stamp = self._newest
            if not self._closed:
                try:
                    self._bag.write(topic, stamp, data)
                except BagError as exc:  # the disk filled: the writer has given up the bag
                    self._stop_recording(str(exc))
                    return
                self._counts[topic] += 1
                if self._progress is not None and topic in self._progress_stamps:
                    self._progress_stamps[topic] = stamp
                    self._progress.report(min(self._progress_stamps.values()))

        # Latched topics (/tf_static, robot_description) are subscribed transient-local, so a
        # message sent before the match still arrives.
        known = contract_topic(topic)
        qos = LOSSLESS
        if known is not None and known.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
            qos = QoSProfile(depth=LOSSLESS.depth, reliability=LOSSLESS.reliability,
                             history=LOSSLESS.history,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._subs.append(self.create_subscription(
            message_class(msgtype), topic, on_message, qos, raw=True))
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
    parser.add_argument('--progress-topic', nargs='+', default=[IMU_RAW.resolve()],
                        metavar='TOPIC',
                        help='report how far these topics are recorded on /rins/progress, '
                        "for the time source's back-pressure ('' for none)")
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
                        progress_topics=[t for t in args.progress_topic if t],
                        **writer_options)
    executor = make_executor()
    executor.add_node(recorder)
    started = time.monotonic()
    try:
        failed = lambda: recorder.failure is not None  # noqa: E731
        spin_until_stopped(executor, stop, until=failed)
        drain(executor, recorder, until=failed)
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
