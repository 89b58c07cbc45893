"""
Write a batch run's outputs to a bag with the topics of the live system.

The messages are the ones the live nodes publish (same builders in
:mod:`rins_ros.ros_conversions`), serialised a chunk at a time by
:class:`~rins_bringup.bag.CdrBatch`. At the output rate the bag also holds ``/tf`` (the
gimbal transforms from the encoder angles, and ``odom -> base_link`` from the navigation),
and once ``/tf_static`` and ``robot_description`` (:mod:`rins_ros.turntable_model`), so a
viewer shows the gimbals turn and the vehicle move.

With the Kalman filter (``start: align``, or ``filter_enabled``) ``/nav/odometry`` and
``/nav/fix`` carry the filter's covariance as the live nav node's do
(:func:`rins_core.nav_covariance.output_covariances`, the same ``ros_covariances``), and
during the alignment ``/nav/fix`` is STATUS_NO_FIX at the mooring position with the
covariance unknown and there is no ``/nav/odometry``, as live. One difference: the batch
filter keeps its full covariance only every ``covariance_every_s`` (60 s) of the navigation
and at every measurement epoch (the live one at every filter epoch), so an output carries
the covariance of the last such epoch at or before it, up to 60 s old, mapped with the
output's own state (docs/design.md section 8.8).
"""

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rins_bringup.bag import BagWriter, CdrBatch, rosbags_message, serialize
from rins_core.batch import OutputChunk
from rins_core.filter_nav import FilterSettings
from rins_core.nav_covariance import output_covariances
from rins_core.pipeline import BackgroundWorker
from rins_core.rep103 import odometry_arrays
from rins_core.turntable import C_p_b
from rins_core.units import DEG
from rins_ros.cdr import FIX_FIELDS, IMU_FIELDS, JOINT_FIELDS, ODOMETRY_FIELDS, tf_fields
from rins_ros.ros_conversions import (
    TRUTH_COVARIANCE_36,
    imu_message,
    joint_state_message,
    navsatfix_message,
    odometry_message,
)
from rins_ros.topics import (
    IMU_RAW,
    JOINT_STATES,
    NAV_FIX,
    NAV_ODOMETRY,
    ROBOT_DESCRIPTION,
    TF,
    TF_STATIC,
    TRUTH_FIX,
    TRUTH_ODOMETRY,
)
from rins_ros.turntable_model import (
    BASE_LINK,
    INNER_GIMBAL,
    ODOM,
    OUTER_GIMBAL,
    TURNTABLE_BASE,
    gimbal_transforms,
    static_transforms,
    urdf,
)

NAV_ODOMETRY_TOPIC = NAV_ODOMETRY.resolve()
NAV_FIX_TOPIC = NAV_FIX.resolve()
TRUTH_ODOMETRY_TOPIC = TRUTH_ODOMETRY.resolve()
TRUTH_FIX_TOPIC = TRUTH_FIX.resolve()
JOINT_STATES_TOPIC = JOINT_STATES.resolve()
IMU_TOPIC = IMU_RAW.resolve()
TOPICS = {t.resolve(): t.msgtype
          for t in (NAV_ODOMETRY, NAV_FIX, TRUTH_ODOMETRY, TRUTH_FIX, JOINT_STATES, TF,
                    TF_STATIC, ROBOT_DESCRIPTION)}

_TF_EDGES = ((TURNTABLE_BASE, OUTER_GIMBAL), (OUTER_GIMBAL, INNER_GIMBAL), (ODOM, BASE_LINK))
# The filter's covariances in the messages (row-major, as the messages hold them).
_ODOMETRY_COVARIANCE_FIELDS = {
    **ODOMETRY_FIELDS,
    **{f'pc{i}': (f'pose.covariance[{i}]', 'f8') for i in range(36)},
    **{f'tc{i}': (f'twist.covariance[{i}]', 'f8') for i in range(36)},
}
_FIX_COVARIANCE_FIELDS = {**FIX_FIELDS,
                          **{f'c{i}': (f'position_covariance[{i}]', 'f8') for i in range(9)}}
