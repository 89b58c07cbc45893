"""
``rins replay BAG``: publish a bag's topics with their original timing, and ``/clock``.

Messages go out as stored (serialised bytes, no conversion) on reliable, keep-all
publishers, in bag-time order, paced by bag time divided by ``--rate`` (or as fast as the
subscribers take them with ``--rate max``). When the bag has no ``/clock`` topic the replay
publishes ``/clock`` itself, with each message's bag time, so that nodes with
``use_sim_time`` follow the bag. A publish refused for back-pressure is retried, never
dropped. ``--loop`` starts again at the end (the stamps in the messages repeat, and
``/clock`` jumps back, as with ``ros2 bag play --loop``). At the end the replay waits
until every subscriber has every message (however slow it is: a subscriber that lags holds
the rest in the replay's queue); Ctrl-C stops the replay at any point.
"""

import argparse
import os
from pathlib import Path
import sys
import time

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rins_bringup.bag import BagError, bag_topics, read_raw
from rins_bringup.cli_support import EXIT_FAILED, UsageError, parse_rate
from rins_ros.node_main import StopRequest, init_without_signal_handlers, wait_for_acknowledgements
from rins_ros.ros_conversions import clock_message
from rins_ros.topics import CLOCK, LOSSLESS, SHARED_BY_INSTANCES, message_class


class Replayer(Node):
    """Publishes a bag's messages; :meth:`play` runs one pass."""

    def __init__(self, bag: Path, topics: list[str] | None, **kwargs: object) -> None:
        super().__init__('rins_replay', **kwargs)  # type: ignore[arg-type]
        self.bag = bag
        available = bag_topics(bag)
        self.topics = [t for t in (topics or list(available)) if t in available]
        self._topic_publishers = {t: self.create_publisher(message_class(available[t][0]), t,
                                                           LOSSLESS) for t in self.topics}
        self._own_clock = CLOCK.name not in self.topics
        self._clock_pub = self.create_publisher(Clock, CLOCK.name, LOSSLESS) \
            if self._own_clock else None

    def wait_for_subscribers(self, executor: SingleThreadedExecutor, count: int,
                             timeout_s: float, stop: StopRequest) -> bool:
        """Wait until every replayed topic has ``count`` subscribers (or the timeout)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and not stop.requested:
            if all(p.get_subscription_count() >= count for p in self._topic_publishers.values()):
                return True
            executor.spin_once(timeout_sec=0.05)
        return False

    def _publish(self, executor: SingleThreadedExecutor, publisher: object, data: object,
                 stop: StopRequest) -> None:
        while not stop.requested:
            try:
                publisher.publish(data)  # type: ignore[attr-defined]
                return
            except RCLError:
                # Back-pressure from a keep-all reader: let the executor run, then retry.
                executor.spin_once(timeout_sec=0.001)

    def play(self, executor: SingleThreadedExecutor, rate: float, stop: StopRequest) -> int:
        """One pass over the bag (until a stop signal); the number of messages published."""
        start_wall: float | None = None
        start_bag = 0
        count = 0
        for topic, _, stamp, data in read_raw(self.bag, self.topics):
            if start_wall is None:
                start_wall, start_bag = time.monotonic(), stamp
            if rate > 0:
                due = start_wall + (stamp - start_bag) / 1e9 / rate
                while (wait := due - time.monotonic()) > 0 and not stop.requested:
                    executor.spin_once(timeout_sec=min(wait, 0.01))
            if self._clock_pub is not None:
                self._publish(executor, self._clock_pub, clock_message(stamp), stop)
            self._publish(executor, self._topic_publishers[topic], data, stop)
            if stop.requested:
                break
            count += 1
        return count


def replay_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bag', metavar='BAG', help='bag directory')
    parser.add_argument('--rate', default='1', help='playback rate: a factor > 0 or max')
    parser.add_argument('--topics', nargs='+', help='only these topics (default: all)')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='start once every topic has N subscribers (default 0)')
    parser.add_argument('--namespace', metavar='NS', default='',
                        help='replay one instance of a multi-instance bag: the topics under '
                        '/NS and the shared ones (/clock, /turntable/joint_states, /tf, ...)')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID to publish on (default: the environment, else 0)')


def replay_run(args: argparse.Namespace) -> int:
    bag = Path(args.bag)
    rate = parse_rate(args.rate)
    try:
        available = bag_topics(bag)
    except BagError as exc:
        raise UsageError(f'BAG {str(bag)!r}: {exc}') from exc
    missing = sorted(set(args.topics or []) - set(available))
    if missing:
        raise UsageError(f'--topics: {missing} not in the bag; it has: '
                         + ', '.join(available))
    if args.namespace:
        prefix = '/' + args.namespace.strip('/') + '/'
        shared = {t.resolve() for t in SHARED_BY_INSTANCES}
        chosen = [t for t in (args.topics or available) if t.startswith(prefix) or t in shared]
        if not any(t.startswith(prefix) for t in chosen):
            raise UsageError(f'--namespace {args.namespace!r}: no topic under {prefix} in the '
                             'bag; it has: ' + ', '.join(available))
        args.topics = chosen
    if args.domain_id is not None:
        if not 0 <= args.domain_id <= 232:
            raise UsageError(f'--domain-id {args.domain_id}: allowed: 0..232')
        os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    stop = init_without_signal_handlers(['rins', *getattr(args, 'ros_args', [])])
    node = Replayer(bag, args.topics)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    total = 0
    try:
        if args.wait_for_subscribers and not node.wait_for_subscribers(
                executor, args.wait_for_subscribers, 60.0, stop) and not stop.requested:
            print('rins replay: error: subscribers did not appear within 60 s', file=sys.stderr)
            return EXIT_FAILED
        while not stop.requested:
            total += node.play(executor, rate, stop)
            if not args.loop:
                break
        # The reliable writers hold what the subscribers have not taken yet; leaving now
        # would lose it. A subscriber that goes away no longer counts.
        waited = time.monotonic()
        while not stop.requested and wait_for_acknowledgements(node, timeout_s=1.0):
            if waited is not None and time.monotonic() - waited > 5.0:
                print('rins replay: waiting for subscribers to take the last messages '
                      '(Ctrl-C to stop)', file=sys.stderr)
                waited = None
    except ExternalShutdownException:
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    print(f'rins replay: {total} messages from {bag}', file=sys.stderr)
    return 0
