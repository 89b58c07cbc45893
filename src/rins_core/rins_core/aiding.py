"""
Simulated aiding measurements for the filter: the truth plus seeded white noise.

A batch run knows the truth, so it can make every measurement the filter asks for
(:data:`rins_core.filter_nav.AidingSource`): the zero-velocity and known-position
measurements at mooring during alignment, and the position fixes and velocity
measurements of the navigation phase. Each is the true value at the sample plus white
noise of the standard deviation the filter assumes for it, so that the filter's model of
the measurement is right and its consistency can be judged:

- ``zero_velocity``: ``[0, 0]`` (the moored ship's residual motion as white noise; the
  simulated vehicle does not translate);
- ``mooring_position``, ``position``: true latitude and longitude, North and East noise in
  metres converted with the radii at the true latitude (the mooring's survey error is
  white here: a constant offset is not modelled);
- ``velocity_n``: true ``[v_E, v_N]``; ``velocity_b``: ``C_n_b v_n`` of the true attitude;
- ``zero_vertical_velocity``: ``[0]`` (the scenario holds its height), the residual motion
  as white noise like the horizontal zero velocity;
- with the filter's vertical channel integrated (``vertical_channel='free'``): the zero
  velocity has the Up component too (``[0, 0, 0]``), the mooring position the true height
  plus noise of the same sigma (``[lat, lon, h]``), and ``height`` (the filter's height
  reference) is the true height plus white noise;
- the height reference of the damped vertical channel (:class:`SimulatedHeightReference`,
  for the strapdown rather than the filter): the true height plus white noise.

Every kind draws from its own :class:`numpy.random.SeedSequence` stream under the run's
seed (spawn keys :data:`AIDING_STREAMS`, far from the IMU's), so switching one aiding on or
off never changes another's numbers or the IMU's.
"""

import math

import numpy as np
from numpy.typing import NDArray

from rins_core.earth import radii_kernel
from rins_core.filter_nav import (
    HEIGHT,
    MOORING_POSITION,
    POSITION_FIX,
    VELOCITY_B,
    VELOCITY_N,
    ZERO_VELOCITY,
    ZERO_VERTICAL_VELOCITY,
    FilterSettings,
)
from rins_core.ins_filter import FilterError
from rins_core.trajectory import Scenario

Array = NDArray[np.float64]

AIDING_STREAMS: dict[str, int] = {
    ZERO_VELOCITY: 100,
    MOORING_POSITION: 101,
    POSITION_FIX: 102,
    VELOCITY_N: 103,
    VELOCITY_B: 104,
    ZERO_VERTICAL_VELOCITY: 105,
    HEIGHT: 107,
}
"""Spawn key of each measurement's noise stream under the run's seed."""

HEIGHT_REFERENCE_STREAM = 106
"""Spawn key of the height reference's noise stream (:class:`SimulatedHeightReference`)."""


class SimulatedAiding:
    """
    The :data:`~rins_core.filter_nav.AidingSource` of a batch run.

    Parameters
    ----------
    scenario : Scenario, the vehicle truth
    settings : FilterSettings, the noise of each measurement (what the filter assumes)
    rate_hz : float, IMU sample rate (sample ``k`` is at ``k / rate_hz``)
    seed : int, the run's seed
    t0 : float, s, scenario time of sample 0 (a live navigator starts at its first joint
        state's stamp)
    """

    def __init__(self, scenario: Scenario, settings: FilterSettings, rate_hz: float,
                 seed: int, *, t0: float = 0.0) -> None:
        self._scenario = scenario
        self._rate_hz = float(rate_hz)
        self._t0 = float(t0)
        self._vertical = settings.vertical_channel == 'free'
        self._sigma = {ZERO_VELOCITY: settings.zero_velocity_sigma,
                       MOORING_POSITION: settings.mooring_position_sigma,
                       ZERO_VERTICAL_VELOCITY: settings.vertical_velocity_sigma,
                       **{a.kind: a.sigma for a in settings.aiding}}
        self._rng = {kind: np.random.default_rng(np.random.SeedSequence(int(seed),
                                                                        spawn_key=(key,)))
                     for kind, key in AIDING_STREAMS.items()}

    def __call__(self, kind: str, k: int) -> Array:
        """The measured value of ``kind`` at sample ``k``."""
        if kind not in self._sigma:
            raise FilterError(f'measurement {kind!r}: no noise configured for it')
        sigma = self._sigma[kind]
        rng = self._rng[kind]
        t = self._t0 + k / self._rate_hz
        sc = self._scenario
        if kind == ZERO_VELOCITY:
            result: Array = rng.standard_normal(3 if self._vertical else 2) * sigma
            return result
        if kind == ZERO_VERTICAL_VELOCITY:
            # The scenario holds its height: the true vertical velocity is zero.
            result = rng.standard_normal(1) * sigma
            return result
        if kind in (MOORING_POSITION, POSITION_FIX):
            lat, lon, h = (float(x) for x in sc.position(t))
            north, east = rng.standard_normal(2) * sigma
            R_M, R_N = radii_kernel(lat)
            fix = [lat + north / (R_M + h), lon + east / ((R_N + h) * math.cos(lat))]
            if self._vertical and kind == MOORING_POSITION:
                fix.append(h + float(rng.standard_normal()) * sigma)
            return np.array(fix)
        if kind == HEIGHT:
            _, _, h = (float(x) for x in sc.position(t))
            return np.array([h + float(rng.standard_normal()) * sigma])
        v_n = sc.velocity_n(t).reshape(3)
        if kind == VELOCITY_N:
            result = v_n[:2] + rng.standard_normal(2) * sigma
            return result
        if kind == VELOCITY_B:
            result = sc.C_b_n(t).T @ v_n + rng.standard_normal(3) * sigma
            return result
        raise FilterError(f'measurement {kind!r}: not simulated')


