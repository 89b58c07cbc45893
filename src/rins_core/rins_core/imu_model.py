"""
IMU error model: what a real gyro and accelerometer triad adds to the true increments.

Per triad, in increment form over a sample interval ``dt`` (docs/design.md section 3)::

    measured = (I + K + A) @ true + bias dt + b_GM dt + noise,   then quantised

``K = diag(scale factors)``; ``A`` is off-diagonal with the six installation
(non-orthogonality) angles, ``A[0,1] = k12, A[0,2] = k13, A[1,0] = k21, A[1,2] = k23,
A[2,0] = k31, A[2,1] = k32``. White noise has standard deviation ``N sqrt(dt)`` per
increment for a gyro angle random walk ``N`` (rad/sqrt(s)) or an accelerometer noise
density ``N`` ((m/s^2)/sqrt(Hz) = (m/s)/sqrt(s)). Options, off by default: bias
instability as a first-order Gauss-Markov process ``b_GM`` (stationary standard deviation
``sigma``, correlation time ``tau``, exact discretisation ``b_k = phi b_(k-1) +
sigma sqrt(1 - phi^2) w_k`` with ``phi = exp(-dt / tau)``, started from its stationary
distribution and held over each interval), and quantisation to a least significant bit
(LSB) per increment with the remainder carried to the next sample, as an IMU's counter does,
so that the running sum of the output stays within half an LSB of the running sum of its
input.

Random numbers come from one :class:`numpy.random.Generator` per random process (gyro and
accelerometer white noise, gyro and accelerometer bias instability, and the draw of a run's
deterministic errors), each on its own :class:`numpy.random.SeedSequence` child with a
fixed spawn key (:data:`RANDOM_STREAMS`): turning one process on or off never changes
another's numbers. Draws are sequential, so the same seed gives the same bits whatever the
chunking.

Error realizations (:func:`draw_errors`): the bias, scale factor and installation angles of
both triads are ``fixed`` (the configured values, the default), or drawn from the seed:
``signs`` keeps each configured magnitude with a random sign per axis and per angle,
``gaussian`` draws each term from a normal distribution with the configured value as its
standard deviation. One draw of :data:`DRAW_SIZE` standard normals from the
``error_draw`` stream feeds both (``signs`` takes their signs), in the fixed order of
:data:`DRAWN_TERMS`, so a seed's draw does not depend on which terms are switched on and
its noise is the same in every mode.

Parameters in human units (:data:`IMU_ERROR_PARAMS`) are converted to SI once, in
:func:`error_model_from_params`.
"""

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rins_core._jit import jit
from rins_core.params import (
    ConfigError,
    ParamError,
    ParamSpec,
    ParamValue,
    per_axis,
    validate_subset,
)
from rins_core.units import ARCSEC, DEG_PER_H, DEG_PER_SQRT_H, MICRO_G, MICRO_G_PER_SQRT_HZ, PPM

Array = NDArray[np.float64]
Triad = Literal['gyro', 'accel']
TRIADS: tuple[Triad, ...] = ('gyro', 'accel')

TERMS = ('bias', 'white_noise', 'bias_instability', 'scale_factor', 'installation',
         'quantization')
"""Error terms of a triad, as named in :func:`select_errors`."""

INSTALLATION_ORDER = ('k12', 'k13', 'k21', 'k23', 'k31', 'k32')
"""Order of the six installation angles; ``kij`` is ``A[i-1, j-1]``."""

_INSTALLATION_INDEX = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
INSTALLATION_ROWS = np.array([i for i, _ in _INSTALLATION_INDEX], dtype=np.int64)
INSTALLATION_COLUMNS = np.array([j for _, j in _INSTALLATION_INDEX], dtype=np.int64)
"""Row and column of each installation angle in ``A``, in :data:`INSTALLATION_ORDER`."""
INSTALLATION_ROWS.setflags(write=False)
INSTALLATION_COLUMNS.setflags(write=False)

RANDOM_STREAMS: dict[str, int] = {
    'gyro_white_noise': 0,
    'accel_white_noise': 1,
    'gyro_bias_instability': 2,
    'accel_bias_instability': 3,
    'error_draw': 4,
}
"""Spawn key of each random process under the seed: fixed, so adding processes later never
changes the numbers of the existing ones."""

# Words of select_errors: a group name expands to terms of both triads.
_GROUPS: dict[str, tuple[str, ...]] = {
    'bias': ('bias',),
    'random': ('white_noise', 'bias_instability'),
    'scale_factor': ('scale_factor',),
    'installation': ('installation',),
    'white_noise': ('white_noise',),
    'bias_instability': ('bias_instability',),
    'quantization': ('quantization',),
}


