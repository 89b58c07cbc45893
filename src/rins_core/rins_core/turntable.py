"""
Turntable kinematics: gimbal profile, ``C_p_b``, ``w_bp_p``, mounting, imperfections.

A scheme is compiled into a piecewise-quadratic gimbal profile giving the gimbal angles and
rates at any time; the IMU mounting ``C_m_p`` and the optional imperfections of a real
turntable complete the model.

Geometry (docs/design.md section 2): the outer gimbal ``alpha`` turns about ``b``'s z axis, the
inner gimbal ``beta`` about the outer gimbal's x axis, ``C_p_b = Rz(alpha) @ Rx(beta)``.
With a non-orthogonality ``delta`` the inner axis is tilted by ``delta`` out of the plane
perpendicular to the outer axis, towards +z: ``C_p_b = Rz(alpha) @ Ry(-delta) @ Rx(beta)``.
"""

from collections.abc import Sequence
from dataclasses import dataclass, field
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.params import ConfigError, check_number
from rins_core.rotation import dcm_from_euler, rx, ry, rz
from rins_core.schedule import Scheme
from rins_core.units import DEG

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

SQRT2, SQRT3, SQRT6 = math.sqrt(2.0), math.sqrt(3.0), math.sqrt(6.0)

BODY_DIAGONAL_C_M_P = np.array(
    [
        [SQRT3 / 3, SQRT3 / 3, -SQRT3 / 3],
        [-SQRT2 / 2, SQRT2 / 2, 0.0],
        [SQRT6 / 6, SQRT6 / 6, SQRT6 / 3],
    ]
)
"""The design's body-diagonal mounting: p's x axis (the inner gimbal axis) is the IMU cube's
body diagonal [1, 1, -1]/sqrt(3) in ``m``, at 54.7 deg to every sensitive axis."""

MOUNTINGS: dict[str, Array] = {'traditional': np.eye(3), 'body_diagonal': BODY_DIAGONAL_C_M_P}

# A user's mounting matrix must be a rotation to this accuracy: looser than round-off of
# a matrix typed with ~16 digits, far tighter than any physically meaningful misalignment.
_ORTHONORMAL_TOLERANCE = 1e-9


class TurntableError(ConfigError):
    """Bad turntable or mounting configuration; the message names the parameter."""