class ExactMooring:
    """
    The mooring measurements of :class:`SimulatedAiding` without their noise.

    Zero velocities and the true position, for noise-free checks of the filter: a test or a
    study puts it in the batch's place of :class:`SimulatedAiding` (the same arguments).
    """

    def __init__(self, scenario: Scenario, settings: FilterSettings, rate_hz: float,
                 seed: int, *, t0: float = 0.0) -> None:
        self._scenario = scenario
        self._rate_hz = float(rate_hz)

    def __call__(self, kind: str, k: int) -> Array:
        """The exact value of the mooring measurement ``kind`` at sample ``k``."""
        if kind == MOORING_POSITION:
            lat, lon, _ = (float(x) for x in self._scenario.position(k / self._rate_hz))
            return np.array([lat, lon])
        return np.zeros(1 if kind == ZERO_VERTICAL_VELOCITY else 2)


class SimulatedHeightReference:
    """
    Height references for the damped vertical channel: the truth plus white noise.

    A reference every ``period`` samples (at ``k % period == 0``), the true height at
    ``t0 + k / rate_hz`` plus white noise of ``sigma``. The noise of reference ``j = k /
    period`` comes from its own stream, spawn key ``(HEIGHT_REFERENCE_STREAM, j)`` under
    the run's seed, so the values do not depend on how the samples are chunked or asked
    for again (the live navigator retries a chunk one sample at a time).

    Parameters
    ----------
    scenario : Scenario, the vehicle truth
    rate_hz : float, IMU sample rate
    seed : int, the run's seed
    period : int >= 1, samples between references
    sigma : float, m, noise standard deviation
    t0 : float, s, scenario time of sample 0 (as :class:`SimulatedAiding`)
    """

    def __init__(self, scenario: Scenario, rate_hz: float, seed: int, *, period: int,
                 sigma: float, t0: float = 0.0) -> None:
        if period < 1:
            raise FilterError(f'height reference period = {period!r} samples: allowed: >= 1')
        self._scenario = scenario
        self._rate_hz = float(rate_hz)
        self._seed = int(seed)
        self._period = int(period)
        self._sigma = float(sigma)
        self._t0 = float(t0)

    def references(self, k0: int, k1: int) -> Array:
        """
        The references of samples ``k0 + 1 .. k1`` (m), NaN where there is none.

        For :meth:`rins_core.strapdown.Strapdown.run`'s ``height_reference``.
        """
        out = np.full(k1 - k0, np.nan)
        first = -(-(k0 + 1) // self._period) * self._period
        k = np.arange(first, k1 + 1, self._period, dtype=np.int64)
        if k.size:
            _, _, h = self._scenario.position(self._t0 + k / self._rate_hz)
            noise = np.array([np.random.default_rng(np.random.SeedSequence(
                self._seed, spawn_key=(HEIGHT_REFERENCE_STREAM, int(j)))).standard_normal()
                for j in k // self._period])
            out[k - (k0 + 1)] = np.asarray(h) + self._sigma * noise
        return out