class ImuErrorModelError(ConfigError):
    """An IMU error model or error selection is malformed; the message names the field."""


def _vector(value: ArrayLike, *, size: int, name: str, nonnegative: bool = False,
            positive: bool = False) -> Array:
    try:
        array = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ImuErrorModelError(f'{name} = {value!r}: not numeric ({exc})') from exc
    if array.ndim == 0:
        array = np.full(size, float(array))
    if array.shape != (size,):
        raise ImuErrorModelError(f'{name} = {value!r}: allowed: one number or {size}')
    if not np.all(np.isfinite(array)):
        raise ImuErrorModelError(f'{name} = {value!r}: allowed: finite numbers')
    if nonnegative and np.any(array < 0.0):
        raise ImuErrorModelError(f'{name} = {value!r}: allowed: >= 0')
    if positive and np.any(array <= 0.0):
        raise ImuErrorModelError(f'{name} = {value!r}: allowed: > 0')
    array.setflags(write=False)
    return array


def scale_installation_matrix(scale_factor: ArrayLike, installation: ArrayLike) -> Array:
    """
    ``K + A`` of one triad: ``diag(scale_factor)`` plus the six installation angles.

    ``A[0,1] = k12``, ``A[0,2] = k13``, ``A[1,0] = k21``, ``A[1,2] = k23``, ``A[2,0] = k31``,
    ``A[2,1] = k32`` (:data:`INSTALLATION_ORDER`). The error injector applies ``I + K + A``,
    the navigator inverts it for calibrated errors; both are made by
    :func:`triad_matrix_kernel`, the one construction of this matrix.
    """
    K = np.asarray(scale_factor, dtype=np.float64)
    k = np.asarray(installation, dtype=np.float64)
    if K.shape != (3,) or k.shape != (6,):
        raise ImuErrorModelError(f'scale factor {K.shape} / installation {k.shape}: expected '
                                 '3 and 6 values')
    E = np.empty((3, 3))
    triad_matrix_kernel(0.0, K, k, E)
    return E


