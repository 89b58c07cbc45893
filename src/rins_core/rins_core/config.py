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
from rins_core.strapdown import Calibration
from rins_core.trajectory import SCENARIO_PARAMS
from rins_core.turntable import Turntable, TurntableImperfections, mounting_matrix
from rins_core.units import ARCSEC, DEG_PER_H, MICRO_G, PPM

NANOSECONDS_PER_SECOND = 1_000_000_000

SAMPLE_RATE = ParamSpec(
    'rate_hz', 100.0,
    'IMU sample rate, equal to the joint-state rate; its period must be a whole number of '
    'nanoseconds so that stamps are exact', 'Hz',
    minimum=1.0, maximum=10000.0,
)

TURNTABLE_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec('scheme', 'zha16', 'rotation scheme: a built-in name (zha16, zha8, '
              'single_axis_continuous, single_axis_4pos) or a path to a scheme YAML file'),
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

NAV_PARAMS: tuple[ParamSpec, ...] = (
    MOUNT_PARAMS + SCENARIO_PARAMS + CALIBRATION_PARAMS + NAV_OUTPUT_PARAMS
    + (ParamSpec('use_truth', False,
                 'subscribe /truth/odometry and /truth/fix and report the navigation errors '
                 '(latitude, longitude, attitude) on /diagnostics'),)
)
"""nav_node: mounting, the scenario (its true initial state starts the navigation), the
known IMU errors to compensate, the output rate, and whether to compare with the truth."""


def imu_errors_from_params(params: Mapping[str, Any]) -> ImuErrorModel:
    """
    The IMU error model: drawn as ``error_draw`` says, then the ``errors`` selection applied.

    Drawing before selecting gives a term the same value whichever others are on.
    """
    drawn = draw_errors(error_model_from_params(params), str(params['error_draw']))
    return select_errors(drawn, str(params['errors']))
