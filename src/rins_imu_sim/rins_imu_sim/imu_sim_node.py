"""
The IMU simulator node: true and measured IMU samples driven by the turntable's joint states.

The joint-state stream is the time base. Each joint state stamped ``t_k`` (after the first)
closes the sample interval ``(t_(k-1), t_k]``: the core's
:meth:`~rins_core.imu_truth.TruthGenerator.increments_at_ticks` integrates the vehicle
scenario and the gimbals, turning at constant rate between the two joint states (exact for
the turntable's ideal profiles, which change rate only on ticks; for trapezoidal profiles
the samples containing an acceleration phase err by up to ``g h a h^2 / 8`` in ``dv``,
2e-8 m/s for 1 deg/s^2 at 100 Hz, see :mod:`rins_core.imu_truth`), and the
:class:`~rins_core.imu_model.ImuErrorInjector` adds the IMU errors sample by sample. Its
state carries across callbacks, so for the same seed the stream equals the batch run's.

The gimbal angles are the ones the joint states carry, i.e. the encoder readings (exact
when the turntable has no encoder imperfections); the gimbal axes are taken as orthogonal.

The truth topics go with the samples up to ``truth_rate_hz``. Samples are computed a batch
at a time (:mod:`rins_ros.batching`) and published as serialised bytes filled from
templates (:mod:`rins_ros.cdr`): the per-call costs of the core and of building and
converting a Python message per sample cost more than the sample's physics.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from nav_msgs.msg import Odometry
import numpy as np
from numpy.typing import NDArray
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState, NavSatFix

from rins_core.config import (
    NANOSECONDS_PER_SECOND,
    imu_errors_from_params,
    mounting_from_params,
    seconds_from_ns,
)
from rins_core.imu_model import ImuErrorInjector, imu_message_covariances
from rins_core.imu_truth import TruthGenerator
from rins_core.params import ParamError
from rins_core.rep103 import odometry_arrays
from rins_core.trajectory import scenario_from_params
from rins_core.units import DEG
from rins_ros.batching import SampleBatcher
from rins_ros.cdr import (
    FIX_FIELDS,
    IMU_FIELDS,
    ODOMETRY_FIELDS,
    CdrError,
    CdrTemplate,
    read_joint_state,
    stamp_columns,
)
from rins_ros.live_params import IMU_SIM_NODE_PARAMS
from rins_ros.node_main import run_node
from rins_ros.parameters import declare_and_validate
from rins_ros.progress import ProgressReporter, full_name
from rins_ros.ros_conversions import (
    IMU_FRAME,
    TRUTH_COVARIANCE_36,
    diagnostic_array,
    imu_message,
    joint_reading_values,
    navsatfix_message,
    odometry_message,
    time_from_ns,
)
from rins_ros.topics import (
    DIAGNOSTICS,
    IMU_DTHETA,
    IMU_DV,
    IMU_RAW,
    JOINT_STATES,
    TRUTH_FIX,
    TRUTH_ODOMETRY,
)
from rins_ros.turntable_model import frame

NODE_NAME = 'imu_sim_node'

OK, WARN = 0, 1
"""diagnostic_msgs/DiagnosticStatus levels."""

DIAGNOSTICS_PERIOD_NS = 250_000_000
"""Simulated time between routine /diagnostics messages (4 per simulated second)."""


class ImuSimNode(Node):
    """
    Navigation-grade IMU simulator (rins_imu_sim).

    Subscribes /turntable/joint_states; per joint state after the first publishes the
    sample of the interval ending at its stamp on /imu/data_raw (sensor_msgs/Imu in
    imu_link: interval-mean rates dtheta/dt, dv/dt), the truth on /truth/odometry and
    /truth/fix, optionally /imu/dtheta and /imu/dv (publish_increments), and /diagnostics;
    reports the last joint state it has processed on /rins/progress (the time source's
    back-pressure). A gap, duplicate or out-of-order stamp is logged and reported, never
    filled in.
    Parameters: mounting, scenario, IMU errors, errors (selection), seed.
    """

    def __init__(self, **kwargs: object) -> None:
        super().__init__(NODE_NAME, **kwargs)  # type: ignore[arg-type]
        params = declare_and_validate(self, IMU_SIM_NODE_PARAMS)
        try:
            self._mount, self._C_m_p = mounting_from_params(params)
            self._scenario = scenario_from_params(params, section=NODE_NAME)
            self._model = imu_errors_from_params(params)
        except ValueError as exc:
            # The builders' cross-parameter checks name the parameter ('errors = ...',
            # 'mount_matrix = ...'), not always the node, and some raise ValueError subclasses
            # that run_node would not report as a configuration error.
            text = str(exc)
            raise ParamError(text if text.startswith(NODE_NAME + '.')
                             else f'{NODE_NAME}.{text}') from exc
        self._selection = str(params['errors'])
        self._frame_prefix = str(params['frame_prefix'])
        self._error_draw = str(params['error_draw'])
        self._publish_increments = bool(params['publish_increments'])
        self._truth_rate_hz = float(params['truth_rate_hz'])
        self._truth_every = 1
        zeros = (0.0, 0.0, 0.0)
        prefix = self._frame_prefix
        self._odometry_cdr = CdrTemplate(
            lambda: odometry_message(0, zeros, (0.0, 0.0, 0.0, 1.0), zeros, zeros,
                                     TRUTH_COVARIANCE_36, TRUTH_COVARIANCE_36,
                                     frame_prefix=prefix), ODOMETRY_FIELDS)
        self._fix_cdr = CdrTemplate(
            lambda: navsatfix_message(0, 0.0, 0.0, 0.0, zeros, frame_prefix=prefix),
            FIX_FIELDS)
        self._imu_cdr: CdrTemplate | None = None
        lat0, lon0, h0 = self._scenario.position(0.0)
        self._origin = (float(lat0), float(lon0), float(h0))
        # Built from the first interval: the joint-state period is the sample period.
        self._period_ns: int | None = None
        self._truth: TruthGenerator | None = None
        self._injector: ImuErrorInjector | None = None
        self._gyro_var: list[float] = []
        self._accel_var: list[float] = []
        self._previous: tuple[int, float, float] | None = None
        self._samples = 0
        self._anomalies = 0
        self._last_anomaly = ''
        self._rate_bound_exceeded = 0
        self._next_diag_ns = 0
        self._imu_pub = self.create_publisher(Imu, IMU_RAW.name, IMU_RAW.qos)
        self._odom_pub = self.create_publisher(Odometry, TRUTH_ODOMETRY.name,
                                               TRUTH_ODOMETRY.qos)
        self._fix_pub = self.create_publisher(NavSatFix, TRUTH_FIX.name, TRUTH_FIX.qos)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS.name,
                                               DIAGNOSTICS.qos)
        if self._publish_increments:
            self._dtheta_pub = self.create_publisher(Vector3Stamped, IMU_DTHETA.name,
                                                     IMU_DTHETA.qos)
            self._dv_pub = self.create_publisher(Vector3Stamped, IMU_DV.name, IMU_DV.qos)
        self._progress = ProgressReporter(self, full_name(self))
        self._reported_ns = -1
        # Samples waiting for their batch (rins_ros.batching): (k, start angles, end angles).
        self._queued: list[tuple[int, tuple[float, float], tuple[float, float]]] = []
        self._batcher = SampleBatcher(self, self._work)
        self.create_subscription(JointState, JOINT_STATES.name, self._on_joint_state,
                                 JOINT_STATES.qos, raw=True)
        self.get_logger().info(
            f'mount {self._mount}, errors {self._selection}, error draw {self._error_draw}, '
            f'seed {self._model.seed}; '
            'waiting for /turntable/joint_states')

    @property
    def samples(self) -> int:
        """IMU samples published so far."""
        return self._samples

    @property
    def anomalies(self) -> int:
        """Gaps, duplicates and out-of-order stamps seen so far."""
        return self._anomalies

    @property
    def truth(self) -> TruthGenerator | None:
        """The truth generator (None until the sample period is known)."""
        return self._truth

    def _on_joint_state(self, data: bytes) -> None:
        # A raw subscription: the numbers read from the CDR bytes, no rclpy message built.
        self._consume(data)
        self._batcher.added()

    def _work(self) -> None:
        """The queued samples out, then tell the time source how far this node has got."""
        self._publish_queued()
        if self._previous is not None and self._previous[0] > self._reported_ns:
            self._reported_ns = self._previous[0]
            self._progress.report(self._reported_ns)

    def _consume(self, data: bytes) -> None:
        try:
            reading = read_joint_state(data)
        except CdrError as exc:
            self._anomaly(self._previous[0] if self._previous else 0,
                          f'ignored joint state: {exc}')
            return
        try:
            stamp_ns, alpha, beta, _, _ = joint_reading_values(reading, rates=False)
        except ValueError as exc:
            self._anomaly(reading.stamp_ns, f'ignored joint state: {exc}')
            return
        previous = self._previous
        if previous is None:
            self._previous = (stamp_ns, alpha, beta)
            return
        step_ns = stamp_ns - previous[0]
        if step_ns <= 0:
            kind = 'duplicate' if step_ns == 0 else 'out-of-order'
            self._anomaly(stamp_ns, f'{kind} joint state stamp {stamp_ns} ns after '
                          f'{previous[0]} ns; ignored')
            return
        if self._period_ns is None:
            if not self._start(previous[0], step_ns):
                self._previous = (stamp_ns, alpha, beta)
                return
        period_ns = self._period_ns
        assert period_ns is not None
        if step_ns != period_ns or stamp_ns % period_ns != 0:
            # Not one period later (missing joint states or a stamp off the sample grid):
            # no sample is invented; the stream resumes from this joint state.
            self._anomaly(stamp_ns, f'gap in joint states: {previous[0]} ns -> {stamp_ns} ns '
                          f'({step_ns} ns, period {period_ns} ns); no sample for it')
            self._previous = (stamp_ns, alpha, beta)
            return
        self._previous = (stamp_ns, alpha, beta)
        self._queued.append((stamp_ns // period_ns, previous[1:], (alpha, beta)))

    def _start(self, first_ns: int, period_ns: int) -> bool:
        """Build the core objects for the sample period of the first interval."""
        if NANOSECONDS_PER_SECOND % period_ns != 0 or first_ns % period_ns != 0:
            self._anomaly(first_ns + period_ns, f'first joint-state interval {period_ns} ns '
                          f'from {first_ns} ns: the stamps must be multiples of a period '
                          'that divides 1 s; waiting for another')
            return False
        rate_hz = NANOSECONDS_PER_SECOND / period_ns
        self._period_ns = period_ns
        self._truth = TruthGenerator(self._scenario, None, self._C_m_p, rate_hz)
        self._injector = ImuErrorInjector(self._model, rate_hz)
        gyro_cov, accel_cov = imu_message_covariances(self._model, rate_hz)
        self._gyro_var = [float(v) for v in np.diag(gyro_cov)]
        self._accel_var = [float(v) for v in np.diag(accel_cov)]
        zeros = (0.0, 0.0, 0.0)
        self._imu_cdr = CdrTemplate(
            lambda: imu_message(0, zeros, zeros, self._gyro_var, self._accel_var,
                                frame_prefix=self._frame_prefix), IMU_FIELDS)
        truth_rate = self._truth_rate_hz
        if 0.0 < truth_rate < rate_hz:
            every = round(rate_hz / truth_rate)
            if abs(every * truth_rate - rate_hz) > 1e-9 * rate_hz:
                self.get_logger().error(
                    f'{NODE_NAME}.truth_rate_hz = {truth_rate:g} does not divide the IMU rate '
                    f'({rate_hz:g} Hz); the truth topics go with every sample')
                every = 1
            self._truth_every = every
        self.get_logger().info(
            f'sample period {period_ns} ns ({rate_hz:g} Hz) from the joint states; '
            f'{self._truth.nodes} quadrature nodes, bound {self._truth.error_bound:.1e}')
        return True

    def _publish_queued(self) -> None:
        """Compute and publish the queued samples, a run of consecutive samples at a time."""
        queued, self._queued = self._queued, []
        first = 0
        for i in range(1, len(queued) + 1):
            if i == len(queued) or queued[i][0] != queued[i - 1][0] + 1:
                self._publish_run(queued[first:i])
                first = i

    def _publish_run(self, run: list[tuple[int, tuple[float, float], tuple[float, float]]]
                     ) -> None:
        """
        Samples ``k .. k + N - 1`` from their joint states: one call into the core for all.

        The core's increments and errors do not depend on how the samples are grouped (its
        chunking tests), so the stream is the one of sample-by-sample calls.
        """
        truth, injector, period_ns = self._truth, self._injector, self._period_ns
        imu_cdr = self._imu_cdr
        assert truth is not None and injector is not None and period_ns is not None
        assert imu_cdr is not None
        k = np.array([sample[0] for sample in run], dtype=np.int64)
        # The angles at the ticks k0 .. k0 + N: each sample's start is its predecessor's end.
        alpha = np.array([run[0][1][0]] + [sample[2][0] for sample in run])
        beta = np.array([run[0][1][1]] + [sample[2][1] for sample in run])
        dt = period_ns / NANOSECONDS_PER_SECOND
        # The quadrature's node count assumed slower gimbals: still integrated, flagged.
        self._rate_bound_exceeded += int(np.count_nonzero(
            np.abs(np.diff(alpha)) + np.abs(np.diff(beta)) > truth.max_gimbal_rate * dt))
        chunk = truth.increments_at_ticks(int(k[0]) - 1, alpha, beta)
        dtheta, dv = injector.apply(chunk.dtheta_m, chunk.dv_m)
        w = dtheta / dt
        a = dv / dt
        stamps = k * period_ns
        sec, nanosec = stamp_columns(stamps)
        imu_rows = imu_cdr.rows(len(k), sec=sec, nanosec=nanosec, wx=w[:, 0], wy=w[:, 1],
                                wz=w[:, 2], ax=a[:, 0], ay=a[:, 1], az=a[:, 2])
        with_truth = np.flatnonzero(k % self._truth_every == 0)
        truth_rows = dict(zip(with_truth.tolist(), zip(*self._truth_rows(stamps[with_truth]),
                                                       strict=True), strict=True))
        for i, stamp_ns in enumerate(stamps.tolist()):
            self._imu_pub.publish(imu_rows[i].tobytes())
            if self._publish_increments:
                self._dtheta_pub.publish(vector3_stamped(stamp_ns, dtheta[i],
                                                         self._frame_prefix))
                self._dv_pub.publish(vector3_stamped(stamp_ns, dv[i], self._frame_prefix))
            if i in truth_rows:
                odometry, fix = truth_rows[i]
                self._odom_pub.publish(odometry)
                self._fix_pub.publish(fix)
            self._samples += 1
            if stamp_ns >= self._next_diag_ns:
                self._next_diag_ns = stamp_ns + DIAGNOSTICS_PERIOD_NS
                self._publish_diagnostics(stamp_ns)

    def _truth_rows(self, stamps_ns: NDArray[np.int64]) -> tuple[list[bytes], list[bytes]]:
        """/truth/odometry and /truth/fix at the stamps, as the batch bags write them."""
        if len(stamps_ns) == 0:
            return [], []
        sc = self._scenario
        t = seconds_from_ns(stamps_ns)
        lat, lon, h = (np.asarray(x, dtype=np.float64).reshape(-1) for x in sc.position(t))
        p, q, v, w = odometry_arrays(lat, lon, h, sc.C_b_n(t), sc.velocity_n(t), sc.w_nb_b(t),
                                     origin=self._origin)
        n = len(stamps_ns)
        sec, nanosec = stamp_columns(stamps_ns)
        odometry = self._odometry_cdr.rows(
            n, sec=sec, nanosec=nanosec, px=p[:, 0], py=p[:, 1], pz=p[:, 2], qx=q[:, 0],
            qy=q[:, 1], qz=q[:, 2], qw=q[:, 3], vx=v[:, 0], vy=v[:, 1], vz=v[:, 2],
            wx=w[:, 0], wy=w[:, 1], wz=w[:, 2])
        fix = self._fix_cdr.rows(n, sec=sec, nanosec=nanosec, lat=lat / DEG, lon=lon / DEG,
                                 alt=h)
        return [r.tobytes() for r in odometry], [r.tobytes() for r in fix]

    def _status(self) -> dict[str, object]:
        return {
            'samples': self._samples, 'last_stamp_ns': self._previous[0] if self._previous
            else -1, 'errors': self._selection, 'error_draw': self._error_draw,
            'mount': self._mount,
            'seed': self._model.seed, 'period_ns': self._period_ns or 0,
            'anomalies': self._anomalies, 'last_anomaly': self._last_anomaly,
            'gimbal_rate_bound_exceeded': self._rate_bound_exceeded,
        }

    def _publish_diagnostics(self, stamp_ns: int) -> None:
        warn = bool(self._anomalies or self._rate_bound_exceeded)
        self._diag_pub.publish(diagnostic_array(
            stamp_ns, 'imu_sim', self._status(), level=WARN if warn else OK,
            message='input anomalies (see last_anomaly)' if warn else 'ok'))

    def _anomaly(self, stamp_ns: int, text: str) -> None:
        """Log an input anomaly and report it on /diagnostics at once (after what came before)."""
        self._publish_queued()
        self._anomalies += 1
        self._last_anomaly = text
        self.get_logger().warning(text)
        self._publish_diagnostics(max(stamp_ns, 0))


def vector3_stamped(stamp_ns: int, vector: np.ndarray, frame_prefix: str = '') -> Vector3Stamped:
    """An increment as ``geometry_msgs/Vector3Stamped`` in ``imu_link``."""
    msg = Vector3Stamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.header.frame_id = frame(frame_prefix, IMU_FRAME)
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in vector)
    return msg


def main() -> None:
    """Entry point of ``ros2 run rins_imu_sim imu_sim_node``."""
    raise SystemExit(run_node(ImuSimNode))
