"""
``rins allan``: overlapping Allan deviation of a gyro and accelerometer record, and its fits.

The record is a bag's ``/imu/data_raw`` or a static run simulated on the spot
(``--simulate-static``: the IMU at rest on a resting turntable, with the configured
errors). Per axis it computes the overlapping Allan deviation (:mod:`allantools`) with the
equivalent degrees of freedom of every point (Greenhall's EDF, for the noise type the local
slope shows), reads white noise, bias instability and random walk off the curve
(:func:`rins_core.allan.fit_noise_terms`) and writes:

- ``allan.png``: the log-log curves with 1-sigma bands, the fitted lines and markers where
  each is read;
- ``imu.yaml``: the Kalibr IMU noise model (one value per triad: the largest axis);
- ``allan.json`` (and ``--summary-json FILE``): every fitted figure per axis in human units;
- ``allan.csv``: the curves.

A bag's record is first differenced against its truth when the truth is in the bag
(``/truth/odometry`` and ``/turntable/joint_states`` of every sample): the true increments
are those of the configured scenario (``--config``, the imu_sim_node section) on the
recorded gimbal angles, from the same truth generator the simulator uses, after checking
that the bag's ``/truth/odometry`` is that scenario. What is left is every IMU error, the
scale factor and installation errors times the motion included. Without a truth the raw
record is analysed, which is right only for a record at rest. The command says which.

Examples::

    rins allan --simulate-static --hours 3 --seed 1 --out out/allan
    rins allan --bag out/sim/bag --out out/allan_bag --summary-json allan.json
"""

import argparse
from dataclasses import dataclass
import json
import math
from pathlib import Path
import sys
import time
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rins_bringup.bag import bag_topics, read_bag
from rins_bringup.cli_support import UsageError, output_file, output_folder
from rins_bringup.plots import new_figure, save_figure
from rins_bringup.run_config import RunOptions, effective_parameters
from rins_core.allan import (
    FLICKER_FLOOR,
    GAUSS_MARKOV_PEAK,
    RANDOM_WALK_TAU,
    WHITE_NOISE_TAU,
    AllanCurve,
    AllanError,
    LineFit,
    NoiseTerms,
    averaging_factors,
    fit_noise_terms,
    local_slopes,
    noise_exponents,
    static_error_record,
)
from rins_core.config import (
    imu_errors_from_params,
    mounting_from_params,
    sample_period_ns,
    seconds_from_ns,
)
from rins_core.imu_model import TRIADS, ImuErrorModel, Triad
from rins_core.imu_truth import TruthGenerator
from rins_core.rep103 import odometry_arrays
from rins_core.trajectory import Scenario, scenario_from_params
from rins_core.units import DEG_PER_H, DEG_PER_SQRT_H, HOUR, MICRO_G
from rins_ros.ros_conversions import imu_vectors, joint_state_values
from rins_ros.topics import IMU_RAW, JOINT_STATES, TRUTH_ODOMETRY

PROG = 'rins allan'
Array = NDArray[np.float64]
AXES = ('x', 'y', 'z')
IMU_TOPIC = IMU_RAW.resolve()
JOINT_TOPIC = JOINT_STATES.resolve()
TRUTH_TOPIC = TRUTH_ODOMETRY.resolve()

TRUTH_CHECK_RAD = 1e-9
"""Largest difference (quaternion components, rad/s of rate) between the bag's truth and the
configured scenario's: the bag stores doubles of the same formulas, so anything above
round-off means another scenario."""

# Per triad and term: the report key (its unit in the name) and the SI value of one such unit.
_UNITS: dict[Triad, dict[str, tuple[str, float]]] = {
    'gyro': {'white_noise': ('gyro_arw_deg_per_sqrt_h', DEG_PER_SQRT_H),
             'bias_instability': ('gyro_bias_instability_deg_per_h', DEG_PER_H),
             'random_walk': ('gyro_rate_random_walk_deg_per_h_per_sqrt_h',
                             DEG_PER_H / math.sqrt(HOUR))},
    'accel': {'white_noise': ('accel_white_noise_ug_per_sqrt_hz', MICRO_G),
              'bias_instability': ('accel_bias_instability_ug', MICRO_G),
              'random_walk': ('accel_random_walk_ug_per_sqrt_s', MICRO_G)},
}
_PLOT_UNIT: dict[Triad, tuple[str, float]] = {'gyro': ('deg/h', DEG_PER_H),
                                              'accel': ('micro-g', MICRO_G)}