_TF_FIELDS = tf_fields(3, translated=(2,))


def _tf_template(edges: tuple[tuple[str, str], ...]) -> object:
    """A TFMessage of identity transforms along ``edges`` (rosbags types: tf2_msgs)."""
    def stamped(parent: str, child: str) -> object:
        return rosbags_message(
            'geometry_msgs/msg/TransformStamped',
            header=rosbags_message('std_msgs/msg/Header',
                                   stamp=rosbags_message('builtin_interfaces/msg/Time', sec=0,
                                                         nanosec=0), frame_id=parent),
            child_frame_id=child,
            transform=rosbags_message(
                'geometry_msgs/msg/Transform',
                translation=rosbags_message('geometry_msgs/msg/Vector3', x=0.0, y=0.0, z=0.0),
                rotation=rosbags_message('geometry_msgs/msg/Quaternion', x=0.0, y=0.0, z=0.0,
                                         w=1.0)))

    return rosbags_message('tf2_msgs/msg/TFMessage',
                           transforms=[stamped(parent, child) for parent, child in edges])

def estimated_bag_bytes(n_samples: int, output_every: int, *, record_imu: bool) -> int:
    """
    Upper bound of a batch bag's size (uncompressed messages and their MCAP records).

    Per output sample: nav and truth odometry and fix, and the joint state; with
    ``record_imu`` every sample's IMU message and joint state instead of the decimated one.
    """
    from rins_bringup.bag import serialize
    from rins_bringup.mcap import MESSAGE_OVERHEAD

    zeros = (0.0, 0.0, 0.0)
    record = MESSAGE_OVERHEAD + 16  # a message record and its index entry
    odometry = len(serialize(odometry_message(0, zeros, (0, 0, 0, 1), zeros, zeros))) + record
    fix = len(serialize(navsatfix_message(0, 0.0, 0.0, 0.0, zeros))) + record
    joint = len(serialize(joint_state_message(0, 0.0, 0.0, 0.0, 0.0))) + record
    imu = len(serialize(imu_message(0, zeros, zeros, zeros, zeros))) + record
    outputs = n_samples // output_every
    total = outputs * 2 * (odometry + fix)
    total += (n_samples + 1) * (imu + joint) if record_imu else outputs * joint
    return total


def _stamps(sample: NDArray[np.int64], period_ns: int) -> tuple[NDArray[np.int64], ...]:
    stamp_ns = sample.astype(np.int64) * period_ns
    sec, nanosec = np.divmod(stamp_ns, 1_000_000_000)
    return stamp_ns, sec, nanosec


