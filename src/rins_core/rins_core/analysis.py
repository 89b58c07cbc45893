"""
Error-modulation analysis of a rotation scheme (docs/design.md section 5.3).

The vehicle is held level and still (``C_b_n = I``) and the Earth's rate is ignored, so the
only rotation the gyros see is the turntable's, ``w_im_m = C_m_p^T w_bp_p``. A gyro error
``measured = (I + E) @ true + bias`` then drives the attitude error at the rate

    phi_dot_n = C_p_b C_m_p (E C_m_p^T w_bp_p + bias_m),

which is integrated over every step of one cycle of the scheme. ``E`` is the scale-factor
matrix ``K = diag(k, k, k)`` or the installation matrix ``A`` (all six off-diagonal angles
equal to ``k``); ``'bias'`` is a constant drift ``k`` on every gyro (rad/s). Results are
linear in ``k`` and are given per unit ``k``.

Sign convention
---------------
``phi`` is the small rotation, in ``n``, from the true attitude to the computed one:
``C_m_n_computed = (I + [phi x]) C_m_n_true``. A gyro reading ``(1 + k)`` times the true
rate about Up makes the computed heading run ahead, so ``phi_U = +k * angle``. This is the
sign of the paper's and the design document's rate ``C_p_b C_m_p (K + A) C_m_p^T w_bp_p``
and the one that reproduces the design document's reference entries. The psi-angle
convention of Titterton & Weston and Groves, ``C_computed = (I - [phi x]) C_true``, has
``phi_dot = -C_m_n delta_w_im_m`` and every attitude entry of this module with the opposite
sign.

The velocity error uses the step-end simplification of Wei, Zha & Chang 2022: the attitude
error after step ``i`` acts on gravity for one step time ``t_r``, so in units of
``k g t_r``, ``dv_E(j) = -sum_{i<=j} phi_N(i)`` and ``dv_N(j) = sum_{i<=j} phi_E(i)``.

References
----------
Wei, Zha & Chang 2022, Meas. Sci. Technol. 33 095105, section 3 (error modulation).
Zha, Chang & He 2020, IEEE Sensors J. 20 3788.
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math
from typing import Any, Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core.params import ConfigError, check_array
from rins_core.schedule import Scheme
from rins_core.turntable import C_p_b, GimbalProfile, compile_scheme, mounting_matrix, w_bp_p

Array = NDArray[np.float64]

ErrorKind = Literal['scale_factor', 'installation', 'bias']
ERROR_KINDS: tuple[ErrorKind, ...] = get_args(ErrorKind)

# Indices into the attitude error (E, N, U) and the horizontal velocity error (E, N).
PHI_E, PHI_N, PHI_U = 0, 1, 2
DV_E, DV_N = 0, 1

# Gauss-Legendre order and the largest gimbal angle (rad) one quadrature panel may sweep.
# On a panel sweeping at most pi/4 the integrand is a trigonometric polynomial of the angles,
# and the 16-point rule's error is of order (pi/4)^32 / 32! ~ 1e-39: far below round-off.
_GL_ORDER = 16
_MAX_PANEL_SWEEP = math.pi / 4.0
_GL_NODES, _GL_WEIGHTS = (np.asarray(a, dtype=np.float64)
                          for a in np.polynomial.legendre.leggauss(_GL_ORDER))


class AnalysisError(ConfigError):
    """Bad input to the error-modulation analysis; the message names the argument."""


def unit_error_matrix(error: ErrorKind) -> Array:
    """
    Gyro error matrix ``E`` for ``k = 1``: ``K = I`` or ``A = ones - I``; zero for ``'bias'``.

    Parameters
    ----------
    error : 'scale_factor', 'installation' or 'bias'

    Returns
    -------
    (3, 3) array, dimensionless per unit ``k``
    """
    if error == 'scale_factor':
        return np.eye(3)
    if error == 'installation':
        return np.ones((3, 3)) - np.eye(3)
    if error == 'bias':
        return np.zeros((3, 3))
    raise AnalysisError(f'error = {error!r}: allowed: ' + ', '.join(ERROR_KINDS))


@dataclass(frozen=True)
class StepError:
    """
    Cumulative errors at the end of one step of the first cycle, per unit error ``k``.

    Attributes
    ----------
    step : int, 1-based step index
    attitude_error_enu : (3,) array, rad per unit ``k`` (s for a bias ``k`` in rad/s)
    velocity_error_en : (2,) array, in units of ``k g t_r`` (step-end simplification)
    """

    step: int
    attitude_error_enu: Array
    velocity_error_en: Array


@dataclass(frozen=True)
class ModulationTable:
    """
    Per-step attitude and velocity errors of one scheme, mounting and error kind.

    Attributes
    ----------
    scheme : str, the scheme's name
    error : 'scale_factor', 'installation' or 'bias'
    C_m_p : (3, 3) array, the mounting analysed
    steps : tuple of StepError, one per step of the scheme
    mean_attitude_error_enu : (3,) array, mean over the steps of ``attitude_error_enu``
    mean_velocity_error_en : (2,) array, mean over the steps of ``velocity_error_en``
    """

    scheme: str
    error: ErrorKind
    C_m_p: Array
    steps: tuple[StepError, ...]
    mean_attitude_error_enu: Array
    mean_velocity_error_en: Array

    @property
    def attitude(self) -> Array:
        """Cumulative attitude error after each step, ``(n_steps, 3)`` (E, N, U)."""
        return np.array([s.attitude_error_enu for s in self.steps])

    @property
    def velocity(self) -> Array:
        """Cumulative velocity error after each step, ``(n_steps, 2)`` (E, N)."""
        return np.array([s.velocity_error_en for s in self.steps])


def _segment_bounds(profile: GimbalProfile) -> tuple[Array, Array]:
    ends = np.append(profile.start[1:], profile.period)
    return profile.start, ends


def _segment_integral(
    profile: GimbalProfile, k: int, duration: float, M_p: Array, bias_p: Array
) -> Array:
    """Integral of ``C_p_b (M_p w_bp_p + bias_p)`` over segment ``k`` of the profile."""
    sweep = (abs(profile.outer_rate0[k]) + abs(profile.inner_rate0[k])) * duration + 0.5 * (
        abs(profile.outer_acc[k]) + abs(profile.inner_acc[k])) * duration * duration
    panels = max(1, math.ceil(sweep / _MAX_PANEL_SWEEP))
    edges = np.linspace(0.0, duration, panels + 1)
    half = 0.5 * np.diff(edges)
    # Times since the segment start at every node of every panel, and their weights.
    dt = ((edges[:-1] + half)[:, None] + half[:, None] * _GL_NODES[None, :]).ravel()
    weights = (half[:, None] * _GL_WEIGHTS[None, :]).ravel()
    alpha = profile.outer0[k] + dt * (profile.outer_rate0[k] + 0.5 * profile.outer_acc[k] * dt)
    beta = profile.inner0[k] + dt * (profile.inner_rate0[k] + 0.5 * profile.inner_acc[k] * dt)
    alpha_rate = profile.outer_rate0[k] + profile.outer_acc[k] * dt
    beta_rate = profile.inner_rate0[k] + profile.inner_acc[k] * dt
    # Error rate in p (the IMU is fixed to p), then seen from b (= n here).
    rate_p = w_bp_p(beta, alpha_rate, beta_rate) @ M_p.T + bias_p
    rate_b = np.einsum('nij,nj->ni', C_p_b(alpha, beta), rate_p)
    result: Array = weights @ rate_b
    return result


def step_attitude_increments(
    scheme: Scheme,
    C_m_p: str | Sequence[Any] | Array,
    *,
    error_matrix: ArrayLike | None = None,
    bias_m: ArrayLike | None = None,
) -> Array:
    """
    Attitude error accumulated during each step of one cycle (not cumulative).

    Integrates ``phi_dot_n = C_p_b C_m_p (E C_m_p^T w_bp_p + bias_m)`` over every step (turn
    and rest), splitting at the profile's breakpoints, with ``C_b_n = I``, no Earth rate and
    an ideal turntable. See the module docstring for the sign convention.

    Parameters
    ----------
    scheme : Scheme
    C_m_p : mounting name, (3, 3) rotation or Euler triple, see
        :func:`rins_core.turntable.mounting_matrix`
    error_matrix : (3, 3) array, dimensionless, gyro error ``E`` in ``m`` (default zero)
    bias_m : (3,) array, rad/s, gyro bias in ``m`` (default zero)

    Returns
    -------
    (n_steps, 3) array, rad: attitude error (E, N, U) gained during each step
    """
    C = mounting_matrix(C_m_p, name='C_m_p')
    E = np.zeros((3, 3)) if error_matrix is None else check_array(
        'error_matrix', error_matrix, shape=(3, 3), error=AnalysisError)
    b = np.zeros(3) if bias_m is None else check_array('bias_m', bias_m, shape=(3,),
                                                       unit='rad/s', error=AnalysisError)
    M_p = C @ E @ C.T
    bias_p = C @ b
    profile = compile_scheme(scheme)
    increments = np.zeros((len(scheme.moves), 3))
    for k, (start, end) in enumerate(zip(*_segment_bounds(profile), strict=True)):
        increments[profile.step[k] - 1] += _segment_integral(
            profile, k, float(end - start), M_p, bias_p)
    return increments


def analyze_scheme(
    scheme: Scheme, C_m_p: str | Sequence[Any] | Array, error: ErrorKind
) -> ModulationTable:
    """
    Per-step attitude and velocity error table for equal errors ``k`` on every axis.

    Parameters
    ----------
    scheme : Scheme
    C_m_p : mounting name, (3, 3) rotation or Euler triple, see
        :func:`rins_core.turntable.mounting_matrix`
    error : 'scale_factor' (``K = diag(k, k, k)``), 'installation' (the six angles of ``A``
        all ``k``) or 'bias' (``k`` rad/s on every gyro)

    Returns
    -------
    ModulationTable
        Cumulative attitude error after each step (rad per unit ``k``; s for 'bias') and
        velocity error ``dv_E(j) = -sum_{i<=j} phi_N(i)``, ``dv_N(j) = sum_{i<=j} phi_E(i)``
        (units of ``k g t_r``), with their means over the steps.

    References
    ----------
    Wei, Zha & Chang 2022, section 3; docs/design.md section 5.3 for the reference entries.
    """
    if error not in ERROR_KINDS:
        raise AnalysisError(f'error = {error!r}: allowed: ' + ', '.join(ERROR_KINDS))
    C = mounting_matrix(C_m_p, name='C_m_p')
    bias_m = np.ones(3) if error == 'bias' else None
    increments = step_attitude_increments(scheme, C, error_matrix=unit_error_matrix(error),
                                          bias_m=bias_m)
    attitude = np.cumsum(increments, axis=0)
    velocity = np.cumsum(np.stack([-attitude[:, PHI_N], attitude[:, PHI_E]], axis=-1), axis=0)
    steps = tuple(
        StepError(step=j + 1, attitude_error_enu=attitude[j].copy(),
                  velocity_error_en=velocity[j].copy())
        for j in range(len(attitude))
    )
    return ModulationTable(
        scheme=scheme.name, error=error, C_m_p=C, steps=steps,
        mean_attitude_error_enu=attitude.mean(axis=0),
        mean_velocity_error_en=velocity.mean(axis=0),
    )