def mounting_matrix(spec: str | Sequence[Any] | Array, *, name: str = 'mount') -> Array:
    """
    ``C_m_p`` from a mounting specification.

    Parameters
    ----------
    spec : str, 3 numbers or 3x3 numbers
        ``'traditional'`` (identity), ``'body_diagonal'`` (the design's matrix), a 3x3 matrix
        ``C_m_p`` (rows), or an Euler triple ``[heading_deg, pitch_deg, roll_deg]`` giving
        ``C_m_p = Rz(heading) @ Rx(pitch) @ Ry(roll)``.
    name : str, parameter name for error messages

    Raises
    ------
    TurntableError
        If the name is unknown or the matrix is not orthonormal with determinant +1.
    """
    if isinstance(spec, str):
        if spec not in MOUNTINGS:
            raise TurntableError(
                f'{name} = {spec!r}: allowed: traditional, body_diagonal, a 3x3 rotation '
                'matrix, or [heading_deg, pitch_deg, roll_deg]'
            )
        return MOUNTINGS[spec].copy()
    try:
        values = np.asarray(spec, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TurntableError(f'{name} = {spec!r}: not numeric ({exc})') from exc
    if values.shape == (3,):
        if not np.all(np.isfinite(values)):
            raise TurntableError(f'{name} = {spec!r}: Euler angles must be finite')
        heading, pitch, roll = values * DEG
        result: Array = dcm_from_euler(heading, pitch, roll)
        return result
    if values.shape == (9,):
        values = values.reshape(3, 3)
    if values.shape != (3, 3):
        raise TurntableError(
            f'{name} = {spec!r}: expected a name, 3 Euler angles (deg) or a 3x3 matrix'
        )
    orthogonality = float(np.max(np.abs(values @ values.T - np.eye(3))))
    if not math.isfinite(orthogonality) or orthogonality > _ORTHONORMAL_TOLERANCE:
        raise TurntableError(
            f'{name} = {values.tolist()}: not orthonormal (max |C C^T - I| = '
            f'{orthogonality:.3g}, allowed <= {_ORTHONORMAL_TOLERANCE:g})'
        )
    if np.linalg.det(values) < 0:
        raise TurntableError(f'{name} = {values.tolist()}: determinant -1, a reflection; '
                             'allowed: a rotation (determinant +1)')
    return values


@dataclass(frozen=True)
class GimbalProfile:
    """
    One cycle of a scheme as piecewise-quadratic gimbal angles.

    In segment ``k`` (``start[k] <= tau < start[k+1]``, ``tau`` the time into the cycle),
    each gimbal angle is ``angle0 + rate0 (tau - start) + acc (tau - start)^2 / 2``. The
    whole profile repeats every ``period`` seconds, each repetition adding ``net_outer`` and
    ``net_inner`` to the angles. Plain arrays, so compiled kernels can use them directly.
    """

    period: float
    start: Array
    outer0: Array
    outer_rate0: Array
    outer_acc: Array
    inner0: Array
    inner_rate0: Array
    inner_acc: Array
    step: IntArray
    net_outer: float
    net_inner: float

    @property
    def breakpoints(self) -> Array:
        """Segment starts within the cycle, including 0 and excluding ``period``."""
        return self.start


def compile_scheme(scheme: Scheme) -> GimbalProfile:
    """Compile a scheme into its :class:`GimbalProfile`."""
    rows: list[tuple[float, float, float, float, float, float, float, int]] = []
    t = 0.0
    angle = {'outer': 0.0, 'inner': 0.0}

    def add(duration: float, gimbal: str, rate0: float, acc: float, step: int) -> None:
        nonlocal t
        # A nominal duration comes back from radians with round-off (180 deg / 6 deg/s is
        # 29.999999999999996 s): snap a segment end lying within round-off of a whole
        # nanosecond onto it, so that breakpoints land exactly on sample ticks.
        end = t + duration
        end_ns = round(end * 1e9) / 1e9
        if abs(end_ns - end) <= 64.0 * math.ulp(max(abs(end), 1.0)):
            end = end_ns
        duration = end - t
        if duration <= 0.0:
            return
        moving = {'outer': (0.0, 0.0), 'inner': (0.0, 0.0)}
        moving[gimbal] = (rate0, acc)
        rows.append((t, angle['outer'], *moving['outer'], angle['inner'], *moving['inner'],
                     step))
        angle[gimbal] += rate0 * duration + 0.5 * acc * duration * duration
        t = end

    for index, move in enumerate(scheme.moves, start=1):
        sign = math.copysign(1.0, move.angle)
        target = angle[move.gimbal] + move.angle
        if move.acceleration is None:
            add(abs(move.angle) / move.rate, move.gimbal, sign * move.rate, 0.0, index)
        else:
            peak = move.peak_rate
            ramp = peak / move.acceleration
            cruise = abs(move.angle) / peak - ramp
            add(ramp, move.gimbal, 0.0, sign * move.acceleration, index)
            add(cruise, move.gimbal, sign * peak, 0.0, index)
            add(ramp, move.gimbal, sign * peak, -sign * move.acceleration, index)
        # Snap to the exact target so that round-off never accumulates across steps.
        angle[move.gimbal] = target
        add(move.rest, move.gimbal, 0.0, 0.0, index)

    table = np.array([r[:7] for r in rows], dtype=np.float64)
    return GimbalProfile(
        period=t,
        start=table[:, 0].copy(),
        outer0=table[:, 1].copy(), outer_rate0=table[:, 2].copy(), outer_acc=table[:, 3].copy(),
        inner0=table[:, 4].copy(), inner_rate0=table[:, 5].copy(), inner_acc=table[:, 6].copy(),
        step=np.array([r[7] for r in rows], dtype=np.int64),
        net_outer=scheme.net_angle('outer'), net_inner=scheme.net_angle('inner'),
    )


@dataclass(frozen=True)
class GimbalState:
    """Gimbal angles (rad), rates (rad/s), 1-based step index and 0-based cycle at times t."""

    alpha: Array
    beta: Array
    alpha_rate: Array
    beta_rate: Array
    step: IntArray
    cycle: IntArray


def _segment_at(profile: GimbalProfile, t: ArrayLike) -> tuple[Array, IntArray, Array]:
    """Cycle number, segment index and time into the segment at times ``t``."""
    t = np.asarray(t, dtype=np.float64)
    cycle = np.floor(t / profile.period)
    tau = t - cycle * profile.period
    k = np.clip(np.searchsorted(profile.start, tau, side='right') - 1, 0, len(profile.start) - 1)
    return cycle, k, tau - profile.start[k]


def gimbal_state(profile: GimbalProfile, t: ArrayLike) -> GimbalState:
    """
    Evaluate the profile at times ``t`` (s, any shape).

    At a segment boundary the later segment applies (rates are right-continuous), so an
    ideal profile whose step durations are multiples of the sample interval changes rate
    exactly on sample ticks.
    """
    cycle, k, dt = _segment_at(profile, t)
    alpha = (profile.outer0[k] + dt * (profile.outer_rate0[k] + 0.5 * profile.outer_acc[k] * dt)
             + cycle * profile.net_outer)
    beta = (profile.inner0[k] + dt * (profile.inner_rate0[k] + 0.5 * profile.inner_acc[k] * dt)
            + cycle * profile.net_inner)
    alpha_rate, beta_rate = gimbal_rates(profile, t)
    return GimbalState(
        alpha=alpha,
        beta=beta,
        alpha_rate=alpha_rate,
        beta_rate=beta_rate,
        step=profile.step[k],
        cycle=cycle.astype(np.int64),
    )


def gimbal_rates(profile: GimbalProfile, t: ArrayLike, *,
                 out: tuple[Array, Array] | None = None) -> tuple[Array, Array]:
    """
    The outer and inner rates of :func:`gimbal_state` (rad/s) at times ``t`` (s, any shape).

    Compiled: a batch run asks for the rates at every sample tick. ``out``: two 1-D arrays
    of ``t``'s size to write them into (e.g. the columns of one ``(N, 2)`` array), returned.
    """
    times = np.asarray(t, dtype=np.float64)
    flat = np.ascontiguousarray(times.reshape(-1))
    if out is None:
        alpha_rate, beta_rate = np.empty(flat.shape[0]), np.empty(flat.shape[0])
    else:
        alpha_rate, beta_rate = out
        if alpha_rate.shape != flat.shape or beta_rate.shape != flat.shape:
            raise TurntableError(f'out: shapes {alpha_rate.shape}, {beta_rate.shape}; '
                                 f'allowed: {flat.shape} (one per time)')
    _rates_kernel(profile.period, profile.start, profile.outer_rate0, profile.outer_acc,
                  profile.inner_rate0, profile.inner_acc, flat, alpha_rate, beta_rate)
    if out is not None:
        return out
    # [()]: a number for a number, as numpy's indexing gives.
    a: Array = alpha_rate.reshape(times.shape)[()]
    b: Array = beta_rate.reshape(times.shape)[()]
    return a, b


@jit
def _rates_kernel(period: float, start: Array, outer_rate0: Array, outer_acc: Array,
                  inner_rate0: Array, inner_acc: Array, t: Array, alpha_rate: Array,
                  beta_rate: Array) -> None:
    """The rates at ``t`` into ``alpha_rate``, ``beta_rate``: :func:`_segment_at`'s steps."""
    last = start.shape[0] - 1
    k = 0
    for i in range(t.shape[0]):
        cycle = np.floor(t[i] / period)
        tau = t[i] - cycle * period
        # The segment: the last start <= tau (numpy's searchsorted 'right' - 1, clipped;
        # NaN sorts after every start there). Times in order mostly stay in the last one.
        if tau != tau:
            k = last
        elif start[k] <= tau and (k == last or tau < start[k + 1]):
            pass
        else:
            lo, hi = 0, last + 1
            while lo < hi:
                mid = (lo + hi) >> 1
                if start[mid] <= tau:
                    lo = mid + 1
                else:
                    hi = mid
            k = min(max(lo - 1, 0), last)
        dt = tau - start[k]
        alpha_rate[i] = outer_rate0[k] + outer_acc[k] * dt
        beta_rate[i] = inner_rate0[k] + inner_acc[k] * dt


def C_p_b(alpha: ArrayLike, beta: ArrayLike, *, nonorthogonality: float = 0.0) -> Array:
    """
    Rotation frame to base: ``Rz(alpha) @ Ry(-delta) @ Rx(beta)`` (``delta`` = 0 ideally).

    Parameters
    ----------
    alpha, beta : (...) arrays, rad
    nonorthogonality : float, rad, tilt ``delta`` of the inner axis towards the outer axis

    Returns
    -------
    (..., 3, 3) array
    """
    if nonorthogonality == 0.0:
        result: Array = rz(alpha) @ rx(beta)
    else:
        result = rz(alpha) @ ry(-nonorthogonality) @ rx(beta)
    return result


def w_bp_p(
    beta: ArrayLike, alpha_rate: ArrayLike, beta_rate: ArrayLike, *,
    nonorthogonality: float = 0.0,
) -> Array:
    """
    Rate of ``p`` relative to ``b`` in ``p`` coordinates (rad/s), shape ``(..., 3)``.

    ``w_bp_p = [beta_rate, 0, 0] + Rx(beta)^T Ry(-delta)^T [0, 0, alpha_rate]``: the inner
    rate is along p's x axis; the outer rate is along b's z axis, seen through the inner
    gimbal (and the axis tilt).
    """
    beta = np.asarray(beta, dtype=np.float64)
    alpha_rate = np.asarray(alpha_rate, dtype=np.float64)
    beta_rate = np.asarray(beta_rate, dtype=np.float64)
    zero = np.zeros(np.broadcast(beta, alpha_rate, beta_rate).shape)
    outer_axis_b = np.stack([zero, zero, alpha_rate + zero], axis=-1)
    R = ry(-nonorthogonality) @ rx(beta) if nonorthogonality else rx(beta)
    outer_in_p = np.einsum('...ji,...j->...i', R + zero[..., None, None], outer_axis_b)
    outer_in_p[..., 0] += beta_rate
    result: Array = outer_in_p
    return result


@dataclass(frozen=True)
class TurntableImperfections:
    """
    Imperfections of a real turntable; all zero (off) by default.

    Attributes
    ----------
    nonorthogonality : float, rad
        Tilt of the inner gimbal axis out of the plane perpendicular to the outer axis.
        Present in the truth; the navigation assumes ideal axes, as it would in practice.
    encoder_resolution : float, rad
        Quantisation step of both encoders (0: exact readings).
    encoder_noise : float, rad
        Standard deviation of white noise on both encoder readings.
    """

    nonorthogonality: float = 0.0
    encoder_resolution: float = 0.0
    encoder_noise: float = 0.0

    def __post_init__(self) -> None:
        for key in ('nonorthogonality', 'encoder_resolution', 'encoder_noise'):
            value = getattr(self, key)
            object.__setattr__(self, key, check_number(
                key, value, minimum=None if key == 'nonorthogonality' else 0.0, unit='rad',
                error=TurntableError))


@dataclass(frozen=True)
class Turntable:
    """
    A scheme on a turntable: the kinematics of the true gimbals and the encoder readings.

    Parameters
    ----------
    scheme : Scheme
    imperfections : TurntableImperfections, default ideal
    """

    scheme: Scheme
    imperfections: TurntableImperfections = field(default_factory=TurntableImperfections)
    profile: GimbalProfile = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, 'profile', compile_scheme(self.scheme))

    def state(self, t: ArrayLike) -> GimbalState:
        """True gimbal angles, rates, step and cycle at times ``t`` (s)."""
        return gimbal_state(self.profile, t)

    def rates(self, t: ArrayLike, *, out: tuple[Array, Array] | None = None
              ) -> tuple[Array, Array]:
        """True outer and inner gimbal rates (rad/s) at times ``t`` (see :func:`gimbal_rates`)."""
        return gimbal_rates(self.profile, t, out=out)

    def C_p_b(self, t: ArrayLike) -> Array:
        """True ``C_p_b`` at times ``t``, shape ``(..., 3, 3)``."""
        s = self.state(t)
        return C_p_b(s.alpha, s.beta, nonorthogonality=self.imperfections.nonorthogonality)

    def w_bp_p(self, t: ArrayLike) -> Array:
        """True ``w_bp_p`` (rad/s) at times ``t``, shape ``(..., 3)``."""
        s = self.state(t)
        return w_bp_p(s.beta, s.alpha_rate, s.beta_rate,
                      nonorthogonality=self.imperfections.nonorthogonality)

    def encoder_readings(
        self, alpha: ArrayLike, beta: ArrayLike, rng: np.random.Generator | None = None
    ) -> tuple[Array, Array]:
        """
        Encoder readings of true angles: quantised, then with white noise if configured.

        Noise is drawn from ``rng`` as an ``(N, 2)`` block (outer, inner) per call, so
        consecutive calls reproduce one long call bit for bit.
        """
        a = np.asarray(alpha, dtype=np.float64)
        b = np.asarray(beta, dtype=np.float64)
        q = self.imperfections.encoder_resolution
        if q > 0.0:
            a = np.round(a / q) * q
            b = np.round(b / q) * q
        sigma = self.imperfections.encoder_noise
        if sigma > 0.0:
            if rng is None:
                raise TurntableError('encoder_noise > 0 needs a seeded numpy Generator')
            noise = rng.standard_normal(a.shape + (2,)) * sigma
            a = a + noise[..., 0]
            b = b + noise[..., 1]
        return a, b
