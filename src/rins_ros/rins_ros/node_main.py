"""
The Jazzy ``main()`` idiom shared by every rins node, with a lossless stop.

Build the node before ``try`` so that a configuration error ends the process with a
non-zero status and a message naming the parameter; spin; on SIGINT or SIGTERM, finish the
callback in progress, take and handle what is already queued for the node while its
upstream publishers are still there (:func:`drain`), wait until every reliable subscriber
has acknowledged what the node published, then destroy the node and shut down.

Together these make a stop lossless whatever order the processes are signalled in (``rins
launch`` stops the nodes before the recorder; ``ros2 launch`` signals all at once): a node
hands its last messages on before it goes, and a node downstream does not go while the
nodes upstream still have something for it.

rclpy's own signal handler is not used: it shuts the context down at once, and a node
whose context is gone can neither wait for acknowledgements nor take what is still queued
for it, so the last messages of a run could be lost between two processes that both stop
cleanly.

The executor is rclpy's ``EventsExecutor`` (:func:`make_executor`): it dispatches each
message as its event comes instead of rebuilding a wait set of every entity per callback,
which cost the nodes a quarter of their time at 1 kHz. It spins in the same
``spin_once(timeout)`` steps, so the stop above works unchanged.

A stop that is slow says so: a node whose stop takes longer than :data:`SLOW_STOP_S` logs
how long each phase took and why the drain ended, and every rins process prints the Python
stack of each of its threads on :data:`STACK_DUMP_SIGNAL` (``rins launch`` sends it to a
process that does not stop in time, before it kills it), so a hang names the line it hangs
in.
"""

from collections.abc import Callable, Sequence
import faulthandler
import signal
import sys
import time
from types import FrameType

import rclpy
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from rins_core.params import ConfigError

EXIT_BAD_PARAMETER = 2

ACK_TIMEOUT_S = 5.0
"""Longest a stopping node waits for its subscribers to acknowledge its last messages."""

POLL_S = 0.1
"""Longest a stop request waits for the executor to notice it."""

DRAIN_QUIET_S = 0.1
"""A stopping node is done with its queues once nothing has come for this long and no
upstream publisher is left ..."""

DRAIN_UPSTREAM_QUIET_S = 2.0
"""... or nothing has come for this long although an upstream publisher is still there (a
node upstream that is itself stopping hands its last messages on well within this) ..."""

DRAIN_LIMIT_S = 20.0
"""... or, whatever comes, this long after the stop (a bystander that never stops
publishing must not hold a node forever)."""

SLOW_STOP_S = 3.0
"""A stop taking longer than this is logged phase by phase."""

STACK_DUMP_SIGNAL = signal.SIGUSR1
"""The signal on which a rins process prints every thread's Python stack to stderr."""

DRAIN_IGNORED_TOPICS = frozenset({'/rins/progress'})
"""Subscriptions whose publishers do not hold a stopping node back (the consumers' progress
reports: they outlive the time source that reads them)."""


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


def make_executor() -> Executor:
    """The executor of every rins process: rclpy's events executor (see the module docstring)."""
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def init_without_signal_handlers(args: Sequence[str] | None = None) -> StopRequest:
    """``rclpy.init`` with rins' stop handling instead of rclpy's."""
    rclpy.init(args=None if args is None else list(args),
               signal_handler_options=SignalHandlerOptions.NO)
    faulthandler.register(STACK_DUMP_SIGNAL, all_threads=True)
    return StopRequest()


def spin_until_stopped(executor: Executor, stop: StopRequest,
                       until: Callable[[], bool] | None = None) -> None:
    """Run callbacks until a stop signal, an external shutdown, SystemExit, or ``until()``."""
    while not stop.requested and executor.context.ok() and not (until and until()):
        executor.spin_once(timeout_sec=POLL_S)


def drain(executor: Executor, node: Node, *, until: Callable[[], bool] | None = None) -> str:
    """
    Take and handle what is queued for ``node`` before it stops.

    Runs callbacks until no message has been taken for :data:`DRAIN_QUIET_S` and none of
    the node's subscriptions has a publisher left (the nodes upstream have stopped and
    handed everything on), or for :data:`DRAIN_UPSTREAM_QUIET_S` with one left, or until
    :data:`DRAIN_LIMIT_S`, or ``until()``. Quiet is measured between callbacks that took
    nothing, so a process that was not scheduled for a while still looks at its queues;
    messages on :data:`DRAIN_IGNORED_TOPICS` do not count as work.

    Returns
    -------
    str : why the drain ended, for the slow-stop log.
    """
    taken = [0]
    for subscription in node.subscriptions:
        if subscription.topic_name in DRAIN_IGNORED_TOPICS:
            continue

        def counted(msg: object, _callback: Callable[[object], None] = subscription.callback
                    ) -> None:
            taken[0] += 1
            _callback(msg)

        subscription.callback = counted  # type: ignore[method-assign]
    start = time.monotonic()
    quiet_since: float | None = None
    while executor.context.ok():
        if until and until():
            return 'the node finished'
        before = taken[0]
        executor.spin_once(timeout_sec=0.02)
        now = time.monotonic()
        if now - start >= DRAIN_LIMIT_S:
            return f'the {DRAIN_LIMIT_S:g} s limit, {taken[0]} messages taken'
        if taken[0] != before:
            quiet_since = None
            continue
        if quiet_since is None:
            quiet_since = now
            continue
        quiet = now - quiet_since
        if quiet < DRAIN_QUIET_S:
            continue
        upstream = [s.topic_name for s in node.subscriptions
                    if s.topic_name not in DRAIN_IGNORED_TOPICS and s.get_publisher_count() > 0]
        if not upstream:
            return f'no upstream publisher left, {taken[0]} messages taken'
        if quiet >= DRAIN_UPSTREAM_QUIET_S:
            return (f'{quiet:.1f} s quiet with publishers still on {upstream}, '
                    f'{taken[0]} messages taken')
    return 'the context shut down'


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

    A node that ends its own work (the time source) sets an ``exit_status`` attribute
    (an exception raised out of a callback would be the executor's to report); the process
    then stops with it, without draining (the node has handed everything on).

    Returns
    -------
    int : exit status, 0 on a clean stop (or the node's own ``exit_status`` or
        ``SystemExit`` code), 2 for a bad parameter.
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
    executor = make_executor()
    executor.add_node(node)
    status = 0
    def finished() -> bool:
        return getattr(node, 'exit_status', None) is not None

    phases: list[str] = []
    stop_began: float | None = None
    try:
        spin_until_stopped(executor, stop, until=finished)
        if finished():
            status = int(getattr(node, 'exit_status', 0))
        elif stop.requested:
            stop_began = time.monotonic()
            why = drain(executor, node)
            phases.append(f'drain {time.monotonic() - stop_began:.1f} s ({why})')
    except SystemExit as exc:  # a node that has finished its work (the time source)
        status = exc.code if isinstance(exc.code, int) else 1
    except ExternalShutdownException:
        pass
    finally:
        stop_began = time.monotonic() if stop_began is None else stop_began
        if rclpy.ok():
            acks_began = time.monotonic()
            late = wait_for_acknowledgements(node)
            phases.append(f'acknowledgements {time.monotonic() - acks_began:.1f} s')
            if late:
                node.get_logger().warning(
                    f'stopping with messages not acknowledged within {ACK_TIMEOUT_S:g} s '
                    f'on {late}')
        took_s = time.monotonic() - stop_began
        if took_s > SLOW_STOP_S:
            node.get_logger().warning(f'slow stop, {took_s:.1f} s: {"; ".join(phases)}')
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return status