@jit
def triad_matrix_kernel(diagonal: float, scale_factor: Array, installation: Array,
                        out: Array) -> None:
    """``out = diagonal I + K + A`` (``diagonal`` 0: ``K + A``; 1: ``I + K + A``)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
        out[i, i] = diagonal + scale_factor[i]
    for t in range(6):
        out[INSTALLATION_ROWS[t], INSTALLATION_COLUMNS[t]] = installation[t]


class TriadErrors:
    """
    Errors of one sensor triad (three gyros or three accelerometers), SI units.

    Every argument takes one number (every axis) or one per axis; zero switches a term off.

    Parameters
    ----------
    bias : (3,) rad/s (gyro) or m/s^2 (accelerometer)
    white_noise : (3,) rad/sqrt(s) (angle random walk) or (m/s^2)/sqrt(Hz), >= 0
    scale_factor : (3,) dimensionless, the diagonal of ``K``
    installation : (6,) rad, ``k12 k13 k21 k23 k31 k32`` (off-diagonal ``A``)
    bias_instability : (3,) same unit as ``bias``, Gauss-Markov stationary std, >= 0
    correlation_time : (3,) s, Gauss-Markov correlation time, > 0
    quantization : (3,) rad or m/s, LSB of an increment, >= 0 (0: not quantised)
    """

    __slots__ = ('bias', 'white_noise', 'scale_factor', 'installation', 'bias_instability',
                 'correlation_time', 'quantization')

    bias: Array
    white_noise: Array
    scale_factor: Array
    installation: Array
    bias_instability: Array
    correlation_time: Array
    quantization: Array

    def __init__(
        self, *, bias: ArrayLike = 0.0, white_noise: ArrayLike = 0.0,
        scale_factor: ArrayLike = 0.0, installation: ArrayLike = 0.0,
        bias_instability: ArrayLike = 0.0, correlation_time: ArrayLike = 3600.0,
        quantization: ArrayLike = 0.0,
    ) -> None:
        values = {
            'bias': _vector(bias, size=3, name='bias'),
            'white_noise': _vector(white_noise, size=3, name='white_noise', nonnegative=True),
            'scale_factor': _vector(scale_factor, size=3, name='scale_factor'),
            'installation': _vector(installation, size=6, name='installation'),
            'bias_instability': _vector(bias_instability, size=3, name='bias_instability',
                                        nonnegative=True),
            'correlation_time': _vector(correlation_time, size=3, name='correlation_time',
                                        positive=True),
            'quantization': _vector(quantization, size=3, name='quantization',
                                    nonnegative=True),
        }
        for key, value in values.items():
            object.__setattr__(self, key, value)

    def __setattr__(self, key: str, value: Any) -> None:
        raise AttributeError('TriadErrors is immutable; use replace()')

    def __reduce__(self) -> tuple[Any, ...]:
        # Pickle through the constructor (batch runs cross process boundaries), since the
        # immutable __setattr__ refuses the default slot-by-slot restore.
        return (_triad_errors_from_dict, ({k: getattr(self, k) for k in self.__slots__},))

    def replace(self, **changes: ArrayLike) -> 'TriadErrors':
        """A copy with some terms changed (keyword names as in the constructor)."""
        unknown = set(changes) - set(self.__slots__)
        if unknown:
            raise ImuErrorModelError(f'unknown term(s) {sorted(unknown)}; allowed: '
                                     + ', '.join(self.__slots__))
        current: dict[str, ArrayLike] = {key: getattr(self, key) for key in self.__slots__}
        current.update(changes)
        return TriadErrors(**current)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, TriadErrors):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in self.__slots__)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        fields = ', '.join(f'{k}={getattr(self, k).tolist()}' for k in self.__slots__)
        return f'TriadErrors({fields})'

    def error_matrix(self) -> Array:
        """``K + A`` (3, 3): scale factors on the diagonal, installation angles off it."""
        return scale_installation_matrix(self.scale_factor, self.installation)

    def matrix(self) -> Array:
        """``I + K + A`` (3, 3), the map from true to measured (before bias and noise)."""
        result: Array = np.eye(3) + self.error_matrix()
        return result

    def without(self, *terms: str) -> 'TriadErrors':
        """A copy with the named terms (see :data:`TERMS`) switched off."""
        changes: dict[str, ArrayLike] = {}
        for term in terms:
            if term not in TERMS:
                raise ImuErrorModelError(f'term {term!r}: allowed: ' + ', '.join(TERMS))
            changes[term] = 0.0
        return self.replace(**changes)

    def enabled(self, term: str) -> bool:
        """Whether a term (see :data:`TERMS`) is non-zero on some axis."""
        if term not in TERMS:
            raise ImuErrorModelError(f'term {term!r}: allowed: ' + ', '.join(TERMS))
        return bool(np.any(getattr(self, term) != 0.0))


def _triad_errors_from_dict(values: dict[str, Array]) -> 'TriadErrors':
    return TriadErrors(**values)


@dataclass(frozen=True)
class ImuErrorModel:
    """
    Errors of both triads and the seed of their random parts.

    Attributes
    ----------
    gyro, accel : TriadErrors
    seed : int, >= 0, root of every random stream (:data:`RANDOM_STREAMS`)
    """

    gyro: TriadErrors = field(default_factory=TriadErrors)
    accel: TriadErrors = field(default_factory=TriadErrors)
    seed: int = 0

    def __post_init__(self) -> None:
        for triad in TRIADS:
            if not isinstance(getattr(self, triad), TriadErrors):
                raise ImuErrorModelError(f'{triad} = {getattr(self, triad)!r}: expected '
                                         'TriadErrors')
        if isinstance(self.seed, bool) or not isinstance(self.seed, int | np.integer) \
                or self.seed < 0:
            raise ImuErrorModelError(f'seed = {self.seed!r}: allowed: an integer >= 0')

    def triad(self, name: Triad) -> TriadErrors:
        """The errors of ``'gyro'`` or ``'accel'``."""
        result: TriadErrors = getattr(self, name)
        return result


def default_error_model(seed: int = 1) -> ImuErrorModel:
    """
    The paper's Table 4 errors (docs/design.md section 3), the same on every axis.

    Gyro: bias 0.001 deg/h, angle random walk 0.0003 deg/sqrt(h), scale factor 5 ppm,
    installation 5 arcsec. Accelerometer: bias 10 micro-g, white noise 1 micro-g/sqrt(Hz),
    scale factor 10 ppm, installation 10 arcsec. Bias instability and quantisation off.
    """
    return ImuErrorModel(
        gyro=TriadErrors(bias=0.001 * DEG_PER_H, white_noise=0.0003 * DEG_PER_SQRT_H,
                         scale_factor=5.0 * PPM, installation=5.0 * ARCSEC),
        accel=TriadErrors(bias=10.0 * MICRO_G, white_noise=1.0 * MICRO_G_PER_SQRT_HZ,
                          scale_factor=10.0 * PPM, installation=10.0 * ARCSEC),
        seed=seed,
    )


ERROR_DRAWS = ('fixed', 'signs', 'gaussian')
"""Modes of :func:`draw_errors`."""

DRAWN_TERMS: tuple[tuple[Triad, str, int], ...] = tuple(
    (triad, term, 6 if term == 'installation' else 3)
    for triad in TRIADS for term in ('bias', 'scale_factor', 'installation'))
"""The deterministic terms a run's errors are drawn for, in the order of the draw: (triad,
term, size)."""

DRAW_SIZE = sum(size for _, _, size in DRAWN_TERMS)
"""Standard normals per draw (24: bias 3, scale factor 3, installation 6, both triads)."""


def draw_errors(model: ImuErrorModel, mode: str) -> ImuErrorModel:
    """
    The run's deterministic errors drawn from its seed (see the module docstring).

    Parameters
    ----------
    model : ImuErrorModel, the configured errors; their magnitudes set the draw's scale
        (per axis and per angle) and ``model.seed`` its stream
    mode : 'fixed' (``model`` itself), 'signs' (``|value|`` with a random sign) or
        'gaussian' (``|value| z``, z standard normal)

    Returns
    -------
    ImuErrorModel, with the drawn bias, scale factor and installation of both triads and
    everything else (noise, bias instability, quantisation, seed) as in ``model``

    Raises
    ------
    ImuErrorModelError
        For an unknown mode.
    """
    if mode not in ERROR_DRAWS:
        raise ImuErrorModelError(f'error_draw = {mode!r}: allowed: ' + ', '.join(ERROR_DRAWS))
    if mode == 'fixed':
        return model
    z = random_generator(model.seed, 'error_draw').standard_normal(DRAW_SIZE)
    factors = np.where(z >= 0.0, 1.0, -1.0) if mode == 'signs' else z
    changes: dict[Triad, dict[str, ArrayLike]] = {'gyro': {}, 'accel': {}}
    start = 0
    for triad, term, size in DRAWN_TERMS:
        magnitude = np.abs(getattr(model.triad(triad), term))
        changes[triad][term] = magnitude * factors[start:start + size]
        start += size
    return ImuErrorModel(gyro=model.gyro.replace(**changes['gyro']),
                         accel=model.accel.replace(**changes['accel']), seed=model.seed)


def _selection_words() -> list[str]:
    words = ['none', 'all', *_GROUPS]
    words += [f'{triad}_{group}' for triad in TRIADS for group in _GROUPS]
    return words


def select_errors(model: ImuErrorModel, spec: str) -> ImuErrorModel:
    """
    Keep only the named error terms of ``model``, switching the others off.

    Parameters
    ----------
    model : ImuErrorModel
    spec : str
        ``'none'``, ``'all'``, or a comma-separated list of ``bias``, ``random`` (white
        noise and bias instability), ``scale_factor``, ``installation`` (each for both
        triads), ``white_noise``, ``bias_instability``, ``quantization``, or any of these
        for one triad, e.g. ``gyro_bias``, ``accel_installation``, ``gyro_random``.

    Raises
    ------
    ImuErrorModelError
        For an unknown word, listing the allowed words.
    """
    if not isinstance(spec, str):
        raise ImuErrorModelError(f'errors = {spec!r}: expected a string')
    words = [w.strip() for w in spec.split(',')]
    allowed = _selection_words()
    for word in words:
        if word not in allowed:
            raise ImuErrorModelError(f'errors = {spec!r}: unknown word {word!r}; allowed: '
                                     + ', '.join(allowed) + ' (comma-separated)')
    if 'all' in words or 'none' in words:
        if len(words) > 1:
            raise ImuErrorModelError(f'errors = {spec!r}: "all" and "none" stand alone')
        if words[0] == 'all':
            return model
    keep: dict[Triad, set[str]] = {'gyro': set(), 'accel': set()}
    for word in words:
        if word == 'none':
            continue
        triads: tuple[Triad, ...] = TRIADS
        group = word
        for triad in TRIADS:
            if word.startswith(triad + '_'):
                triads = (triad,)
                group = word[len(triad) + 1:]
        for triad in triads:
            keep[triad].update(_GROUPS[group])
    return ImuErrorModel(
        gyro=model.gyro.without(*(t for t in TERMS if t not in keep['gyro'])),
        accel=model.accel.without(*(t for t in TERMS if t not in keep['accel'])),
        seed=model.seed,
    )


def random_generator(seed: int, stream: str) -> np.random.Generator:
    """
    The generator of one named random process (see :data:`RANDOM_STREAMS`).

    ``SeedSequence(seed, spawn_key=(key,))``: independent of every other stream and of the
    order in which streams are created.
    """
    if stream not in RANDOM_STREAMS:
        raise ImuErrorModelError(f'stream {stream!r}: allowed: ' + ', '.join(RANDOM_STREAMS))
    return np.random.default_rng(
        np.random.SeedSequence(int(seed), spawn_key=(RANDOM_STREAMS[stream],))
    )


@dataclass
class TriadState:
    """
    Mutable state of one triad's error processes.

    Attributes
    ----------
    white_rng, gm_rng : numpy Generators of the white noise and the Gauss-Markov process
    gm : (3,) array, current Gauss-Markov bias (rad/s or m/s^2)
    remainder : (3,) array, quantisation remainder carried to the next sample (rad or m/s)
    """

    white_rng: np.random.Generator
    gm_rng: np.random.Generator
    gm: Array
    remainder: Array


@dataclass
class ImuErrorState:
    """State of both triads and the number of samples processed so far."""

    gyro: TriadState
    accel: TriadState
    samples: int = 0

    @classmethod
    def initial(cls, model: ImuErrorModel) -> 'ImuErrorState':
        """
        The state before the first sample.

        The Gauss-Markov biases start from their stationary distribution ``N(0, sigma^2)``,
        drawn as the first three numbers of their streams (when enabled).
        """
        states = {}
        for triad in TRIADS:
            errors = model.triad(triad)
            gm_rng = random_generator(model.seed, f'{triad}_bias_instability')
            gm = np.zeros(3)
            if errors.enabled('bias_instability'):
                gm = gm_rng.standard_normal(3) * errors.bias_instability
            states[triad] = TriadState(
                white_rng=random_generator(model.seed, f'{triad}_white_noise'),
                gm_rng=gm_rng, gm=gm, remainder=np.zeros(3),
            )
        return cls(gyro=states['gyro'], accel=states['accel'])


@jit
def _apply_triad(
    true: Array, E: Array, use_matrix: bool, bias_dt: Array, white_std: Array,
    z_white: Array, use_white: bool, phi: Array, gm_q: Array, gm: Array, z_gm: Array,
    use_gm: bool, dt: float, lsb: Array, remainder: Array, use_quant: bool, out: Array,
) -> None:
    """Measured increments of one triad into ``out``; updates ``gm`` and ``remainder``."""
    for k in range(true.shape[0]):
        x0 = true[k, 0]
        x1 = true[k, 1]
        x2 = true[k, 2]
        y0 = x0 + bias_dt[0]
        y1 = x1 + bias_dt[1]
        y2 = x2 + bias_dt[2]
        if use_matrix:
            y0 += E[0, 0] * x0 + E[0, 1] * x1 + E[0, 2] * x2
            y1 += E[1, 0] * x0 + E[1, 1] * x1 + E[1, 2] * x2
            y2 += E[2, 0] * x0 + E[2, 1] * x1 + E[2, 2] * x2
        if use_white:
            y0 += white_std[0] * z_white[k, 0]
            y1 += white_std[1] * z_white[k, 1]
            y2 += white_std[2] * z_white[k, 2]
        if use_gm:
            for i in range(3):
                gm[i] = phi[i] * gm[i] + gm_q[i] * z_gm[k, i]
            y0 += gm[0] * dt
            y1 += gm[1] * dt
            y2 += gm[2] * dt
        out[k, 0] = y0
        out[k, 1] = y1
        out[k, 2] = y2
        if use_quant:
            for i in range(3):
                if lsb[i] > 0.0:
                    # The counter accumulates everything; the output is its whole LSBs.
                    v = out[k, i] + remainder[i]
                    q = math.floor(v / lsb[i] + 0.5) * lsb[i]
                    remainder[i] = v - q
                    out[k, i] = q


class ImuErrorInjector:
    """
    Stateful error injection: true increments in, measured increments out, chunk by chunk.

    Parameters
    ----------
    model : ImuErrorModel
    rate_hz : float, sample rate (Hz), > 0
    seed : int or None, overrides ``model.seed`` when given

    Notes
    -----
    Consecutive calls of :meth:`apply` continue the random processes, the Gauss-Markov
    biases and the quantisation remainders, so any chunking gives the same bits as one call.
    """

    def __init__(self, model: ImuErrorModel, rate_hz: float, *, seed: int | None = None) -> None:
        if not isinstance(model, ImuErrorModel):
            raise ImuErrorModelError(f'model = {model!r}: expected an ImuErrorModel')
        if seed is not None:
            model = ImuErrorModel(gyro=model.gyro, accel=model.accel, seed=seed)
        if isinstance(rate_hz, bool) or not isinstance(rate_hz, int | float) \
                or not math.isfinite(rate_hz) or rate_hz <= 0.0:
            raise ImuErrorModelError(f'rate_hz = {rate_hz!r}: allowed: a number > 0 [Hz]')
        self.model = model
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.state = ImuErrorState.initial(model)
        self._prepared = {triad: self._prepare(model.triad(triad)) for triad in TRIADS}

    def _prepare(self, errors: TriadErrors) -> dict[str, Any]:
        phi = np.exp(-self.dt / errors.correlation_time)
        return {
            'E': errors.error_matrix(),
            'use_matrix': errors.enabled('scale_factor') or errors.enabled('installation'),
            'bias_dt': errors.bias * self.dt,
            'white_std': errors.white_noise * math.sqrt(self.dt),
            'use_white': errors.enabled('white_noise'),
            'phi': phi,
            # sigma sqrt(1 - phi^2), with 1 - phi^2 = -expm1(-2 dt / tau) to keep its digits.
            'gm_q': errors.bias_instability * np.sqrt(-np.expm1(-2.0 * self.dt
                                                               / errors.correlation_time)),
            'use_gm': errors.enabled('bias_instability'),
            'lsb': errors.quantization,
            'use_quant': errors.enabled('quantization'),
        }

    def _apply(self, triad: Triad, true: ArrayLike) -> Array:
        x = np.ascontiguousarray(true, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ImuErrorModelError(f'{triad} increments: shape {x.shape}, expected (N, 3)')
        p = self._prepared[triad]
        state: TriadState = getattr(self.state, triad)
        n = x.shape[0]
        empty = np.zeros((0, 3))
        z_white = state.white_rng.standard_normal((n, 3)) if p['use_white'] else empty
        z_gm = state.gm_rng.standard_normal((n, 3)) if p['use_gm'] else empty
        out = np.empty_like(x)
        _apply_triad(x, p['E'], p['use_matrix'], p['bias_dt'], p['white_std'], z_white,
                     p['use_white'], p['phi'], p['gm_q'], state.gm, z_gm, p['use_gm'],
                     self.dt, p['lsb'], state.remainder, p['use_quant'], out)
        return out

    def apply(self, dtheta_m: ArrayLike, dv_m: ArrayLike) -> tuple[Array, Array]:
        """
        Measured increments of the next samples.

        Parameters
        ----------
        dtheta_m : (N, 3) array, rad, true angle increments
        dv_m : (N, 3) array, m/s, true velocity increments

        Returns
        -------
        dtheta_m, dv_m : (N, 3) arrays, measured
        """
        gyro = self._apply('gyro', dtheta_m)
        accel = self._apply('accel', dv_m)
        if gyro.shape != accel.shape:
            raise ImuErrorModelError(f'dtheta_m has shape {gyro.shape} but dv_m {accel.shape}')
        self.state.samples += gyro.shape[0]
        return gyro, accel


def increment_noise_std(model: ImuErrorModel, rate_hz: float) -> tuple[Array, Array]:
    """
    Standard deviation of the white noise on one increment, per axis.

    Returns
    -------
    gyro : (3,) array, rad, ``N sqrt(dt)``
    accel : (3,) array, m/s, ``density sqrt(dt)``
    """
    dt = 1.0 / rate_hz
    return model.gyro.white_noise * math.sqrt(dt), model.accel.white_noise * math.sqrt(dt)


def imu_message_covariances(model: ImuErrorModel, rate_hz: float) -> tuple[Array, Array]:
    """
    Noise covariances of the rates of a ROS ``sensor_msgs/Imu`` message (docs/design.md section 6).

    The message carries ``dtheta / dt`` and ``dv / dt``, so the rate covariance is
    ``(std of the increment / dt)^2`` of the white noise, plus the quantisation noise: with
    the remainder carried, one output errs by the difference of two remainders, each
    uniform over one LSB, variance ``LSB^2 / 6``. Biases, scale factors, installation
    errors and the slow Gauss-Markov bias are not noise and are left out.

    Returns
    -------
    angular_velocity_covariance : (3, 3) array, (rad/s)^2, diagonal
    linear_acceleration_covariance : (3, 3) array, (m/s^2)^2, diagonal
    """
    dt = 1.0 / rate_hz
    gyro_std, accel_std = increment_noise_std(model, rate_hz)
    gyro_var = (gyro_std / dt) ** 2 + model.gyro.quantization**2 / 6.0 / dt**2
    accel_var = (accel_std / dt) ** 2 + model.accel.quantization**2 / 6.0 / dt**2
    return np.diag(gyro_var), np.diag(accel_var)


# ---------------------------------------------------------------------------------------------
# Parameters (human units) and their conversion to the SI model.

@dataclass(frozen=True)
class _Term:
    """
    One IMU error parameter: its key and spec in human units, and where it goes in the model.

    Bounds are physical: the model (``(I + K + A)`` with small angles, biases well below the
    rates and forces measured) stops describing a real IMU beyond them, and numbers that
    large (``1e300 deg/h``) are typing errors that would only end in NaN. The limits lie
    beyond consumer-grade MEMS (about 1 deg/s of bias, 1 % of scale factor), so every real
    sensor fits.
    """

    key: str
    attribute: str
    triad: Triad
    factor: float
    size: int
    default: float
    description: str
    unit: str
    bound: float
    signed: bool

    def spec(self) -> ParamSpec:
        """The parameter spec: one value or one per axis (angle), within +-bound."""
        return ParamSpec(self.key, [self.default], self.description, self.unit,
                         minimum=-self.bound if self.signed else 0.0, maximum=self.bound,
                         length=(1, self.size))


_AXES = 'one value for every axis or one per axis x, y, z'
_ANGLES = 'one value for all six or k12, k13, k21, k23, k31, k32'

_PARAM_TERMS = (
    _Term('gyro_bias_deg_per_h', 'bias', 'gyro', DEG_PER_H, 3, 0.001,
          f'gyro constant bias in deg/h ({_AXES})', 'deg/h', 3600.0, True),
    _Term('gyro_arw_deg_per_sqrt_h', 'white_noise', 'gyro', DEG_PER_SQRT_H, 3, 0.0003,
          f'gyro angle random walk in deg/sqrt(h), white rate noise ({_AXES}; 0: off)',
          'deg/sqrt(h)', 10.0, False),
    _Term('gyro_scale_factor_ppm', 'scale_factor', 'gyro', PPM, 3, 5.0,
          f'gyro scale factor error in ppm ({_AXES})', 'ppm', 10000.0, True),
    _Term('gyro_installation_arcsec', 'installation', 'gyro', ARCSEC, 6, 5.0,
          f'gyro installation (non-orthogonality) angles in arcsec ({_ANGLES})', 'arcsec',
          3600.0, True),
    _Term('gyro_bias_instability_deg_per_h', 'bias_instability', 'gyro', DEG_PER_H, 3, 0.0,
          f'gyro Gauss-Markov bias instability, stationary std in deg/h ({_AXES}; 0: off)',
          'deg/h', 3600.0, False),
    _Term('gyro_correlation_time_s', 'correlation_time', 'gyro', 1.0, 3, 3600.0,
          f'gyro Gauss-Markov correlation time in seconds, > 0 ({_AXES})', 's', 1e9, False),
    _Term('gyro_quantization_arcsec', 'quantization', 'gyro', ARCSEC, 3, 0.0,
          f'gyro angle increment LSB in arcsec ({_AXES}; 0: not quantised)', 'arcsec',
          3600.0, False),
    _Term('accel_bias_ug', 'bias', 'accel', MICRO_G, 3, 10.0,
          f'accelerometer constant bias in micro-g ({_AXES})', 'ug', 1e5, True),
    _Term('accel_white_noise_ug_per_sqrt_hz', 'white_noise', 'accel', MICRO_G_PER_SQRT_HZ, 3,
          1.0, f'accelerometer white noise density in micro-g/sqrt(Hz) ({_AXES}; 0: off)',
          'ug/sqrt(Hz)', 1e4, False),
    _Term('accel_scale_factor_ppm', 'scale_factor', 'accel', PPM, 3, 10.0,
          f'accelerometer scale factor error in ppm ({_AXES})', 'ppm', 10000.0, True),
    _Term('accel_installation_arcsec', 'installation', 'accel', ARCSEC, 6, 10.0,
          f'accelerometer installation (non-orthogonality) angles in arcsec ({_ANGLES})',
          'arcsec', 3600.0, True),
    _Term('accel_bias_instability_ug', 'bias_instability', 'accel', MICRO_G, 3, 0.0,
          f'accelerometer Gauss-Markov bias instability, stationary std in micro-g '
          f'({_AXES}; 0: off)', 'ug', 1e5, False),
    _Term('accel_correlation_time_s', 'correlation_time', 'accel', 1.0, 3, 3600.0,
          f'accelerometer Gauss-Markov correlation time in seconds, > 0 ({_AXES})', 's', 1e9,
          False),
    _Term('accel_quantization_m_per_s', 'quantization', 'accel', 1.0, 3, 0.0,
          f'accelerometer velocity increment LSB in m/s ({_AXES}; 0: not quantised)', 'm/s',
          1.0, False),
)

SEED_MAX = 2**63 - 1
"""Largest seed: a ROS integer parameter is a signed 64-bit number."""

IMU_ERROR_PARAMS: tuple[ParamSpec, ...] = tuple(term.spec() for term in _PARAM_TERMS) + (
    ParamSpec('seed', 1, 'seed of every random error process (same seed, same bits)', '',
              minimum=0, maximum=SEED_MAX),
)
"""IMU error parameters in human units; defaults are the paper's Table 4."""


