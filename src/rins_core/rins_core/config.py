"""
Parameters of each node as :class:`~rins_core.params.ParamSpec` tuples, and their builders.

The builders turn validated parameter values into core objects.

The ROS nodes declare exactly these parameters, the batch runner reads the same
``--params-file`` sections, and the launch description is generated from them.
"""

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.filter_nav import HEIGHT, START_MODES, Aiding, FilterSettings
from rins_core.imu_model import (
    ERROR_DRAWS,
    IMU_ERROR_PARAMS,
    ImuErrorModel,
    draw_errors,
    error_model_from_params,
    select_errors,
)
from rins_core.params import ParamError, ParamSpec
from rins_core.schedule import Scheme
from rins_core.strapdown import DEFAULT_VERTICAL_TIME_CONSTANT_S, VERTICAL_CHANNELS, Calibration
from rins_core.trajectory import SCENARIO_PARAMS
from rins_core.turntable import Turntable, TurntableImperfections, mounting_matrix
from rins_core.units import (
    ARCSEC,
    DEG,
    DEG_PER_H,
    DEG_PER_SQRT_H,
    HOUR,
    MICRO_G,
    MICRO_G_PER_SQRT_HZ,
    PPM,
)

NANOSECONDS_PER_SECOND = 1_000_000_000

SAMPLE_RATE = ParamSpec(
    'rate_hz', 100.0,
    'IMU sample rate, equal to the joint-state rate; its period must be a whole number of '
    'nanoseconds so that stamps are exact', 'Hz',
    minimum=1.0, maximum=10000.0,
)

TURNTABLE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('scheme', 'zha16', 'rotation scheme: a built-in name (zha16, zha8, '
              'single_axis_continuous, single_axis_4pos, calib90, calib6) or a path to a '
              'scheme YAML file'),
    SAMPLE_RATE,
    ParamSpec('axis_nonorthogonality_arcsec', 0.0,
              'tilt of the inner gimbal axis out of the plane perpendicular to the outer axis',
              'arcsec', minimum=-3600.0, maximum=3600.0),
    ParamSpec('encoder_resolution_arcsec', 0.0,
              'encoder quantisation step of both gimbals, 0 for exact readings', 'arcsec',
              minimum=0.0, maximum=3600.0),
    ParamSpec('encoder_noise_arcsec', 0.0,
              'standard deviation of white noise on both encoder readings', 'arcsec',
              minimum=0.0, maximum=3600.0),
    ParamSpec('encoder_seed', 0, 'seed of the encoder noise', minimum=0),
)


def sample_period_ns(rate_hz: float, *, name: str = 'rate_hz') -> int:
    """
    The sample period in integer nanoseconds, so that stamps ``k * period`` are exact.

    Raises
    ------
    ValueError
        If 1e9 ns is not a whole multiple of the period (e.g. 300 Hz).
    """
    period = round(NANOSECONDS_PER_SECOND / rate_hz)
    if period <= 0 or abs(period * rate_hz - NANOSECONDS_PER_SECOND) > 1e-6 * rate_hz:
        raise ParamError(f'{name} = {rate_hz!r}: allowed: a rate whose period is a whole number '
                         'of nanoseconds (e.g. 50, 100, 125, 200, 400, 1000 Hz)')
    return period


def seconds_from_ns(stamp_ns: ArrayLike) -> NDArray[np.float64]:
    """
    Simulated time (s) of integer-nanosecond stamps: the one conversion used everywhere.

    True division rounds the exact ratio once, so ``k * period_ns / 1e9`` equals
    ``k / rate_hz`` bit for bit whenever the period is a whole number of nanoseconds.
    """
    return np.asarray(stamp_ns, dtype=np.int64) / 1e9


def turntable_from_params(params: Mapping[str, Any], scheme: Scheme) -> Turntable:
    """Build the :class:`Turntable` from validated ``TURNTABLE_PARAMS`` values."""
    return Turntable(
        scheme,
        TurntableImperfections(
            nonorthogonality=float(params['axis_nonorthogonality_arcsec']) * ARCSEC,
            encoder_resolution=float(params['encoder_resolution_arcsec']) * ARCSEC,
            encoder_noise=float(params['encoder_noise_arcsec']) * ARCSEC,
        ),
    )