OUTPUTS = ('allan.png', 'imu.yaml', 'allan.json', 'allan.csv')
"""What ``rins allan`` writes into ``--out``."""

_GAUSS_MARKOV_KEYS: dict[Triad, tuple[str, float]] = {
    'gyro': ('gyro_gauss_markov_sigma_deg_per_h', DEG_PER_H),
    'accel': ('accel_gauss_markov_sigma_ug', MICRO_G)}
TERMS = ('white_noise', 'bias_instability', 'random_walk')


@dataclass(frozen=True)
class Record:
    """
    Rate and specific-force samples to analyse, and where they came from.

    Attributes
    ----------
    gyro : (N, 3) array, rad/s
    accel : (N, 3) array, m/s^2
    rate_hz : float
    source : str, 'simulate_static' or the bag path
    differenced : bool, True when the truth was subtracted
    note : str, one line on what was analysed
    """

    gyro: Array
    accel: Array
    rate_hz: float
    source: str
    differenced: bool
    note: str


@dataclass(frozen=True)
class AxisResult:
    """Allan curve and fitted terms of one axis."""

    curve: AllanCurve
    terms: NoiseTerms


def allan_curve(samples: Array, rate_hz: float) -> AllanCurve:
    """
    Overlapping Allan deviation of one axis' samples, with the EDF of every point.

    allantools computes the deviation (``data_type='freq'``: the samples are rates); the
    EDF is Greenhall's for overlapping Allan variance, with the noise type read from the
    local slope (a first pass with the white-noise EDF gives the slope weights).
    """
    # Imported here: allantools brings scipy.stats (over a second), which every other
    # rins command would pay at start-up through the command table.
    import allantools  # type: ignore[import-untyped]

    n = samples.shape[0]
    if not np.ptp(samples) > 0.0:
        raise AllanError('the record does not vary (the same value in every sample): '
                         'nothing to analyse')
    m = averaging_factors(n)
    tau, adev, _, _ = allantools.oadev(np.asarray(samples, dtype=np.float64), rate=rate_hz,
                                       data_type='freq', taus=m / rate_hz)
    tau = np.asarray(tau, dtype=np.float64)
    adev = np.asarray(adev, dtype=np.float64)
    keep = adev > 0.0
    if np.count_nonzero(keep) < 2:
        raise AllanError('the record does not vary (Allan deviation 0 at every tau): nothing '
                         'to analyse')
    tau, adev = tau[keep], adev[keep]
    factors = np.round(tau * rate_hz).astype(np.int64)

    def edf(alphas: NDArray[np.int64]) -> Array:
        return np.array([float(allantools.edf_greenhall(alpha=int(a), d=2, m=int(k), N=n + 1,
                                                        overlapping=True))
                         for a, k in zip(alphas, factors, strict=True)])

    first = AllanCurve(tau=tau, adev=adev, edf=edf(np.zeros(tau.shape[0], dtype=np.int64)))
    return AllanCurve(tau=tau, adev=adev, edf=edf(noise_exponents(local_slopes(first))))


def analyse(record: Record, *, progress: bool = True) -> dict[Triad, list[AxisResult]]:
    """Allan curve and noise terms of every axis of both triads."""
    results: dict[Triad, list[AxisResult]] = {}
    for triad in TRIADS:
        data = record.gyro if triad == 'gyro' else record.accel
        results[triad] = []
        for axis in range(3):
            start = time.perf_counter()
            curve = allan_curve(data[:, axis], record.rate_hz)
            results[triad].append(AxisResult(curve=curve, terms=fit_noise_terms(curve)))
            if progress:
                print(f'{PROG}: {triad} {AXES[axis]}: {curve.tau.shape[0]} taus, '
                      f'{time.perf_counter() - start:.1f} s', file=sys.stderr)
    return results


