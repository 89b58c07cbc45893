"""
Error figures of a navigation solution against the truth (docs/design.md section 4).

Every error is navigation minus truth at the same output times:

- attitude: the small-angle vector ``phi`` (E, N, U) in ``n`` with
  ``C_b_n_nav @ C_b_n_true.T = exp(-[phi x]) ~ I - [phi x]``: the computed frame is the
  true ``n`` turned by ``+phi`` (the phi-angle convention of Titterton & Weston and Yan;
  ``phi_dot = -w_in_n x phi + ...``). A level vehicle then has ``heading_error ~ -phi_U``;
- heading, pitch and roll differences in the design document's Euler convention, wrapped to
  ``[-pi, pi]``;
- velocity ``v_n_nav - v_n_true`` (m/s, E N U);
- latitude and longitude as distances, ``dL R_M / 1852`` and ``dlambda R_N cos L / 1852``
  nautical miles, with the radii at the true latitude.

Each series is summarised by its final value, its largest-magnitude value (signed, per
component) and its RMS over the run.
"""

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.earth import nautical_miles_of_position_error
from rins_core.params import ConfigError
from rins_core.rotation import euler_from_dcm, rotvec_from_dcm
from rins_core.units import ARCSEC

Array = NDArray[np.float64]

FigureValue = float | list[float]


class NavErrorsError(ConfigError):
    """Navigation and truth arrays that do not fit together; the message names them."""


def _wrap(angle: Array) -> Array:
    """Wrap angles (rad) to ``[-pi, pi]``; angles already inside are returned exactly."""
    # Subtracting whole turns only (not pi - mod(pi - x, 2 pi)) keeps a tiny error exact.
    result: Array = angle - 2.0 * math.pi * np.round(angle / (2.0 * math.pi))
    return result


@dataclass(frozen=True, eq=False)
class ErrorFigure:
    """
    Summary of one error series (per component for vectors).

    Attributes
    ----------
    final : () or (3,) array, the value at the last output time
    max : () or (3,) array, the signed value where ``|error|`` is largest
    rms : () or (3,) array, root mean square over the output times
    """

    final: Array
    max: Array
    rms: Array

    @classmethod
    def of(cls, values: ArrayLike) -> 'ErrorFigure':
        """Summarise an ``(M,)`` or ``(M, 3)`` series (``M >= 1``)."""
        v = np.asarray(values, dtype=np.float64)
        if v.shape[0] == 0:
            raise NavErrorsError('cannot summarise an empty error series')
        index = np.argmax(np.abs(v), axis=0)
        largest = np.take_along_axis(v, np.expand_dims(index, 0), axis=0)[0]
        return cls(final=v[-1].copy(), max=np.asarray(largest),
                   rms=np.sqrt(np.mean(v * v, axis=0)))

    def scaled(self, factor: float) -> dict[str, FigureValue]:
        """``{'final', 'max', 'rms'}`` divided by ``factor``, as floats or lists."""
        return {name: np.asarray(getattr(self, name) / factor).tolist()
                for name in ('final', 'max', 'rms')}


@dataclass(frozen=True, eq=False)
class ErrorSummary:
    """
    Final, largest and RMS errors of a run.

    Attributes
    ----------
    attitude : ErrorFigure, rad, ``phi`` E N U
    heading, pitch, roll : ErrorFigure, rad
    velocity : ErrorFigure, m/s, E N U
    lat_nmi, lon_nmi : ErrorFigure, nautical miles
    """

    attitude: ErrorFigure
    heading: ErrorFigure
    pitch: ErrorFigure
    roll: ErrorFigure
    velocity: ErrorFigure
    lat_nmi: ErrorFigure
    lon_nmi: ErrorFigure

    def as_dict(self) -> dict[str, FigureValue]:
        """
        Flat, unit-suffixed figures for reports and diagnostics.

        Keys are ``<quantity>_error_<final|max|rms>_<unit>``: ``attitude`` (arcsec, list
        E N U), ``heading``, ``pitch``, ``roll`` (arcsec), ``velocity`` (mps, list E N U),
        ``lat`` and ``lon`` (nmi), e.g. ``lat_error_final_nmi`` or
        ``attitude_error_rms_arcsec``.
        """
        entries: list[tuple[str, ErrorFigure, float, str]] = [
            ('attitude', self.attitude, ARCSEC, 'arcsec'),
            ('heading', self.heading, ARCSEC, 'arcsec'),
            ('pitch', self.pitch, ARCSEC, 'arcsec'),
            ('roll', self.roll, ARCSEC, 'arcsec'),
            ('velocity', self.velocity, 1.0, 'mps'),
            ('lat', self.lat_nmi, 1.0, 'nmi'),
            ('lon', self.lon_nmi, 1.0, 'nmi'),
        ]
        out: dict[str, FigureValue] = {}
        for name, figure, factor, unit in entries:
            for stat, value in figure.scaled(factor).items():
                out[f'{name}_error_{stat}_{unit}'] = value
        return out