MOUNT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('mount', 'traditional', 'IMU mounting on the inner gimbal',
              choices=('traditional', 'body_diagonal', 'custom_matrix', 'custom_euler')),
    ParamSpec('mount_matrix', [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
              'C_m_p row by row, used when mount is custom_matrix (orthonormal, det +1)',
              length=(9,)),
    ParamSpec('mount_euler_deg', [0.0, 0.0, 0.0],
              'C_m_p = Rz(h) Rx(p) Ry(r) from [h, p, r] in degrees, used when mount is '
              'custom_euler', 'deg', length=(3,)),
)


def mounting_from_params(params: Mapping[str, Any]) -> tuple[str, NDArray[np.float64]]:
    """The mounting label and ``C_m_p`` from validated ``MOUNT_PARAMS`` values."""
    mount = str(params['mount'])
    if mount == 'custom_matrix':
        return mount, mounting_matrix(list(params['mount_matrix']), name='mount_matrix')
    if mount == 'custom_euler':
        return mount, mounting_matrix(list(params['mount_euler_deg']), name='mount_euler_deg')
    return mount, mounting_matrix(mount, name='mount')


def _known_error_specs(triad: str, bias_unit: str, bias_key: str, bias_bound: float
                       ) -> tuple[ParamSpec, ...]:
    # The bounds of the IMU error parameters (rins_core.imu_model): what the model describes.
    return (
        ParamSpec(f'calibrated_{triad}_bias_{bias_key}', [0.0],
                  f'known {triad} bias removed before integration, one value or x y z',
                  bias_unit, minimum=-bias_bound, maximum=bias_bound, length=(1, 3)),
        ParamSpec(f'calibrated_{triad}_scale_factor_ppm', [0.0],
                  f'known {triad} scale-factor error removed before integration', 'ppm',
                  minimum=-10000.0, maximum=10000.0, length=(1, 3)),
        ParamSpec(f'calibrated_{triad}_installation_arcsec', [0.0],
                  f'known {triad} installation angles k12 k13 k21 k23 k31 k32, one value or '
                  'six', 'arcsec', minimum=-3600.0, maximum=3600.0, length=(1, 6)),
    )


CALIBRATION_PARAMS: tuple[ParamSpec, ...] = (
    _known_error_specs('gyro', 'deg/h', 'deg_per_h', 3600.0)
    + _known_error_specs('accel', 'micro-g', 'ug', 1e5)
)

NAV_OUTPUT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('output_rate_hz', 1.0,
              'rate of /nav/odometry, /nav/fix and of recorded error figures (decimation of '
              'the IMU rate)', 'Hz', minimum=1e-3, maximum=10000.0),
)


def calibration_from_params(params: Mapping[str, Any]) -> Calibration | None:
    """The known errors to remove (None when all are zero) from ``CALIBRATION_PARAMS``."""
    def values(key: str, scale: float) -> list[float]:
        return [float(v) * scale for v in params[key]]

    cal = Calibration(
        gyro_bias=values('calibrated_gyro_bias_deg_per_h', DEG_PER_H),
        gyro_scale_factor=values('calibrated_gyro_scale_factor_ppm', PPM),
        gyro_installation=values('calibrated_gyro_installation_arcsec', ARCSEC),
        accel_bias=values('calibrated_accel_bias_ug', MICRO_G),
        accel_scale_factor=values('calibrated_accel_scale_factor_ppm', PPM),
        accel_installation=values('calibrated_accel_installation_arcsec', ARCSEC),
    )
    if all(not np.any(getattr(cal, f)) for f in (
            'gyro_bias', 'gyro_scale_factor', 'gyro_installation', 'accel_bias',
            'accel_scale_factor', 'accel_installation')):
        return None
    return cal


IMU_SELECTION_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('errors', 'all', 'which IMU errors are on: none, all, or a comma list of bias, '
              'random, scale_factor, installation (both triads) or gyro_bias, accel_random, '
              '... (one triad)'),
    ParamSpec('error_draw', 'fixed',
              'bias, scale factor and installation errors of the run: fixed (the configured '
              'values), signs (configured magnitudes, a random sign per axis and angle, from '
              'the seed) or gaussian (normal, the configured value as standard deviation)',
              choices=ERROR_DRAWS),
)