# ---------------------------------------------------------------------------------------------
# Records: simulated static run, or a bag.

def _imu_params(config: str | None, *, errors: str | None, seed: int | None
                ) -> tuple[dict[str, Any], float]:
    params = effective_parameters(config, RunOptions(errors=errors, seed=seed))
    rate_hz = float(params['turntable_node']['rate_hz'])
    sample_period_ns(rate_hz, name='turntable_node.rate_hz')
    return params['imu_sim_node'], rate_hz


def simulate_static(config: str | None, *, hours: float, seed: int | None,
                    errors: str | None) -> tuple[Record, ImuErrorModel]:
    """A static record with the configured errors (and the model, for the report)."""
    imu, rate_hz = _imu_params(config, errors=errors, seed=seed)
    model = imu_errors_from_params(imu)
    _, C_m_p = mounting_from_params(imu)
    n = int(math.floor(hours * HOUR * rate_hz + 1e-9))
    gyro, accel = static_error_record(model, scenario=scenario_from_params(imu),
                                      C_m_p=C_m_p, rate_hz=rate_hz, n_samples=n)
    note = (f'simulated static record: {hours:g} h at {rate_hz:g} Hz, seed {model.seed}, '
            'IMU at rest on a resting turntable; differenced against its truth')
    return Record(gyro=gyro, accel=accel, rate_hz=rate_hz, source='simulate_static',
                  differenced=True, note=note), model


def _regular(stamps: NDArray[np.int64], what: str) -> int:
    """The period (ns) of evenly stamped messages, or a UsageError naming the gap."""
    steps = np.diff(stamps)
    if steps.shape[0] == 0:
        raise UsageError(f'{what}: fewer than two messages')
    period = int(np.min(steps))
    bad = np.flatnonzero(steps != period)
    if period <= 0 or bad.shape[0]:
        at = int(bad[0]) if bad.shape[0] else 0
        raise UsageError(f'{what}: not evenly stamped (step {int(steps[at])} ns at '
                         f'{int(stamps[at])} ns, period {period} ns): an Allan deviation '
                         'needs a record without gaps')
    return period


def _truth_scenario_check(scenario: Scenario, stamps: NDArray[np.int64], q: Array,
                          w: Array) -> float:
    """Largest difference between the bag's truth odometry and the scenario's."""
    t = seconds_from_ns(stamps)
    lat, lon, h = scenario.position(t)
    origin = tuple(float(x) for x in scenario.position(0.0))
    _, q_true, _, w_true = odometry_arrays(
        np.asarray(lat), np.asarray(lon), np.asarray(h), scenario.C_b_n(t),
        scenario.velocity_n(t), scenario.w_nb_b(t), origin=(origin[0], origin[1], origin[2]))
    # q and -q are the same attitude.
    dq = np.minimum(np.max(np.abs(q - q_true), axis=1), np.max(np.abs(q + q_true), axis=1))
    return float(max(np.max(dq), np.max(np.abs(w - w_true))))