def deterministic_error_values(model: ImuErrorModel) -> list[tuple[str, str, list[float]]]:
    """
    The bias, scale factor and installation angles of both triads in their parameter units.

    What a run's errors were, drawn or not, for its report: ``(name, unit, values)`` per
    term in :data:`DRAWN_TERMS` order, e.g. ``('gyro_bias', 'deg_per_h', [x, y, z])`` or
    ``('accel_installation', 'arcsec', [k12, k13, k21, k23, k31, k32])``; ``name + '_' +
    unit`` is the term's key in :data:`IMU_ERROR_PARAMS`.
    """
    by_key = {(t.triad, t.attribute): t for t in _PARAM_TERMS}
    result = []
    for triad, term, _ in DRAWN_TERMS:
        spec = by_key[(triad, term)]
        name = f'{triad}_{term}'
        values = (getattr(model.triad(triad), term) / spec.factor).tolist()
        result.append((name, spec.key[len(name) + 1:], values))
    return result


def _expand(values: Sequence[float], size: int, key: str, prefix: str) -> list[float]:
    if size == 3:
        return per_axis(values, name=f'{prefix}{key}')
    items = [float(v) for v in values]
    if len(items) == 1:
        return items * size
    if len(items) == size:
        return items
    raise ParamError(f'{prefix}{key} = {list(values)!r}: allowed: 1 value or {size}')