IMU_SIM_PARAMS: tuple[ParamSpec, ...] = (
    MOUNT_PARAMS + SCENARIO_PARAMS + IMU_ERROR_PARAMS + IMU_SELECTION_PARAMS
    + (ParamSpec('publish_increments', False,
                 'also publish /imu/dtheta and /imu/dv (geometry_msgs/Vector3Stamped)'),)
)
"""imu_sim_node: mounting, vehicle scenario, IMU errors and their selection."""

FILTER_SENSOR_ERRORS = ('bias', 'bias,scale_factor', 'bias,scale_factor,installation')
"""Choices of ``filter_sensor_errors``: the sensor-error states of the filter."""

NAV_FILTER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('start', 'truth', 'how the navigation starts: from the true state (truth), or '
              'by self-alignment at mooring while the turntable turns (align: coarse, then '
              'fine alignment with the Kalman filter; navigation outputs begin at its end)',
              choices=START_MODES),
    ParamSpec('align_duration_s', 1800.0,
              'alignment time from power-on (start: align), a whole number of filter '
              'intervals', 's', minimum=1.0, maximum=86400.0),
    ParamSpec('coarse_align_duration_s', 120.0,
              'inertial-frame coarse alignment from power-on, then the fine alignment '
              '(start: align); at most align_duration_s', 's', minimum=1.0, maximum=86400.0),
    ParamSpec('filter_enabled', False,
              'run the error-state Kalman filter from the true start too (start: truth): '
              'covariance and aiding; start: align always runs it'),
    ParamSpec('filter_rate_hz', 1.0,
              'rate of the filter epochs (time update, measurements, feedback); the IMU rate '
              'divided by a whole number', 'Hz', minimum=1e-3, maximum=10000.0),
    ParamSpec('filter_sensor_errors', 'bias,scale_factor,installation',
              'sensor-error states of the filter besides attitude, velocity and position: '
              'gyro and accelerometer bias (3 + 3), plus scale factors (3 + 3), plus the '
              'installation angles (6 of the gyro, the 3 symmetric ones of the accelerometer, '
              'which define the IMU frame)', choices=FILTER_SENSOR_ERRORS),
    ParamSpec('filter_gyro_arw_deg_per_sqrt_h', [0.0003],
              'gyro angle random walk the filter assumes (process noise), one value or x y z',
              'deg/sqrt(h)', minimum=0.0, length=(1, 3)),
    ParamSpec('filter_accel_vrw_ug_per_sqrt_hz', [1.0],
              'accelerometer white noise the filter assumes (velocity random walk), one '
              'value or x y z', 'micro-g/sqrt(Hz)', minimum=0.0, length=(1, 3)),
    ParamSpec('filter_gyro_bias_sigma_deg_per_h', [0.001],
              'prior standard deviation of the (residual) gyro bias, one value or x y z',
              'deg/h', minimum=0.0, length=(1, 3)),
    ParamSpec('filter_accel_bias_sigma_ug', [10.0],
              'prior standard deviation of the (residual) accelerometer bias, one value or '
              'x y z', 'micro-g', minimum=0.0, length=(1, 3)),
    ParamSpec('filter_gyro_bias_random_walk_deg_per_h_per_sqrt_h', [0.0],
              'random walk of the gyro bias states (0: random constants)', 'deg/h/sqrt(h)',
              minimum=0.0, length=(1, 3)),
    ParamSpec('filter_accel_bias_random_walk_ug_per_sqrt_h', [0.0],
              'random walk of the accelerometer bias states (0: random constants)',
              'micro-g/sqrt(h)', minimum=0.0, length=(1, 3)),
    ParamSpec('filter_gyro_scale_factor_sigma_ppm', 5.0,
              'prior standard deviation of the gyro scale-factor states', 'ppm', minimum=0.0),
    ParamSpec('filter_accel_scale_factor_sigma_ppm', 10.0,
              'prior standard deviation of the accelerometer scale-factor states', 'ppm',
              minimum=0.0),
    ParamSpec('filter_gyro_installation_sigma_arcsec', 5.0,
              'prior standard deviation of the gyro installation-angle states', 'arcsec',
              minimum=0.0),
    ParamSpec('filter_accel_installation_sigma_arcsec', 10.0,
              'prior standard deviation of the accelerometer installation-angle states',
              'arcsec', minimum=0.0),
    ParamSpec('align_coarse_level_sigma_arcsec', 60.0,
              'attitude uncertainty about East and North after coarse alignment (the fine '
              "alignment's prior)", 'arcsec', minimum=0.0),
    ParamSpec('align_coarse_heading_sigma_deg', 1.0,
              'heading uncertainty after coarse alignment', 'deg', minimum=0.0),
    ParamSpec('align_velocity_sigma_mps', 0.1,
              'velocity uncertainty after coarse alignment', 'm/s', minimum=0.0),
    ParamSpec('align_zero_velocity_sigma_mps', 0.01,
              'noise of the zero-velocity measurement at mooring (every filter epoch of the '
              'fine alignment)', 'm/s', minimum=1e-9),
    ParamSpec('align_position_sigma_m', 1.0,
              'noise of the known-position measurement at mooring (North and East, every '
              'filter epoch of the fine alignment), also the position prior', 'm',
              minimum=1e-6),
    ParamSpec('aiding_position_period_s', 0.0,
              'period of position fixes (GNSS or a known mooring) after alignment; 0: none',
              's', minimum=0.0),
    ParamSpec('aiding_position_sigma_m', 5.0, 'noise of a position fix, North and East', 'm',
              minimum=1e-6),
    ParamSpec('aiding_velocity_n_period_s', 0.0,
              'period of East/North velocity measurements after alignment; 0: none', 's',
              minimum=0.0),
    ParamSpec('aiding_velocity_n_sigma_mps', 0.05, 'noise of a velocity measurement in n, '
              'each component', 'm/s', minimum=1e-9),
    ParamSpec('aiding_velocity_b_period_s', 0.0,
              'period of vehicle-frame velocity measurements (log / DVL, 3 components) '
              'after alignment; 0: none', 's', minimum=0.0),
    ParamSpec('aiding_velocity_b_sigma_mps', 0.05, 'noise of a vehicle-frame velocity '
              'measurement, each component', 'm/s', minimum=1e-9),
)
"""The navigator's start, alignment and Kalman filter (docs/design.md section 8)."""

