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
import sys

import numpy as np
from numpy.typing import NDArray

from rins_bringup.analyze import UsageError, load_scheme
from rins_core.config import IMU_SIM_PARAMS, imu_errors_from_params
from rins_core.imu_model import ImuErrorInjector
from rins_core.imu_truth import TruthGenerator
from rins_core.params import defaults
from rins_core.schedule import BUILTIN_SCHEMES
from rins_core.trajectory import Scenario, Sway, default_scenario
from rins_core.turntable import MOUNTINGS, Turntable
from rins_core.units import DEG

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


def plot(path: Path, t: Array, gyro: Array, accel: Array, turntable: Turntable,
         title: str) -> None:
    """Six stacked panels, gyro left and accelerometers right, step boundaries marked."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 8.5), layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex=True)
    state = turntable.state(np.concatenate([[t[0] - (t[1] - t[0])], t]))
    step = state.step
    changes = np.flatnonzero(np.diff(step)) + 1  # index into [t_prev, t...]
    boundaries = [float(t[i - 1]) for i in changes]
    # Turning phases (either gimbal's rate nonzero at the sample end), shaded.
    turning = np.concatenate([[False], (state.alpha_rate[1:] != 0)
                              | (state.beta_rate[1:] != 0), [False]])
    edges_turn = np.flatnonzero(np.diff(turning.astype(np.int8)))
    spans = [(float(t[a]), float(t[b - 1]))
             for a, b in zip(edges_turn[::2], edges_turn[1::2], strict=True)]
    colours = ('tab:red', 'tab:green', 'tab:blue')
    for col, (data, scale, unit, sensor) in enumerate((
            (gyro, 1.0 / DEG, 'deg/s', 'gyro'), (accel, 1.0, 'm/s²', 'accelerometer'))):
        for row in range(3):
            ax = axes[row, col]
            ax.plot(t, data[:, row] * scale, color=colours[row], linewidth=0.6)
            ax.set_ylabel(f'{sensor} {"xyz"[row]}_m [{unit}]')
            ax.grid(True, alpha=0.3)
            for x in boundaries:
                ax.axvline(x, color='0.35', linestyle='--', linewidth=0.8)
            for a, b in spans:
                ax.axvspan(a, b, color='0.5', alpha=0.12, linewidth=0)
            ax.margins(x=0)
    # Step numbers at the top, centred on each step's span within the window.
    edges = [float(t[0])] + boundaries + [float(t[-1])]
    first_steps = [int(step[1])] + [int(step[i]) for i in changes]
    for ax in axes[0]:
        for a, b, s in zip(edges[:-1], edges[1:], first_steps, strict=True):
            if b - a > 0.03 * (edges[-1] - edges[0]):
                ax.text(0.5 * (a + b), 1.02, f'step {s}', transform=ax.get_xaxis_transform(),
                        ha='center', va='bottom', fontsize=8, color='0.25')
    for ax in axes[2]:
        ax.set_xlabel('time [s]')
    fig.suptitle(title, fontsize=11)
    fig.savefig(path, dpi=110)


def run(args: argparse.Namespace) -> int:
    """
    Run ``rins imu-plot`` on parsed arguments; 0 on success, 2 on bad input.

    Every input is checked before any computation; messages go to stderr.
    """
    try:
        scheme = load_scheme(args.scheme)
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
        out = Path(args.out)
        if out.suffix.lower() != '.png':
            raise UsageError(f'--out {str(out)!r}: allowed: a .png file')
        parent = out.parent if str(out.parent) else Path('.')
        if not parent.is_dir():
            raise UsageError(f'--out {str(out)!r}: directory {str(parent)!r} does not exist')
        scenario = (Scenario(heading=Sway.constant(), pitch=Sway.constant(),
                             roll=Sway.constant()) if args.still else default_scenario())
        turntable = Turntable(scheme)
        try:
            t, gyro, accel = imu_outputs(scenario, turntable, args.mount, args.errors,
                                         args.seed, args.rate, k0, k1)
        except ValueError as exc:  # the core names the bad value (errors, rate, ...)
            raise UsageError(str(exc)) from exc
    except UsageError as exc:
        print(f'{PROG}: error: {exc}', file=sys.stderr)
        return 2
    title = (f'IMU outputs in m (/imu/data_raw): scheme {scheme.name}, mount {args.mount}, '
             f'errors {args.errors}, seed {args.seed}, {args.rate:g} Hz, '
             + ('vehicle still' if args.still else 'default scenario (ship sway)')
             + '; dashed: step boundaries, shaded: gimbal turning')
    plot(out, t, gyro, accel, turntable, title)
    print(f'{PROG}: wrote {out} ({len(t)} samples, {t[0] - 1 / args.rate:g} to {t[-1]:g} s)')
    return 0