@dataclass(frozen=True, eq=False)
class ErrorSeries:
    """
    Navigation errors (navigation minus truth) at the output times.

    Attributes
    ----------
    attitude : (M, 3) array, rad, ``phi`` E N U (see the module docstring for the sign)
    heading, pitch, roll : (M,) arrays, rad
    velocity : (M, 3) array, m/s, E N U
    latitude, longitude : (M,) arrays, rad
    lat_nmi, lon_nmi : (M,) arrays, nautical miles (North and East distance)
    """

    attitude: Array
    heading: Array
    pitch: Array
    roll: Array
    velocity: Array
    latitude: Array
    longitude: Array
    lat_nmi: Array
    lon_nmi: Array

    def __len__(self) -> int:
        return int(self.heading.shape[0])

    def summary(self) -> ErrorSummary:
        """Final, largest-magnitude and RMS value of every series."""
        return ErrorSummary(
            attitude=ErrorFigure.of(self.attitude),
            heading=ErrorFigure.of(self.heading),
            pitch=ErrorFigure.of(self.pitch),
            roll=ErrorFigure.of(self.roll),
            velocity=ErrorFigure.of(self.velocity),
            lat_nmi=ErrorFigure.of(self.lat_nmi),
            lon_nmi=ErrorFigure.of(self.lon_nmi),
        )


def attitude_error(C_b_n_nav: ArrayLike, C_b_n_true: ArrayLike) -> Array:
    """
    Attitude error ``phi`` (rad, E N U) with ``C_b_n_nav @ C_b_n_true.T = exp(-[phi x])``.

    Exact for any size (the rotation vector, not only the small-angle skew part).

    Parameters
    ----------
    C_b_n_nav, C_b_n_true : (..., 3, 3) arrays

    Returns
    -------
    (..., 3) array
    """
    C_nav = np.asarray(C_b_n_nav, dtype=np.float64)
    C_true = np.asarray(C_b_n_true, dtype=np.float64)
    return -rotvec_from_dcm(C_nav @ np.swapaxes(C_true, -1, -2))


def navigation_errors(
    *,
    C_b_n_nav: ArrayLike,
    v_n_nav: ArrayLike,
    latitude_nav: ArrayLike,
    longitude_nav: ArrayLike,
    C_b_n_true: ArrayLike,
    v_n_true: ArrayLike,
    latitude_true: ArrayLike,
    longitude_true: ArrayLike,
) -> ErrorSeries:
    """
    Error series of a navigation solution against the truth at the same ``M`` times.

    Parameters
    ----------
    C_b_n_nav, C_b_n_true : (M, 3, 3) arrays, vehicle attitude
    v_n_nav, v_n_true : (M, 3) arrays, m/s, E N U
    latitude_nav, latitude_true, longitude_nav, longitude_true : (M,) arrays, rad

    Returns
    -------
    ErrorSeries
    """
    C_nav = np.asarray(C_b_n_nav, dtype=np.float64)
    C_true = np.asarray(C_b_n_true, dtype=np.float64)
    v_nav = np.asarray(v_n_nav, dtype=np.float64)
    v_true = np.asarray(v_n_true, dtype=np.float64)
    lat_nav = np.asarray(latitude_nav, dtype=np.float64)
    lat_true = np.asarray(latitude_true, dtype=np.float64)
    lon_nav = np.asarray(longitude_nav, dtype=np.float64)
    lon_true = np.asarray(longitude_true, dtype=np.float64)
    m = lat_true.shape[0] if lat_true.ndim == 1 else -1
    expected = {'C_b_n_nav': (C_nav, (m, 3, 3)), 'C_b_n_true': (C_true, (m, 3, 3)),
                'v_n_nav': (v_nav, (m, 3)), 'v_n_true': (v_true, (m, 3)),
                'latitude_nav': (lat_nav, (m,)), 'latitude_true': (lat_true, (m,)),
                'longitude_nav': (lon_nav, (m,)), 'longitude_true': (lon_true, (m,))}
    for name, (array, shape) in expected.items():
        if array.shape != shape:
            raise NavErrorsError(f'{name}: expected shape {shape} (M from latitude_true), '
                                 f'got {array.shape}')
    heading_nav, pitch_nav, roll_nav = euler_from_dcm(C_nav)
    heading_true, pitch_true, roll_true = euler_from_dcm(C_true)
    d_lat = lat_nav - lat_true
    d_lon = _wrap(lon_nav - lon_true)
    north_nmi, east_nmi = nautical_miles_of_position_error(
        latitude_error=d_lat, longitude_error=d_lon, latitude=lat_true)
    return ErrorSeries(
        attitude=attitude_error(C_nav, C_true),
        heading=_wrap(heading_nav - heading_true),
        pitch=_wrap(pitch_nav - pitch_true),
        roll=_wrap(roll_nav - roll_true),
        velocity=v_nav - v_true,
        latitude=d_lat,
        longitude=d_lon,
        lat_nmi=np.asarray(north_nmi, dtype=np.float64),
        lon_nmi=np.asarray(east_nmi, dtype=np.float64),
    )