NAV_VERTICAL_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('vertical_channel', 'held',
              'the vertical channel: held at the initial height with v_U = 0 (as the paper '
              'does), free (integrated with gravity of latitude and height: unstable, '
              'time constant about 570 s) or damped (integrated, with a third-order loop '
              'driven by the height reference; the plain strapdown only). With the Kalman '
              'filter (start: align or filter_enabled) held or free: free gives the filter '
              'vertical velocity and height error states, damped by the zero-velocity and '
              'mooring-height measurements of the alignment and by the height reference',
              choices=tuple(VERTICAL_CHANNELS)),
    ParamSpec('vertical_time_constant_s', DEFAULT_VERTICAL_TIME_CONSTANT_S,
              'time constant of the damped vertical loop: its three poles at -1/tau',
              's', minimum=1.0, maximum=1e5),
    ParamSpec('aiding_height_period_s', 0.0,
              'period of the height reference that drives the damped vertical channel, or, '
              "with the filter and the free channel, of the filter's height measurement (a "
              'batch run simulates it: true height plus white noise from the seed; the live '
              'nav node takes aiding/height); 0: none', 's', minimum=0.0),
    ParamSpec('aiding_height_sigma_m', 1.0, 'noise of the height reference', 'm',
              minimum=1e-6),
)
"""The navigator's vertical channel and its height reference (docs/design.md section 8.9)."""


def check_vertical_channel(params: Mapping[str, Any]) -> None:
    """
    Cross-parameter checks of ``NAV_VERTICAL_PARAMS`` against the filter's.

    Raises
    ------
    ParamError
        The damped channel together with the Kalman filter: the filter damps the free
        channel itself (its height measurement), and the strapdown's fixed-gain loop would
        feed the same reference back a second time, outside the filter's model.
    """
    channel = str(params['vertical_channel'])
    if channel == 'damped' and (str(params['start']) != 'truth' or params['filter_enabled']):
        raise ParamError(f'vertical_channel = {channel!r}: allowed: held or free with the '
                         f'Kalman filter (start = {params["start"]!r}, filter_enabled = '
                         f'{params["filter_enabled"]!r}: with free the filter damps the '
                         'channel with the height reference); damped needs the plain strapdown '
                         '(start: truth, filter_enabled: false)')