def bag_record(path: Path, config: str | None) -> Record:
    """
    The IMU record of a bag, differenced against its truth when the bag has one.

    Raises
    ------
    UsageError
        For a bag without ``/imu/data_raw``, an unevenly stamped record, joint states that
        do not cover every sample, or a truth that is not the configured scenario.
    """
    try:
        topics = bag_topics(path)
    except Exception as exc:  # rosbags raises several types for an unreadable bag
        raise UsageError(f'--bag {str(path)!r}: not a readable rosbag2 bag: {exc}') from exc
    if topics.get(IMU_TOPIC, ('', 0))[1] < 2:
        raise UsageError(f'--bag {str(path)!r}: no {IMU_TOPIC} record (found: '
                         + (', '.join(sorted(topics)) or 'none') + ')')
    has_truth = TRUTH_TOPIC in topics and topics.get(JOINT_TOPIC, ('', 0))[1] >= 2
    wanted = [IMU_TOPIC] + ([JOINT_TOPIC, TRUTH_TOPIC] if has_truth else [])
    imu_stamp: list[int] = []
    w_list: list[list[float]] = []
    a_list: list[list[float]] = []
    joints: dict[int, tuple[float, float]] = {}
    truth_stamp: list[int] = []
    truth_q: list[list[float]] = []
    truth_w: list[list[float]] = []
    total = sum(topics[t][1] for t in wanted)
    start = time.monotonic()
    for count, (topic, _, _, msg) in enumerate(read_bag(path, wanted), 1):
        if topic == IMU_TOPIC:
            stamp, w, a = imu_vectors(msg)
            imu_stamp.append(stamp)
            w_list.append(w)
            a_list.append(a)
        elif topic == JOINT_TOPIC:
            stamp, alpha, beta, _, _ = joint_state_values(msg)
            joints[stamp] = (alpha, beta)
        else:
            o, r = msg.pose.pose.orientation, msg.twist.twist.angular
            truth_stamp.append(int(msg.header.stamp.sec) * 1_000_000_000
                               + int(msg.header.stamp.nanosec))
            truth_q.append([o.x, o.y, o.z, o.w])
            truth_w.append([r.x, r.y, r.z])
        if count % 200_000 == 0:
            print(f'{PROG}: read {count} of {total} messages '
                  f'({time.monotonic() - start:.0f} s)', file=sys.stderr)
    stamps = np.asarray(imu_stamp, dtype=np.int64)
    order = np.argsort(stamps, kind='stable')
    stamps = stamps[order]
    gyro = np.asarray(w_list, dtype=np.float64)[order]
    accel = np.asarray(a_list, dtype=np.float64)[order]
    period = _regular(stamps, f'--bag {str(path)!r}: {IMU_TOPIC}')
    rate_hz = 1e9 / period
    if not has_truth:
        return Record(gyro=gyro, accel=accel, rate_hz=rate_hz, source=str(path),
                      differenced=False,
                      note=f'bag {path}: no truth in the bag ({TRUTH_TOPIC} and '
                      f'{JOINT_TOPIC} of every sample): the raw record is analysed, right '
                      'for a record at rest only')
    ticks = np.concatenate([[stamps[0] - period], stamps])
    missing = [int(s) for s in ticks if int(s) not in joints]
    if missing:
        raise UsageError(f'--bag {str(path)!r}: {len(missing)} IMU sample ends without a '
                         f'{JOINT_TOPIC} message (first at {missing[0]} ns): the truth needs '
                         'the gimbal angles of every sample (record the joint states at the '
                         'IMU rate)')
    imu, _ = _imu_params(config, errors=None, seed=None)
    scenario = scenario_from_params(imu, section='imu_sim_node')
    _, C_m_p = mounting_from_params(imu)
    mismatch = _truth_scenario_check(scenario, np.asarray(truth_stamp, dtype=np.int64),
                                     np.asarray(truth_q), np.asarray(truth_w))
    if mismatch > TRUTH_CHECK_RAD:
        raise UsageError(f'--bag {str(path)!r}: its {TRUTH_TOPIC} differs from the configured '
                         f'scenario by {mismatch:.3g} (allowed {TRUTH_CHECK_RAD:g}): give the '
                         '--config the bag was recorded with')
    if stamps[0] % period != 0:
        raise UsageError(f'--bag {str(path)!r}: {IMU_TOPIC} stamps are not on the sample grid '
                         f'(first {int(stamps[0])} ns, period {period} ns)')
    angles = np.array([joints[int(s)] for s in ticks])
    truth = TruthGenerator(scenario, None, C_m_p, rate_hz)
    true = truth.increments_at_ticks(int(stamps[0] // period) - 1, angles[:, 0], angles[:, 1])
    note = (f'bag {path}: {stamps.shape[0]} samples at {rate_hz:g} Hz, differenced against its '
            f'truth (the configured scenario, checked against {TRUTH_TOPIC} to '
            f'{mismatch:.1e}, on the recorded gimbal angles)')
    return Record(gyro=gyro - true.dtheta_m * rate_hz, accel=accel - true.dv_m * rate_hz,
                  rate_hz=rate_hz, source=str(path), differenced=True, note=note)


# ---------------------------------------------------------------------------------------------
# Outputs.

def _term_value(triad: Triad, term: str, fit: LineFit) -> float:
    return fit.value / _UNITS[triad][term][1]


def summary(record: Record, results: dict[Triad, list[AxisResult]],
            model: ImuErrorModel | None = None) -> dict[str, Any]:
    """
    The figures of the analysis in human units, per axis x, y, z.

    For each term: the value, whether it is an upper bound (no stretch of its slope), the
    tau range it was fitted on and the relative standard deviation of the curve where it
    was read (``1 / sqrt(2 EDF)``). With ``model`` (a simulated record), the configured
    white noise and Gauss-Markov bias instability too.
    """
    out: dict[str, Any] = {
        'source': record.source, 'differenced_against_truth': record.differenced,
        'note': record.note, 'rate_hz': record.rate_hz,
        'samples': int(record.gyro.shape[0]),
        'hours': record.gyro.shape[0] / record.rate_hz / HOUR,
        'white_noise_read_at_tau_s': WHITE_NOISE_TAU, 'random_walk_read_at_tau_s': RANDOM_WALK_TAU,
    }
    for triad in TRIADS:
        for term in TERMS:
            key = _UNITS[triad][term][0]
            fits = [getattr(r.terms, term) for r in results[triad]]
            out[key] = [_term_value(triad, term, f) for f in fits]
            out[f'{key}_is_upper_bound'] = [f.bound for f in fits]
            out[f'{key}_tau_range_s'] = [list(f.tau_range) for f in fits]
            out[f'{key}_relative_sigma'] = [f.relative_sigma for f in fits]
    if model is not None:
        out['seed'] = model.seed
        configured: dict[str, list[float]] = {}
        for triad in TRIADS:
            errors = model.triad(triad)
            configured[_UNITS[triad]['white_noise'][0]] = (
                errors.white_noise / _UNITS[triad]['white_noise'][1]).tolist()
            key, scale = _GAUSS_MARKOV_KEYS[triad]
            configured[key] = (errors.bias_instability / scale).tolist()
            configured[f'{triad}_gauss_markov_correlation_time_s'] = \
                errors.correlation_time.tolist()
        out['configured'] = configured
        # What the floor reading gives for a Gauss-Markov bias, per unit sigma.
        out['gauss_markov_allan_reading_factor'] = GAUSS_MARKOV_PEAK / FLICKER_FLOOR
    return out


def kalibr_yaml(record: Record, results: dict[Triad, list[AxisResult]], *,
                topic: str = IMU_TOPIC) -> str:
    """
    Kalibr's ``imu.yaml``: noise densities and random walks in Kalibr's units.

    Kalibr takes one value per triad; each is the largest of the three axes (the
    conservative choice), the axes in the comment. ``*_random_walk`` is the +1/2 line
    (``K``); when the record shows no random walk, the upper bound is written and said.
    """
    def line(key: str, values: list[LineFit], unit: str) -> str:
        numbers = [f.value for f in values]
        bound = any(f.bound for f in values)
        axes = ', '.join(f'{v:.4e}' for v in numbers)
        note = ' (upper bound: no +1/2 slope in the record)' if bound else ''
        return f'{key}: {max(numbers):.6e}  # [{unit}] axes x, y, z: {axes}{note}'

    hours = record.gyro.shape[0] / record.rate_hz / HOUR
    lines = [
        f'# Kalibr IMU noise model from {PROG}: {hours:g} h at {record.rate_hz:g} Hz',
        f'# {record.note}',
        '# Each value is the largest of the three axes (Kalibr takes one per triad).',
        f'rostopic: {topic}',
        f'update_rate: {record.rate_hz:.1f}  # [Hz]',
        line('accelerometer_noise_density',
             [r.terms.white_noise for r in results['accel']], 'm/s^2/sqrt(Hz)'),
        line('accelerometer_random_walk',
             [r.terms.random_walk for r in results['accel']], 'm/s^3/sqrt(Hz)'),
        line('gyroscope_noise_density',
             [r.terms.white_noise for r in results['gyro']], 'rad/s/sqrt(Hz)'),
        line('gyroscope_random_walk',
             [r.terms.random_walk for r in results['gyro']], 'rad/s^2/sqrt(Hz)'),
    ]
    return '\n'.join(lines) + '\n'


def curves_csv(results: dict[Triad, list[AxisResult]]) -> str:
    """One row per (triad, axis, tau): Allan deviation (SI) and its EDF."""
    rows = ['triad,axis,tau_s,adev_si,edf']
    for triad in TRIADS:
        for axis, r in enumerate(results[triad]):
            rows += [f'{triad},{AXES[axis]},{t:.6g},{a:.8e},{e:.6g}'
                     for t, a, e in zip(r.curve.tau, r.curve.adev, r.curve.edf, strict=True)]
    return '\n'.join(rows) + '\n'


def plot(results: dict[Triad, list[AxisResult]], path: Path, *, title: str) -> None:
    """Log-log Allan deviation per triad: curves, 1-sigma bands, fitted lines, markers."""
    colors = ('tab:red', 'tab:green', 'tab:blue')
    fig = new_figure((14, 6), layout='tight')
    axes = fig.subplots(1, 2)
    for ax, triad in zip(axes, TRIADS, strict=True):
        unit, scale = _PLOT_UNIT[triad]
        # The curves set the view; a line read far below them (a small random walk at
        # tau = 3 s) is left off rather than squashing the curves into the top decade.
        low = min(float(np.min(r.curve.adev)) for r in results[triad]) / scale
        high = max(float(np.max(r.curve.adev)) for r in results[triad]) / scale
        for axis, (r, color) in enumerate(zip(results[triad], colors, strict=True)):
            c = r.curve
            y = c.adev / scale
            ax.loglog(c.tau, y, color=color, lw=1.4, label=f'{AXES[axis]}')
            ax.fill_between(c.tau, y * (1 - c.relative_sigma), y * (1 + c.relative_sigma),
                            color=color, alpha=0.15, lw=0)
            lines = r.terms.adev_lines(c.tau)
            for term, style, marker, read in (
                    ('white_noise', '--', 'o', WHITE_NOISE_TAU),
                    ('bias_instability', ':', 's', None),
                    ('random_walk', '-.', '^', RANDOM_WALK_TAU)):
                fit: LineFit = getattr(r.terms, term)
                ax.loglog(c.tau, lines[term] / scale, style, color=color, lw=0.8,
                          alpha=0.45 if fit.bound else 0.9)
                x = read if read is not None else math.sqrt(fit.tau_range[0]
                                                            * fit.tau_range[1])
                value = r.terms.adev_lines(np.array([x]))[term][0] / scale
                ax.loglog([x], [value], marker, color=color, ms=7,
                          mfc='none' if fit.bound else color)
        ax.set_ylim(low / 10.0, high * 2.0)
        ax.set_title(f'{triad}: overlapping Allan deviation')
        ax.set_xlabel('tau [s]')
        ax.set_ylabel(f'Allan deviation [{unit}]')
        ax.grid(True, which='both', alpha=0.3)
        ax.legend(title='axis (lines: -1/2 --, floor :, +1/2 -.; open marker: bound)',
                  fontsize=8, title_fontsize=8, loc='best')
    save_figure(fig, path, title=title)


def format_table(record: Record, results: dict[Triad, list[AxisResult]]) -> str:
    """Human table: every term per axis, '<=' marking upper bounds."""
    lines = [record.note, '']
    for triad in TRIADS:
        for term in TERMS:
            key = _UNITS[triad][term][0]
            cells = []
            for r in results[triad]:
                fit: LineFit = getattr(r.terms, term)
                cells.append(f'{"<=" if fit.bound else "  "}{_term_value(triad, term, fit):11.4g}')
            lines.append(f'{key:46s} ' + ' '.join(cells))
    return '\n'.join(lines)


# ---------------------------------------------------------------------------------------------
# Command.

def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``rins allan``."""
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument('--bag', metavar='IN', help=f'bag with {IMU_TOPIC} (differenced '
                        f'against its truth when it has {TRUTH_TOPIC} and {JOINT_TOPIC})')
    source.add_argument('--simulate-static', action='store_true',
                        help='simulate a static record (IMU at rest on a resting turntable, '
                        'with the configured errors) and analyse it')
    parser.add_argument('--out', metavar='DIR',
                        help='output folder: allan.png, imu.yaml, allan.json, allan.csv '
                        '(default: a new out/allan-<date>-<time>)')
    parser.add_argument('--config', metavar='FILE',
                        help='params file: imu_sim_node errors, scenario and mounting (and '
                        'turntable_node.rate_hz) of the simulated record or of the bag truth')
    parser.add_argument('--hours', type=float, default=3.0,
                        help='length of the simulated record in hours (default 3)')
    parser.add_argument('--seed', type=int, help='seed of the simulated errors')
    parser.add_argument('--errors', help='IMU errors of the simulated record: none, all, or '
                        'a comma list (as rins simulate; default all)')
    parser.add_argument('--summary-json', metavar='FILE',
                        help='also write the fitted figures as JSON to FILE')


def _check(args: argparse.Namespace) -> Path:
    """The output folder, after every option is checked."""
    out = output_folder(args.out, 'allan', reserved=list(OUTPUTS))
    if args.summary_json:
        output_file(args.summary_json, option='--summary-json', suffixes=('.json',))
    if args.bag is not None:
        for name in ('seed', 'errors'):
            if getattr(args, name) is not None:
                raise UsageError(f'--{name} applies to --simulate-static only')
        if not Path(args.bag).exists():
            raise UsageError(f'--bag {args.bag!r}: not found')
    elif not (math.isfinite(args.hours) and args.hours > 0):
        raise UsageError(f'--hours {args.hours!r}: allowed: > 0')
    if args.seed is not None and args.seed < 0:
        raise UsageError(f'--seed {args.seed!r}: allowed: an integer >= 0')
    return out


def run(args: argparse.Namespace) -> int:
    """
    Make or read the record, analyse it, write the outputs; exit status 0.

    Bad input raises :class:`~rins_bringup.cli_support.UsageError` or a
    :class:`~rins_core.params.ConfigError` (reported by ``rins``) before anything is written.
    """
    out = _check(args)
    model: ImuErrorModel | None = None
    if args.simulate_static:
        print(f'{PROG}: simulating a static record of {args.hours:g} h', file=sys.stderr)
        record, model = simulate_static(args.config, hours=args.hours, seed=args.seed,
                                        errors=args.errors)
    else:
        record = bag_record(Path(args.bag), args.config)
    if record.gyro.shape[0] < 16:
        raise UsageError(f'the record has {record.gyro.shape[0]} samples; allowed: >= 16')
    print(f'{PROG}: {record.note}', file=sys.stderr)
    results = analyse(record)
    out.mkdir(parents=True, exist_ok=True)
    data = summary(record, results, model)
    text = json.dumps(data, indent=2) + '\n'
    (out / 'allan.json').write_text(text)
    if args.summary_json:
        Path(args.summary_json).write_text(text)
    (out / 'imu.yaml').write_text(kalibr_yaml(record, results))
    (out / 'allan.csv').write_text(curves_csv(results))
    hours = record.gyro.shape[0] / record.rate_hz / HOUR
    plot(results, out / 'allan.png', title=f'{PROG}: {hours:g} h at {record.rate_hz:g} Hz'
         + (', differenced against truth' if record.differenced else ', raw record'))
    print(format_table(record, results))
    print(f'\nwritten: {out}/' + ', '.join(OUTPUTS)
          + (f', {args.summary_json}' if args.summary_json else ''))
    return 0
