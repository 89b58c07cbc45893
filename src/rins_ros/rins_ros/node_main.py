"""
The Jazzy ``main()`` idiom shared by every rins node, with a lossless stop.

Build the node before ``try`` so that a configuration error ends the process with a
non-zero status and a message naming the parameter; spin; on SIGINT or SIGTERM, finish the
callback in progress, wait until every reliable subscriber has acknowledged what the node
published, then destroy the node and shut down.

rclpy's own signal handler is not used: it shuts the context down at once, and a node
whose context is gone can neither wait for acknowledgements nor take what is still queued
for it, so the last messages of a run could be lost between two processes that both stop
cleanly.
"""

from collections.abc import Callable, Sequence
import signal
import sys
import time
from types import FrameType

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from rins_core.params import ConfigError

EXIT_BAD_PARAMETER = 2

ACK_TIMEOUT_S = 5.0
"""Longest a stopping node waits for its subscribers to acknowledge its last messages."""

POLL_S = 0.1
"""Longest a stop request waits for the executor to notice it."""


class StopRequest:
    """
    SIGINT and SIGTERM recorded as a request that the spin loop honours between callbacks.

    Installing it replaces the handlers of both signals in this process; use it together
    with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        signal.signal(signal.SIGINT, self._request)
        signal.signal(signal.SIGTERM, self._request)

    def _request(self, signum: int, _frame: FrameType | None) -> None:
        self.signum = signum

    @property
    def requested(self) -> bool:
        """Whether a stop signal has arrived."""
        return self.signum is not None


def init_without_signal_handlers(args: Sequence[str] | None = None) -> StopRequest:
    """``rclpy.init`` with rins' stop handling instead of rclpy's."""
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    return StopRequest()


def spin_until_stopped(executor: Executor, stop: StopRequest,
                       until: Callable[[], bool] | None = None) -> None:
    """Run callbacks until a stop signal, an external shutdown, SystemExit, or ``until()``."""
    while not stop.requested and executor.context.ok() and not (until and until()):
        executor.spin_once(timeout_sec=POLL_S)


def wait_for_acknowledgements(node: Node, timeout_s: float = ACK_TIMEOUT_S) -> list[str]:
    """
    Wait until every reliable subscriber has every message ``node`` published.

    Returns the topics still unacknowledged after ``timeout_s`` in total (a subscriber that
    stopped taking and whose queue is full never acknowledges).
    """
    deadline = time.monotonic() + timeout_s
    late = []
    for publisher in node.publishers:
        left = max(0.0, deadline - time.monotonic())
        if not publisher.wait_for_all_acked(Duration(seconds=left)):
            late.append(publisher.topic_name)
    return late


def run_node(factory: Callable[[], Node], argv: Sequence[str] | None = None) -> int:
    """
    Initialise rclpy, build the node with ``factory``, spin until a stop.

    Returns
    -------
    int : exit status, 0 on a clean stop (or the node's own ``SystemExit`` code), 2 for a
        bad parameter.
    """
    args = list(sys.argv if argv is None else argv)
    if '-h' in args[1:] or '--help' in args[1:]:
        name = args[0].rsplit('/', 1)[-1] if args else 'node'
        print(f'usage: ros2 run <package> {name} [--ros-args --params-file FILE '
              '-p name:=value ...]\n\n' + (factory.__doc__ or '').strip())
        return 0
    stop = init_without_signal_handlers(args)
    try:
        node = factory()
    except ConfigError as exc:
        print(f'error: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return EXIT_BAD_PARAMETER
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    status = 0
    try:
        spin_until_stopped(executor, stop)
    except SystemExit as exc:  # a node that has finished its work (the time source)
        status = exc.code if isinstance(exc.code, int) else 1
    except ExternalShutdownException:
        pass
    finally:
        if rclpy.ok():
            late = wait_for_acknowledgements(node)
            if late:
                node.get_logger().warning(
                    f'stopping with messages not acknowledged within {ACK_TIMEOUT_S:g} s '
                    f'on {late}')
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return status
