"""
Driving the real ``rins`` commands and processes from a test, and looking at what they leave.

Everything waits on a condition with a deadline (a process state, a stamp seen on the
wire, a file), never for a fixed time. DDS stays in the test run's isolated domain
(tests/conftest.py), which every process started here inherits.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Self

from rins_bringup.workers import children_by_parent

RINS = [sys.executable, '-m', 'rins_bringup.cli']
MountTmpfs = Callable[..., Path]
"""The ``mount_tmpfs`` fixture: ``mount(name, size='2m', read_only=False)`` -> its path."""
PERIOD_NS = 10_000_000
"""The default IMU and joint-state period (100 Hz)."""
OUTPUT_EVERY = 100
"""Samples per /nav/fix at the default nav_node.output_rate_hz (1 Hz)."""

NODE_EXECUTABLES = {
    'turntable_node': 'lib/rins_turntable/turntable_node',
    'imu_sim_node': 'lib/rins_imu_sim/imu_sim_node',
    'nav_node': 'lib/rins_nav/nav_node',
}


def rins(*args: str, timeout: float = 120.0, cwd: Path | None = None
         ) -> subprocess.CompletedProcess[str]:
    """Run one ``rins`` command to its end; stdout and stderr as text."""
    return subprocess.run([*RINS, *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ}, cwd=cwd)


def wait_for(condition: Callable[[], object], *, timeout_s: float, what: str,
             poll_s: float = 0.05, context: Callable[[], str] | None = None) -> None:
    """
    Poll ``condition`` until it holds; fail naming ``what`` after ``timeout_s``.

    ``context`` gives text for the failure message (a run's output), so that a timeout
    says what the processes were doing.
    """
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() >= deadline:
            detail = f'\n{context()}' if context is not None else ''
            raise AssertionError(f'{what}: not within {timeout_s:g} s{detail}')
        time.sleep(poll_s)


def _children(pid: int) -> list[int]:
    return children_by_parent().get(pid, [])


def _cmdline(pid: int) -> list[str]:
    try:
        return (Path(f'/proc/{pid}/cmdline').read_bytes().decode().split('\0'))
    except OSError:
        return []


def process_state(pid: int) -> str:
    """The /proc state letter of ``pid`` ('' once it is gone)."""
    try:
        return Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except OSError:
        return ''


class LiveRun:
    """
    A ``rins launch`` process: its children by name, its stderr, its exit.

    stderr goes to a file (``log``) so that a long run cannot block on a full pipe.
    """

    def __init__(self, tmp_path: Path, *args: str, name: str = 'launch') -> None:
        self.log = tmp_path / f'{name}.log'
        self._log_file = self.log.open('w')
        self.process = subprocess.Popen([*RINS, 'launch', *args], stdout=self._log_file,
                                        stderr=subprocess.STDOUT, env={**os.environ})

    def child(self, name: str, *, timeout_s: float = 60.0) -> int:
        """The pid of the launcher's child ``name`` (a node name, or ``recorder``)."""
        marker = NODE_EXECUTABLES.get(name)
        found: list[int] = []

        def look() -> bool:
            for pid in _children(self.process.pid):
                argv = _cmdline(pid)
                if (marker is not None and any(a.endswith(marker) for a in argv)) or (
                        marker is None and 'rins_bringup.cli' in argv and 'record' in argv):
                    found.append(pid)
                    return True
            assert self.process.poll() is None, self.output()
            return False

        wait_for(look, timeout_s=timeout_s, what=f'child process {name}')
        return found[0]

    def children(self) -> list[int]:
        """The pids of the launcher's children still there."""
        return _children(self.process.pid)

    def wait(self, timeout_s: float) -> int:
        """Wait for the launcher to exit; its exit status."""
        try:
            return self.process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f'rins launch did not end within {timeout_s:g} s:\n'
                                 + self.output()[-4000:]) from None

    def output(self) -> str:
        """Everything the launcher and its children wrote so far."""
        if not self._log_file.closed:
            self._log_file.flush()
        return self.log.read_text(errors='replace')

    def stop(self) -> None:
        """Stop the launcher (and so its children) if it still runs: for a test's cleanup."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log_file.close()

    def __enter__(self) -> 'LiveRun':
        return self

    def __exit__(self, *_: object) -> None:
        self.stop()


class BackgroundNode:
    """
    A node of the test's process in a context of its own, spun in a thread until
    :meth:`close`: a subclass makes its publishers and subscriptions, then calls
    :meth:`start_spinning`.
    """

    def __init__(self, name: str) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.node import Node

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node(name, context=self.context)

    def start_spinning(self) -> None:
        from rclpy.executors import SingleThreadedExecutor

        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self._executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._thread.join(timeout=10)
        self._executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


class Witness(BackgroundNode):
    """
    Every stamp published on some topics, as a second lossless subscriber sees them.

    Reliable and keep-all like the recorder, raw (no deserialisation, only the stamp is
    read), spinning in a thread of the test's process from before the system starts to
    after it ends: what the witness saw was published, so a bag holding less lost it and a
    bag holding more invented it. Being reliable, it takes part in the nodes' stop (they
    wait for its acknowledgements) without ever holding them back.
    """

    def __init__(self, topics: Sequence[str]) -> None:
        from rins_ros.cdr import stamp_ns
        from rins_ros.topics import LOSSLESS, contract_type, message_class

        super().__init__('reliability_witness')
        self._stamps: dict[str, list[int]] = {t: [] for t in topics}
        for topic in topics:
            msgtype = contract_type(topic)
            assert msgtype is not None, topic
            self.node.create_subscription(
                message_class(msgtype), topic,
                lambda data, seen=self._stamps[topic]: seen.append(stamp_ns(data)),
                LOSSLESS, raw=True)
        self.start_spinning()

    def stamps(self, topic: str) -> list[int]:
        """The stamps seen on ``topic`` so far, in arrival order."""
        return list(self._stamps[topic])

    def newest(self, topic: str) -> int:
        """The newest stamp seen on ``topic`` (-1 before any)."""
        seen = self._stamps[topic]
        return seen[-1] if seen else -1


@dataclass(frozen=True)
class BagStamps:
    """The bag times of each topic of a bag, read with rosbags (as every reader will)."""

    by_topic: dict[str, list[int]]

    def __getitem__(self, topic: str) -> list[int]:
        return self.by_topic.get(topic, [])

    def counts(self) -> dict[str, int]:
        return {t: len(s) for t, s in self.by_topic.items()}


def bag_stamps(bag: Path, topics: Sequence[str] | None = None) -> BagStamps:
    """Stamps per topic of a bag, in bag order (raises for an unreadable bag)."""
    from rins_bringup.bag import bag_topics, read_raw

    by_topic: dict[str, list[int]] = {t: [] for t in bag_topics(bag)}
    for topic, _, stamp, _ in read_raw(bag, list(topics) if topics else None):
        by_topic[topic].append(stamp)
    return BagStamps(by_topic)


def grid(first: int, last: int, period_ns: int = PERIOD_NS) -> list[int]:
    """Stamps ``k * period`` for k = first..last."""
    return [k * period_ns for k in range(first, last + 1)]


class Listener:
    """
    Every message of some topics, reliable and keep-all, in the test's own process.

    For a node's outputs (``/nav/fix``, ``/diagnostics``): volatile topics, so it must be
    matched with the publisher before the first message (:meth:`wait_matched`).
    """

    def __init__(self, topics: dict[str, type]) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from rins_ros.topics import LOSSLESS

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = Node('reliability_listener', context=self.context)
        self.messages: dict[str, list[object]] = {t: [] for t in topics}
        self.subscriptions = {
            topic: self.node.create_subscription(msg_type, topic, self.messages[topic].append,
                                                 LOSSLESS)
            for topic, msg_type in topics.items()}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition: Callable[[], bool], *, timeout_s: float, what: str
                   ) -> None:
        """Take messages until ``condition()``; fail naming ``what`` after ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f'{what}: not within {timeout_s:g} s'
            self.executor.spin_once(timeout_sec=0.02)

    def wait_matched(self, *, timeout_s: float, alive: Callable[[], bool]) -> None:
        """Wait until every subscription has a publisher (or the publisher's process died)."""
        self.spin_until(lambda: all(s.get_publisher_count() > 0
                                    for s in self.subscriptions.values()) or not alive(),
                        timeout_s=timeout_s, what='listener matched with its publishers')

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self) -> 'Listener':
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def stamp_ns(msg: object) -> int:
    """The header stamp of a message (rclpy or rosbags), in ns."""
    stamp = msg.header.stamp  # type: ignore[attr-defined]
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def copy_bag(bag: Path, to: Path) -> Path:
    """A copy of a bag folder (to damage it without touching the original)."""
    shutil.copytree(bag, to)
    return to