class BatchBagSink:
    """
    ``on_chunk`` callback of :func:`rins_core.batch.run_batch` writing a bag, in a thread.

    Parameters
    ----------
    path : bag directory to create
    period_ns : IMU sample period (stamps are ``k * period_ns``)
    origin : (latitude, longitude, height) of the local ENU frame, rad and m
    record_imu : also write /imu/data_raw, and /turntable/joint_states, at the full rate
        (from sample 0: what the live nodes publish, so ``rins nav`` can navigate the bag)
    imu_variances : per-sample (angular velocity, linear acceleration) variances (3 each)
    C_m_p : (3, 3), the mounting: the fixed transform and the URDF of ``/tf_static`` and
        ``robot_description``
    nav_filter : FilterSettings of a run with the filter (its outputs carry ``nav_P``):
        covariances in ``/nav/odometry`` and ``/nav/fix``, and with ``start='align'`` the
        STATUS_NO_FIX fixes of the alignment; None: covariances unknown
    output_every : samples between outputs (the alignment's NO_FIX fixes)
    held_sigma : m and m/s, the held height's and vertical velocity's standard deviations
        in the covariances (``nav_node.held_height_sigma_m``, ``held_vertical_velocity_
        sigma_mps``)
    """

    def __init__(self, path: str | Path, *, period_ns: int,
                 origin: tuple[float, float, float], record_imu: bool = False,
                 imu_variances: tuple[list[float], list[float]] = ([0.0] * 3, [0.0] * 3),
                 C_m_p: NDArray[np.float64] | None = None,
                 nav_filter: FilterSettings | None = None, output_every: int = 100,
                 held_sigma: tuple[float, float] = (1.0, 0.01)) -> None:
        self._period_ns = period_ns
        self._filter = nav_filter
        self._layout = nav_filter.layout() if nav_filter is not None else None
        self._output_every = output_every
        self._held_sigma = held_sigma
        self._C_m_p = np.eye(3) if C_m_p is None else np.asarray(C_m_p, dtype=np.float64)
        self._aligning_written = False
        self._origin = origin
        self._record_imu = record_imu
        self._bag = BagWriter(path)
        # Serialising and compressing run beside the simulation: numpy, zstd and the CRC
        # release the GIL, so they take the other core's share while the kernels run.
        self._writer = BackgroundWorker(self.write, name='bag writer')
        for topic, msgtype in TOPICS.items():
            self._bag.add_topic(topic, msgtype)
        zeros = (0.0, 0.0, 0.0)
        if nav_filter is None:
            self._nav_odometry = CdrBatch(
                lambda: odometry_message(0, zeros, (0, 0, 0, 1), zeros, zeros),
                ODOMETRY_FIELDS)
            self._nav_fix = CdrBatch(lambda: navsatfix_message(0, 0.0, 0.0, 0.0), FIX_FIELDS)
        else:
            known = [0.0] * 36
            self._nav_odometry = CdrBatch(
                lambda: odometry_message(0, zeros, (0, 0, 0, 1), zeros, zeros, known, known),
                _ODOMETRY_COVARIANCE_FIELDS)
            self._nav_fix = CdrBatch(
                lambda: navsatfix_message(0, 0.0, 0.0, 0.0, position_covariance_enu=[0.0] * 9),
                _FIX_COVARIANCE_FIELDS)
        self._truth_odometry = CdrBatch(
            lambda: odometry_message(0, zeros, (0, 0, 0, 1), zeros, zeros,
                                     TRUTH_COVARIANCE_36, TRUTH_COVARIANCE_36),
            ODOMETRY_FIELDS)
        self._truth_fix = CdrBatch(lambda: navsatfix_message(0, 0.0, 0.0, 0.0, zeros),
                                   FIX_FIELDS)
        self._joints = CdrBatch(lambda: joint_state_message(0, 0.0, 0.0, 0.0, 0.0),
                                JOINT_FIELDS)
        self._tf = CdrBatch(lambda: _tf_template(_TF_EDGES), _TF_FIELDS)
        mounting = np.eye(3) if C_m_p is None else np.asarray(C_m_p, dtype=np.float64)
        fixed = static_transforms(mounting)
        static = _tf_template(tuple((parent, child) for parent, child, _ in fixed))
        for i, (_, _, q) in enumerate(fixed):
            rotation = static.transforms[i].transform.rotation  # type: ignore[attr-defined]
            rotation.x, rotation.y, rotation.z, rotation.w = (float(v) for v in q)
        self._bag.write(TF_STATIC.resolve(), 0, serialize(static))
        self._bag.write(ROBOT_DESCRIPTION.resolve(), 0, serialize(
            rosbags_message(ROBOT_DESCRIPTION.msgtype, data=urdf(mounting))))
        if record_imu:
            self._bag.add_topic(IMU_TOPIC, IMU_RAW.msgtype)
            gyro_var, accel_var = imu_variances
            self._imu = CdrBatch(lambda: imu_message(0, zeros, zeros, gyro_var, accel_var),
                                 IMU_FIELDS)

    def _odometry(self, topic: str, stamp_ns: NDArray[np.int64], batch: CdrBatch,
                  lat: NDArray[np.float64], lon: NDArray[np.float64], h: NDArray[np.float64],
                  C_b_n: NDArray[np.float64], v_n: NDArray[np.float64],
                  w_nb_b: NDArray[np.float64], sec: object, nanosec: object) -> None:
        p, q, v, w = odometry_arrays(lat, lon, h, C_b_n, v_n, w_nb_b, origin=self._origin)
        self._bag.write_batch(
            topic, stamp_ns, batch, sec=sec, nanosec=nanosec,
            px=p[:, 0], py=p[:, 1], pz=p[:, 2], qx=q[:, 0], qy=q[:, 1], qz=q[:, 2], qw=q[:, 3],
            vx=v[:, 0], vy=v[:, 1], vz=v[:, 2], wx=w[:, 0], wy=w[:, 1], wz=w[:, 2])

    def __call__(self, out: OutputChunk) -> None:
        """
        Hand the chunk to the writer thread and return (its messages follow in order).

        A failure of the writer (a full disk) is raised here at the next chunk, or by
        :meth:`close`.
        """
        self._writer.put(out)

    def write(self, out: OutputChunk) -> None:
        """Write the chunk's messages (IMU samples first, in time order per topic)."""
        if self._record_imu and out.imu_sample is not None and out.imu_dtheta_m is not None \
                and out.imu_dv_m is not None:
            stamp_ns, sec, nanosec = _stamps(out.imu_sample, self._period_ns)
            rate = 1e9 / self._period_ns
            w = out.imu_dtheta_m * rate
            a = out.imu_dv_m * rate
            self._bag.write_batch(IMU_TOPIC, stamp_ns, self._imu, sec=sec, nanosec=nanosec,
                                  wx=w[:, 0], wy=w[:, 1], wz=w[:, 2],
                                  ax=a[:, 0], ay=a[:, 1], az=a[:, 2])
        if self._record_imu and out.joint_sample is not None:
            self._write_joints(out.joint_sample, out.joint_alpha, out.joint_beta,
                               out.joint_alpha_rate, out.joint_beta_rate)
        if not self._aligning_written:
            self._aligning_written = True
            self._write_aligning_fixes()
        if len(out.sample) == 0:
            return
        stamp_ns, sec, nanosec = _stamps(out.sample, self._period_ns)
        n = len(stamp_ns)
        nav_p, nav_q, nav_v, nav_w = odometry_arrays(
            out.nav_latitude, out.nav_longitude, out.nav_height, out.nav_C_b_n, out.nav_v_n,
            out.nav_w_nb_b, origin=self._origin)
        odometry_covariance: dict[str, NDArray[np.float64]] = {}
        fix_covariance: dict[str, NDArray[np.float64]] = {}
        if self._filter is not None:
            pose, twist, fix = self._covariances(out)
            odometry_covariance = {
                **{f'pc{i}': pose.reshape(n, 36)[:, i] for i in range(36)},
                **{f'tc{i}': twist.reshape(n, 36)[:, i] for i in range(36)}}
            fix_covariance = {f'c{i}': fix.reshape(n, 9)[:, i] for i in range(9)}
        self._bag.write_batch(
            NAV_ODOMETRY_TOPIC, stamp_ns, self._nav_odometry, sec=sec, nanosec=nanosec,
            px=nav_p[:, 0], py=nav_p[:, 1], pz=nav_p[:, 2], qx=nav_q[:, 0], qy=nav_q[:, 1],
            qz=nav_q[:, 2], qw=nav_q[:, 3], vx=nav_v[:, 0], vy=nav_v[:, 1], vz=nav_v[:, 2],
            wx=nav_w[:, 0], wy=nav_w[:, 1], wz=nav_w[:, 2], **odometry_covariance)
        (_, _, q_outer), (_, _, q_inner) = gimbal_transforms(out.encoder_alpha, out.encoder_beta)
        quaternions = {f'q{i}{a}': q[:, j] for i, q in enumerate((q_outer, q_inner, nav_q))
                       for j, a in enumerate('xyzw')}
        self._bag.write_batch(
            TF.resolve(), stamp_ns, self._tf,
            **{f'{part}{i}': value for i in range(3)
               for part, value in (('sec', sec), ('nanosec', nanosec))},
            **quaternions, p2x=nav_p[:, 0], p2y=nav_p[:, 1], p2z=nav_p[:, 2])
        self._bag.write_batch(
            NAV_FIX_TOPIC, stamp_ns, self._nav_fix, sec=sec, nanosec=nanosec,
            lat=out.nav_latitude / DEG, lon=out.nav_longitude / DEG, alt=out.nav_height,
            **fix_covariance)
        self._odometry(TRUTH_ODOMETRY_TOPIC, stamp_ns, self._truth_odometry, out.true_latitude,
                       out.true_longitude, out.true_height, out.true_C_b_n, out.true_v_n,
                       out.true_w_nb_b, sec, nanosec)
        self._bag.write_batch(
            TRUTH_FIX_TOPIC, stamp_ns, self._truth_fix, sec=sec, nanosec=nanosec,
            lat=out.true_latitude / DEG, lon=out.true_longitude / DEG, alt=out.true_height)
        if out.joint_sample is None:
            self._write_joints(out.sample, out.encoder_alpha, out.encoder_beta,
                               out.gimbal_alpha_rate, out.gimbal_beta_rate)

    def _covariances(self, out: OutputChunk) -> tuple[NDArray[np.float64], ...]:
        """The filter's covariance of each output in the frames of its messages."""
        assert self._filter is not None and self._layout is not None
        if out.nav_P is None or out.nav_P_index is None or out.nav_w_im_m is None:
            raise ValueError('a run with the filter gave outputs without their covariance')
        return output_covariances(
            out.nav_P, out.nav_P_index, self._layout, latitude=out.nav_latitude,
            height=out.nav_height, origin=self._origin, C_b_n=out.nav_C_b_n, v_n=out.nav_v_n,
            C_m_b=C_p_b(out.encoder_alpha, out.encoder_beta) @ self._C_m_p,
            w_im_m=out.nav_w_im_m, gyro_arw=self._filter.gyro_arw,
            dt=self._period_ns / 1e9, height_sigma=self._held_sigma[0],
            vertical_velocity_sigma=self._held_sigma[1])

    def _write_aligning_fixes(self) -> None:
        """
        ``/nav/fix`` at the output samples of the alignment (``0 < k < k_a``), as live.

        STATUS_NO_FIX at the mooring position (the ``odom`` origin), covariance unknown
        (:func:`rins_nav.messages.waiting_fix_messages` builds the same live).
        """
        if self._filter is None or self._filter.start != 'align':
            return
        rate_hz = 1e9 / self._period_ns
        k_align = round(self._filter.align_duration_s * rate_hz)
        samples = np.arange(self._output_every, k_align, self._output_every, dtype=np.int64)
        if samples.size == 0:
            return
        stamp_ns, sec, nanosec = _stamps(samples, self._period_ns)
        lat, lon, h = self._origin

        def template() -> object:
            msg = navsatfix_message(0, lat / DEG, lon / DEG, h)
            msg.status.status = msg.status.STATUS_NO_FIX
            return msg

        self._bag.write_batch(NAV_FIX_TOPIC, stamp_ns, CdrBatch(template, FIX_FIELDS),
                              sec=sec, nanosec=nanosec)

    def _write_joints(self, sample: NDArray[np.int64], alpha: object, beta: object,
                      alpha_rate: object, beta_rate: object) -> None:
        stamp_ns, sec, nanosec = _stamps(sample, self._period_ns)
        self._bag.write_batch(JOINT_STATES_TOPIC, stamp_ns, self._joints, sec=sec,
                              nanosec=nanosec, alpha=alpha, beta=beta, alpha_rate=alpha_rate,
                              beta_rate=beta_rate)

    def close(self) -> None:
        """Write what is queued, then finish the bag (whatever happened before)."""
        try:
            self._writer.close()
        finally:
            self._bag.close()