NAV_PARAMS: tuple[ParamSpec, ...] = (
    MOUNT_PARAMS + SCENARIO_PARAMS + CALIBRATION_PARAMS + NAV_OUTPUT_PARAMS
    + NAV_VERTICAL_PARAMS
    + (ParamSpec('use_truth', False,
                 'subscribe /truth/odometry and /truth/fix and report the navigation errors '
                 '(latitude, longitude, attitude) on /diagnostics'),)
    + NAV_FILTER_PARAMS
)
"""nav_node: mounting, the scenario (its true initial state starts the navigation), the
known IMU errors to compensate, the output rate, and whether to compare with the truth."""


def filter_settings_from_params(params: Mapping[str, Any]) -> FilterSettings | None:
    """
    The filter and alignment settings (SI) from validated ``NAV_FILTER_PARAMS`` values.

    None for ``start: truth`` without ``filter_enabled`` (the plain strapdown).

    Raises
    ------
    ParamError
        When the coarse alignment is longer than the whole alignment.
    """
    start = str(params['start'])
    if start == 'truth' and not params['filter_enabled']:
        return None
    coarse = float(params['coarse_align_duration_s'])
    align = float(params['align_duration_s'])
    if start == 'align' and coarse > align:
        raise ParamError(f'coarse_align_duration_s = {coarse!r}: allowed: at most '
                         f'align_duration_s ({align:g} s)')
    sensors = str(params['filter_sensor_errors']).split(',')
    aiding = tuple(
        Aiding(kind, float(params[f'aiding_{kind}_period_s']),
               float(params[f'aiding_{kind}_sigma_{unit}']))
        for kind, unit in (('position', 'm'), ('velocity_n', 'mps'), ('velocity_b', 'mps'))
        if float(params[f'aiding_{kind}_period_s']) > 0.0)
    channel = str(params.get('vertical_channel', 'held'))
    if channel == 'free' and float(params.get('aiding_height_period_s', 0.0)) > 0.0:
        aiding += (Aiding(HEIGHT, float(params['aiding_height_period_s']),
                          float(params['aiding_height_sigma_m'])),)

    def triple(key: str, scale: float) -> NDArray[np.float64]:
        return np.array([float(v) * scale for v in params[key]])

    return FilterSettings(
        start=start, coarse_align_duration_s=coarse, align_duration_s=align,
        filter_rate_hz=float(params['filter_rate_hz']),
        gyro_arw=triple('filter_gyro_arw_deg_per_sqrt_h', DEG_PER_SQRT_H),
        accel_vrw=triple('filter_accel_vrw_ug_per_sqrt_hz', MICRO_G_PER_SQRT_HZ),
        gyro_bias_sigma=triple('filter_gyro_bias_sigma_deg_per_h', DEG_PER_H),
        accel_bias_sigma=triple('filter_accel_bias_sigma_ug', MICRO_G),
        gyro_bias_random_walk=triple('filter_gyro_bias_random_walk_deg_per_h_per_sqrt_h',
                                     DEG_PER_H / HOUR**0.5),
        accel_bias_random_walk=triple('filter_accel_bias_random_walk_ug_per_sqrt_h',
                                      MICRO_G / HOUR**0.5),
        scale_factor_states='scale_factor' in sensors,
        gyro_scale_factor_sigma=float(params['filter_gyro_scale_factor_sigma_ppm']) * PPM,
        accel_scale_factor_sigma=float(params['filter_accel_scale_factor_sigma_ppm']) * PPM,
        installation_states='installation' in sensors,
        gyro_installation_sigma=float(params['filter_gyro_installation_sigma_arcsec']) * ARCSEC,
        accel_installation_sigma=(float(params['filter_accel_installation_sigma_arcsec'])
                                  * ARCSEC),
        coarse_level_sigma=float(params['align_coarse_level_sigma_arcsec']) * ARCSEC,
        coarse_heading_sigma=float(params['align_coarse_heading_sigma_deg']) * DEG,
        initial_velocity_sigma=float(params['align_velocity_sigma_mps']),
        zero_velocity_sigma=float(params['align_zero_velocity_sigma_mps']),
        mooring_position_sigma=float(params['align_position_sigma_m']),
        aiding=aiding,
        vertical_channel=channel,
    )


def imu_errors_from_params(params: Mapping[str, Any]) -> ImuErrorModel:
    """
    The IMU error model: drawn as ``error_draw`` says, then the ``errors`` selection applied.

    Drawing before selecting gives a term the same value whichever others are on.
    """
    drawn = draw_errors(error_model_from_params(params), str(params['error_draw']))
    return select_errors(drawn, str(params['errors']))
