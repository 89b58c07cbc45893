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

from rins_core.params import ParamError, ParamSpec
from rins_core.schedule import Scheme
from rins_core.turntable import Turntable, TurntableImperfections
from rins_core.units import ARCSEC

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
