"""
The turntable node: turns the IMU through a rotation scheme and publishes the gimbal angles.

In simulated time it is the time source: it publishes ``/clock`` and stamps joint state
``k`` with ``k * period`` exactly (integer nanoseconds, starting at 0).

With ``publish_tf`` it also publishes the frames of the IMU on the gimbals
(:mod:`rins_ros.turntable_model`): the two gimbal transforms on ``/tf`` with the joint
states (each one up to ``tf_rate_hz``), stamped like them, the fixed ones (the base, the
mounting) on ``/tf_static`` and the URDF on ``robot_description``; with ``tf_instances``
one such tree per IMU, each under its prefix. ``/clock`` goes with the joint states up to
``clock_rate_hz``.

Messages are published as serialised bytes filled from templates (:mod:`rins_ros.cdr`), a
batch of samples at a time: building and converting a Python message per sample cost more
than everything else the node does.

Before it publishes anything it makes sure it is the only time source on its DDS domain
(``check_domain``), and while it runs it watches its back-pressure consumers: one that makes
no progress for ``stall_timeout_s`` is named on the log and ``/diagnostics``; after
``stall_abort_s`` the node stops with :data:`EXIT_STALLED`, so the launcher closes the bag
and the run ends instead of hanging.
"""

from collections.abc import Mapping
import time
from typing import Any, NamedTuple

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from numpy.typing import NDArray
from rclpy._rclpy_pybind11 import RCLError
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from rins_core.config import (
    mounting_from_params,
    sample_period_ns,
    seconds_from_ns,
    turntable_from_params,
)
from rins_core.params import ParamError
from rins_core.schedule import check_sample_rate
from rins_core.turntable import MOUNTINGS, mounting_matrix
from rins_ros.cdr import CLOCK_FIELDS, JOINT_FIELDS, CdrTemplate, stamp_columns, tf_fields
from rins_ros.graph_check import DISCOVERY_S, domain_id, time_sources
from rins_ros.live_params import TURNTABLE_NODE_PARAMS
from rins_ros.node_main import run_node
from rins_ros.parameters import declare_and_validate
from rins_ros.progress import ProgressMonitor
from rins_ros.ros_conversions import (
    STATUS_ERROR,
    clock_message,
    diagnostic_array,
    joint_state_message,
    string_message,
    tf_message,
    transform_message,
)
from rins_ros.scheme_files import load_scheme
from rins_ros.topics import CLOCK, DIAGNOSTICS, JOINT_STATES, ROBOT_DESCRIPTION, TF, TF_STATIC
from rins_ros.turntable_model import gimbal_transforms, static_transforms, urdf

TICK_S = 0.01
"""Wall period of the publishing timer at full speed (``real_time_factor`` 0)."""

MIN_TICK_S = 0.001
"""Shortest timer period when paced: a paced run ticks once per sample (no shorter than
this), as a real IMU delivers them, rather than in bursts a best-effort subscriber with a
short queue would drop."""

EXIT_DOMAIN_TAKEN = 2
"""Exit status when another time source runs on the domain (a configuration error)."""

EXIT_STALLED = 3
"""Exit status when a back-pressure consumer stalled past ``stall_abort_s``."""

GRAPH_SETTLE_S = DISCOVERY_S
"""Wall seconds after start-up before the first sample, so the domain check has seen the
graph (it looks again on every tick until the first sample)."""