def error_model_from_params(
    values: Mapping[str, Any], *, section: str = '', allow_unknown: bool = True
) -> ImuErrorModel:
    """
    Build an :class:`ImuErrorModel` from parameters named as in :data:`IMU_ERROR_PARAMS`.

    Missing keys take their defaults (Table 4). Values are converted to SI once, here.

    Parameters
    ----------
    values : mapping from parameter name to value (human units)
    section : str, prefix for error messages (e.g. the node name)
    allow_unknown : bool, default True: ignore names not in :data:`IMU_ERROR_PARAMS` (the
        mapping is usually a whole node's parameters, checked against all its specs by
        the caller); False rejects them

    Raises
    ------
    ParamError
        Naming the key, its value and what is allowed.
    """
    p: dict[str, ParamValue] = validate_subset(IMU_ERROR_PARAMS, values, section=section,
                                               allow_unknown=allow_unknown)
    prefix = f'{section}.' if section else ''
    kwargs: dict[Triad, dict[str, ArrayLike]] = {'gyro': {}, 'accel': {}}
    for term in _PARAM_TERMS:
        raw = p[term.key]
        assert isinstance(raw, list)
        numbers = _expand([float(v) for v in raw], term.size, term.key, prefix)
        if term.attribute == 'correlation_time' and min(numbers) <= 0.0:
            raise ParamError(f'{prefix}{term.key} = {raw!r}: allowed: numbers > 0 [s]')
        kwargs[term.triad][term.attribute] = np.array(numbers) * term.factor
    seed = p['seed']
    assert isinstance(seed, int)
    return ImuErrorModel(gyro=TriadErrors(**kwargs['gyro']),
                         accel=TriadErrors(**kwargs['accel']),
                         seed=seed)
