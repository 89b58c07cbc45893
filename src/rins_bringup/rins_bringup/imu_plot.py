"""
``rins imu-plot``: the simulated IMU's gyro and accelerometer outputs over a few minutes.

Draws the three gyro rates (deg/s) and the three specific forces (m/s^2) in the
installation frame ``m``, as ``/imu/data_raw`` carries them (interval means
``dtheta / dt``, ``dv / dt``), for a rotation scheme, a mounting and an IMU error selection,
with the scheme's step boundaries marked. The samples come from the core, exactly as the
batch run and the IMU node produce them: :class:`~rins_core.imu_truth.TruthGenerator`
then :class:`~rins_core.imu_model.ImuErrorInjector`, from sample 1 (so a later ``--start``
shows the same error stream as a run).

Examples::

    rins imu-plot --out imu.png
    rins imu-plot --scheme zha8 --mount traditional --errors none --duration 600 --out a.png
    rins imu-plot --still --errors bias --out still.png
"""

import argparse
import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rins_bringup.cli_support import UsageError, output_file
from rins_bringup.plots import plot_imu_outputs
from rins_core.config import IMU_SIM_PARAMS, imu_errors_from_params
from rins_core.imu_model import ImuErrorInjector
from rins_core.imu_truth import TruthGenerator
from rins_core.params import defaults
from rins_core.schedule import BUILTIN_SCHEMES, check_sample_rate
from rins_core.trajectory import Scenario, Sway, default_scenario
from rins_core.turntable import MOUNTINGS, Turntable
from rins_ros.scheme_files import load_scheme

PROG = 'rins imu-plot'
Array = NDArray[np.float64]
CHUNK = 100_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``rins imu-plot`` options to ``parser``."""
    parser.add_argument(
        '--scheme', default='zha16', metavar='NAME|FILE',
        help='built-in scheme (' + ', '.join(sorted(BUILTIN_SCHEMES)) + ') or a scheme YAML '
             'file (default: zha16)')
    parser.add_argument('--mount', default='body_diagonal', choices=tuple(MOUNTINGS),
                        help='IMU mounting on the inner gimbal (default: body_diagonal)')
    parser.add_argument('--errors', default='all',
                        help="IMU errors on: none, all, or a comma list such as "
                             "'bias,scale_factor' (as the errors parameter; default: all, "
                             'at the default magnitudes of `rins config`)')
    parser.add_argument('--seed', type=int, default=1, help='seed of the random errors')
    parser.add_argument('--start', type=float, default=0.0, metavar='S',
                        help='first second shown (default: 0)')
    parser.add_argument('--duration', type=float, default=300.0, metavar='S',
                        help='seconds shown (default: 300)')
    parser.add_argument('--rate', type=float, default=100.0, metavar='HZ',
                        help='IMU sample rate (default: 100)')
    parser.add_argument('--still', action='store_true',
                        help='vehicle moored and level, without sway (the default scenario '
                             'sways like the ship of the paper)')
    parser.add_argument('--out', required=True, metavar='FILE.png', type=Path,
                        help='image file to write')


def imu_outputs(
    scenario: Scenario, turntable: Turntable, mount: str, errors: str, seed: int,
    rate_hz: float, k0: int, k1: int,
) -> tuple[Array, Array, Array]:
    """
    Times (s) and measured rates (rad/s, m/s^2) in ``m`` of samples ``k0 + 1 .. k1``.

    The error injector runs from sample 1, so its state at ``k0`` is the run's.
    """
    values = defaults(IMU_SIM_PARAMS)
    values['errors'] = errors
    values['seed'] = seed
    model = imu_errors_from_params(values)
    truth = TruthGenerator(scenario, turntable, mount, rate_hz)
    injector = ImuErrorInjector(model, rate_hz)
    gyro: list[Array] = []
    accel: list[Array] = []
    for a in range(0, k1, CHUNK):
        b = min(a + CHUNK, k1)
        chunk = truth.increments(a, b)
        dtheta, dv = injector.apply(chunk.dtheta_m, chunk.dv_m)
        keep = slice(max(k0 - a, 0), None)
        if b > k0:
            gyro.append(dtheta[keep] * rate_hz)
            accel.append(dv[keep] * rate_hz)
    t: Array = np.arange(k0 + 1, k1 + 1, dtype=np.int64) / rate_hz
    return t, np.concatenate(gyro), np.concatenate(accel)


def run(args: argparse.Namespace) -> int:
    """Run ``rins imu-plot``; every input is checked before any computation."""
    scheme = load_scheme(args.scheme, name='--scheme')
    if args.mount not in MOUNTINGS:
        raise UsageError(f'--mount {args.mount!r}: allowed: ' + ', '.join(MOUNTINGS))
    for name in ('start', 'duration', 'rate'):
        value = getattr(args, name)
        if not math.isfinite(value) or value < 0 or (name != 'start' and value == 0):
            raise UsageError(f'--{name} {value!r}: allowed: a finite number '
                             + ('>= 0' if name == 'start' else '> 0'))
    k0 = int(round(args.start * args.rate))
    k1 = k0 + int(round(args.duration * args.rate))
    if k1 - k0 < 2:
        raise UsageError(f'--duration {args.duration!r}: allowed: at least two samples')
    out = output_file(args.out, option='--out', suffixes=('.png',))
    scenario = (Scenario(heading=Sway.constant(), pitch=Sway.constant(),
                         roll=Sway.constant()) if args.still else default_scenario())
    check_sample_rate(scheme, args.rate, name='--scheme')
    turntable = Turntable(scheme)
    t, gyro, accel = imu_outputs(scenario, turntable, args.mount, args.errors,
                                 args.seed, args.rate, k0, k1)
    title = (f'IMU outputs in m (/imu/data_raw): scheme {scheme.name}, mount {args.mount}, '
             f'errors {args.errors}, seed {args.seed}, {args.rate:g} Hz, '
             + ('vehicle still' if args.still else 'default scenario (ship sway)')
             + '; dashed: step boundaries, shaded: gimbal turning')
    plot_imu_outputs(out, t, gyro, accel, turntable, title)
    print(f'{PROG}: wrote {out} ({len(t)} samples, {t[0] - 1 / args.rate:g} to {t[-1]:g} s)')
    return 0