class TurntableNode(Node):
    """
    Virtual dual-axis turntable (rins_turntable).

    Publishes /turntable/joint_states (sensor_msgs/JointState: outer, inner; rad, rad/s) at
    rate_hz in simulated time, /clock when publish_clock is true, /diagnostics with the
    scheme, step and cycle, and with publish_tf /tf, /tf_static and robot_description.
    Parameters: scheme, rate_hz, real_time_factor, duration_s, the encoder and axis
    imperfections, the mounting, frame_prefix and tf_instances.
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__('turntable_node', **kwargs)  # type: ignore[arg-type]
        params = declare_and_validate(self, TURNTABLE_NODE_PARAMS)
        self._scheme = load_scheme(str(params['scheme']), name='turntable_node.scheme')
        self._turntable = turntable_from_params(params, self._scheme)
        self._period_ns = sample_period_ns(float(params['rate_hz']))
        check_sample_rate(self._scheme, float(params['rate_hz']), name='turntable_node.scheme')
        self._rng = np.random.default_rng(int(params['encoder_seed']))
        self._factor = float(params['real_time_factor'])
        duration_ns = round(float(params['duration_s']) * 1e9)
        self._last_k = duration_ns // self._period_ns if duration_ns > 0 else None
        self._publish_clock = bool(params['publish_clock'])
        self._diag_every = max(1, round(float(params['diagnostics_period_s']) * 1e9
                                        / self._period_ns))
        self._max_per_tick = int(params['max_samples_per_tick'])
        self._wait_for = int(params['wait_for_subscribers'])
        self._max_in_flight = int(params['max_in_flight'])
        self._finish_timeout = float(params['finish_timeout_s'])
        self._stall_timeout = float(params['stall_timeout_s'])
        self._stall_abort = float(params['stall_abort_s'])
        self._check_domain = bool(params['check_domain'])
        self._created = time.monotonic()
        self.exit_status: int | None = None
        """Set once the node has finished (0) or must stop (EXIT_*): the process ends so."""
        self._reported_stalls: set[str] = set()
        self._finished_at: float | None = None
        self._next_k = 0
        self._pending: list[_Sample] = []
        self._tf_trees = tf_trees(params) if params['publish_tf'] else []
        rate_hz = float(params['rate_hz'])
        self._clock_every = decimation(rate_hz, float(params['clock_rate_hz']),
                                       name='turntable_node.clock_rate_hz')
        self._tf_every = decimation(rate_hz, float(params['tf_rate_hz']),
                                    name='turntable_node.tf_rate_hz')
        self._joint_cdr = CdrTemplate(lambda: joint_state_message(0, 0.0, 0.0, 0.0, 0.0),
                                      JOINT_FIELDS)
        self._clock_cdr = CdrTemplate(lambda: clock_message(0), CLOCK_FIELDS)
        edges = [(parent, child) for prefix, _ in self._tf_trees
                 for parent, child, _ in gimbal_transforms(0.0, 0.0, prefix)]
        self._tf_cdr = CdrTemplate(
            lambda: tf_message([transform_message(0, parent, child, (0.0, 0.0, 0.0, 1.0))
                                for parent, child in edges]), tf_fields(len(edges))) \
            if edges else None
        self._joint_pub = self.create_publisher(JointState, JOINT_STATES.name,
                                                JOINT_STATES.qos)
        self._clock_pub = self.create_publisher(Clock, CLOCK.name, CLOCK.qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name,
                                               DIAGNOSTICS.qos)
        if self._tf_trees:
            self._tf_pub = self.create_publisher(TFMessage, TF.name, TF.qos)
            self._publish_fixed_frames()
        self._progress = ProgressMonitor(
            self, str(params['backpressure_consumers']).replace(' ', '').split(','))
        self._wall_start: float | None = None
        tick = TICK_S if self._factor == 0.0 else max(
            MIN_TICK_S, min(TICK_S, self._period_ns / 1e9 / self._factor))
        self._timer = self.create_timer(tick, self._tick)
        self.get_logger().info(
            f'scheme {self._scheme.name}: {len(self._scheme.moves)} moves, cycle '
            f'{self._scheme.cycle_duration:g} s, {1e9 / self._period_ns:g} Hz, '
            f'real_time_factor {self._factor:g}'
        )

    @property
    def finished(self) -> bool:
        """True once ``duration_s`` of simulated time has been published."""
        return (self._last_k is not None and self._next_k > self._last_k
                and not self._pending)

    def _due_sample(self) -> int:
        """
        Index of the last sample that may be published now.

        The simulated time that has come (``real_time_factor`` times the wall time since the
        start, or without limit at 0), capped at ``max_in_flight`` samples ahead of the
        slowest consumer.
        """
        assert self._wall_start is not None
        if self._factor == 0.0:
            due = self._next_k + self._max_per_tick - 1
        else:
            elapsed_ns = (time.monotonic() - self._wall_start) * self._factor * 1e9
            due = int(elapsed_ns // self._period_ns)
        slowest = self._progress.slowest_ns()
        if slowest is not None:
            slowest_k = slowest // self._period_ns if slowest >= 0 else -1
            due = min(due, slowest_k + self._max_in_flight)
        return due

    def _started(self) -> bool:
        """Start the clock once the expected subscribers listen and every consumer is ready."""
        if self._wall_start is None:
            if self._check_domain:
                others = time_sources(self)
                if others:
                    self.get_logger().error(
                        f'another time source runs on ROS_DOMAIN_ID {domain_id()}: '
                        + '; '.join(others) + '; refusing to start (stop it, or use another '
                        'domain)')
                    self._finish(EXIT_DOMAIN_TAKEN)
                    return False
                if time.monotonic() - self._created < GRAPH_SETTLE_S:
                    return False
            if self._joint_pub.get_subscription_count() < self._wait_for \
                    or not self._progress.all_ready():
                return False
            self._wall_start = time.monotonic()
        return True

    def _watch_stalls(self) -> None:
        """Name a consumer that makes no progress; stop the run once it is past the limit."""
        if not self._stall_timeout or self._next_k == 0:
            return
        published = (self._next_k - 1 - len(self._pending)) * self._period_ns
        stalled = self._progress.stalled(published, self._stall_timeout)
        for name, quiet in stalled.items():
            if name not in self._reported_stalls:
                self._reported_stalls.add(name)
                text = (f'consumer {name} has made no progress for {quiet:.0f} s (wall) at '
                        f'stamp {self._progress.lagging()[name]} ns; samples up to '
                        f'{published} ns wait for it')
                self.get_logger().error(text)
                self._diag_pub.publish(diagnostic_array(
                    published, 'turntable', {'stalled_consumer': name, 'quiet_s': quiet},
                    level=STATUS_ERROR, message=text))
        self._reported_stalls &= set(stalled)
        if self._stall_abort and any(q > self._stall_abort for q in stalled.values()):
            names = ', '.join(n for n, q in stalled.items() if q > self._stall_abort)
            self.get_logger().error(f'stopping the run: {names} stalled for more than '
                                    f'{self._stall_abort:g} s (stall_abort_s)')
            self._finish(EXIT_STALLED)

    def _consumers_done(self) -> bool:
        """Whether, after the last sample, every back-pressure consumer has finished it."""
        slowest = self._progress.slowest_ns()
        assert self._last_k is not None
        if slowest is None or slowest >= self._last_k * self._period_ns:
            return True
        if self._finished_at is None:
            self._finished_at = time.monotonic()
        if time.monotonic() - self._finished_at > self._finish_timeout:
            self.get_logger().error(
                f'consumers did not finish within {self._finish_timeout:g} s: '
                f'{self._progress.lagging()} (stamps in ns)')
            return True
        return False

    def _finish(self, status: int) -> None:
        """Stop publishing; the process then ends with ``status`` (:attr:`exit_status`)."""
        self._timer.cancel()
        self.exit_status = status

    def _tick(self) -> None:
        if self.exit_status is not None or not self._started():
            return
        self._watch_stalls()
        if self.exit_status is not None:
            return
        if not self._pending:
            last = min(self._due_sample(), self._next_k + self._max_per_tick - 1)
            if self._last_k is not None:
                last = min(last, self._last_k)
            if last < self._next_k:
                if self.finished and self._consumers_done():
                    self.get_logger().info('duration reached; stopping')
                    self._finish(0)
                return
            self._pending = self._samples(self._next_k, last)
            self._next_k = last + 1
        self._publish_pending()

    def _publish_fixed_frames(self) -> None:
        """The latched parts: /tf_static of every tree and each tree's robot_description."""
        static = [transform_message(0, parent, child, q)
                  for prefix, C_m_p in self._tf_trees
                  for parent, child, q in static_transforms(C_m_p, prefix)]
        latched = self.create_publisher(TFMessage, TF_STATIC.name, TF_STATIC.qos)
        latched.publish(tf_message(static))
        self._latched = [latched]
        for prefix, C_m_p in self._tf_trees:
            # One tree: robot_description beside the node; several: one per instance.
            name = ROBOT_DESCRIPTION.name if len(self._tf_trees) == 1 else \
                f'/{prefix}/{ROBOT_DESCRIPTION.name}'
            publisher = self.create_publisher(String, name, ROBOT_DESCRIPTION.qos)
            publisher.publish(string_message(urdf(C_m_p)))
            self._latched.append(publisher)

    def _samples(self, first: int, last: int) -> list['_Sample']:
        """
        The serialised messages of samples ``first..last`` (encoder noise drawn once).

        Joint states for all, ``/tf`` and ``/clock`` for those on their decimated grids.
        """
        k = np.arange(first, last + 1)
        stamps = k * self._period_ns
        n = len(stamps)
        state = self._turntable.state(seconds_from_ns(stamps))
        alpha, beta = self._turntable.encoder_readings(state.alpha, state.beta, self._rng)
        sec, nanosec = stamp_columns(stamps)
        joints = self._joint_cdr.rows(n, sec=sec, nanosec=nanosec, alpha=alpha, beta=beta,
                                      alpha_rate=state.alpha_rate, beta_rate=state.beta_rate)
        clocks = self._clock_cdr.rows(n, sec=sec, nanosec=nanosec)
        transforms = None
        if self._tf_cdr is not None:
            # The transforms use the encoder angles, as the joint states (and the navigator) do.
            rotations = [q for prefix, _ in self._tf_trees
                         for _, _, q in gimbal_transforms(alpha, beta, prefix)]
            transforms = self._tf_cdr.rows(
                n, **{f'{part}{i}': value for i in range(len(rotations))
                      for part, value in (('sec', sec), ('nanosec', nanosec))},
                **{f'q{i}{a}': q[:, j] for i, q in enumerate(rotations)
                   for j, a in enumerate('xyzw')})
        return [
            _Sample(stamp, joints[i].tobytes(), int(state.step[i]), int(state.cycle[i]),
                    float(alpha[i]), float(beta[i]),
                    transforms[i].tobytes() if transforms is not None
                    and kk % self._tf_every == 0 else None,
                    clocks[i].tobytes() if self._publish_clock and kk % self._clock_every == 0
                    else None)
            for i, (kk, stamp) in enumerate(zip(k.tolist(), stamps.tolist(), strict=True))
        ]

    def _publish_pending(self) -> None:
        """
        Publish the pending samples in order, stopping at back-pressure.

        A keep-all writer whose readers lag reports back-pressure by failing the publish;
        the rest then waits for the next tick (after the executor has run the other
        callbacks), so nothing is ever dropped or reordered.
        """
        done = 0
        for sample in self._pending:
            try:
                self._joint_pub.publish(sample.joint_state)
            except RCLError:
                break
            done += 1
            if sample.transforms is not None:
                self._tf_pub.publish(sample.transforms)
            if sample.clock is not None:
                self._clock_pub.publish(sample.clock)
            stamp_ns = sample.stamp_ns
            if (stamp_ns // self._period_ns) % self._diag_every == 0:
                self._diag_pub.publish(diagnostic_array(stamp_ns, 'turntable', {
                    'scheme': self._scheme.name, 'step': sample.step, 'cycle': sample.cycle,
                    'alpha_rad': sample.alpha, 'beta_rad': sample.beta,
                }))
        del self._pending[:done]


class _Sample(NamedTuple):
    """One sample's serialised messages (None: not on its topic's grid) and its state."""

    stamp_ns: int
    joint_state: bytes
    step: int
    cycle: int
    alpha: float
    beta: float
    transforms: bytes | None
    clock: bytes | None


def decimation(rate_hz: float, topic_rate_hz: float, *, name: str) -> int:
    """
    Every how many samples a topic limited to ``topic_rate_hz`` goes out (1: every one).

    A topic rate at or above the sample rate (or 0) takes every sample; a lower one must
    divide the sample rate, so that its messages fall on the same samples in every run.

    Raises
    ------
    ParamError
        Naming ``name`` for a rate that does not divide the sample rate.
    """
    if topic_rate_hz <= 0.0 or topic_rate_hz >= rate_hz:
        return 1
    every = round(rate_hz / topic_rate_hz)
    if abs(every * topic_rate_hz - rate_hz) > 1e-9 * rate_hz:
        raise ParamError(f'{name} = {topic_rate_hz!r}: allowed: 0, at least rate_hz '
                         f'({rate_hz:g}), or rate_hz divided by a whole number')
    return every


def tf_trees(params: Mapping[str, Any]) -> list[tuple[str, NDArray[np.float64]]]:
    """
    The frame trees to publish: (frame prefix, C_m_p) per IMU on the turntable.

    Raises
    ------
    ParamError
        For a ``tf_instances`` entry that is not ``prefix=mounting`` with a named mounting.
    """
    text = str(params['tf_instances']).strip()
    if not text:
        return [(str(params['frame_prefix']), mounting_from_params(params)[1])]
    trees = []
    for item in text.split(','):
        prefix, _, mount = item.strip().partition('=')
        if not prefix.strip('/') or mount not in MOUNTINGS or any(
                c in prefix for c in ' =,'):
            raise ParamError(f'turntable_node.tf_instances = {text!r}: allowed: a comma list '
                             'of prefix=mounting, mounting one of ' + ', '.join(MOUNTINGS))
        trees.append((prefix.strip('/'), mounting_matrix(mount)))
    if len({p for p, _ in trees}) != len(trees):
        raise ParamError(f'turntable_node.tf_instances = {text!r}: a prefix is given twice')
    return trees


def main() -> None:
    """Entry point of ``ros2 run rins_turntable turntable_node``."""
    raise SystemExit(run_node(TurntableNode))
