"""
``rins analyze``: per-step error-modulation tables of a rotation scheme (design section 5.3).

For equal errors ``k`` on every gyro axis, with the vehicle level and still and no Earth
rate, prints the attitude error (E, N, U) and the step-end velocity error (E, N) after each
step of one cycle, and their means, as an aligned table, CSV or JSON. ``--plot FILE.png``
also draws the traditional and the body-diagonal mounting side by side. The numbers come
from :func:`rins_core.analysis.analyze_scheme`; see its module for the sign convention.

Examples::

    rins analyze --scheme zha16 --mount body_diagonal --error installation
    rins analyze --scheme my_scheme.yaml --mount traditional --error bias --format json
    rins analyze --scheme zha16 --mount traditional --error scale_factor --plot sf.png
"""

import argparse
import csv
import io
import json
from pathlib import Path
import sys
from typing import Any

from rins_bringup.cli_support import UsageError, output_file
from rins_bringup.plots import ModulationLabels, image_types, plot_modulation
from rins_core.analysis import ERROR_KINDS, ErrorKind, ModulationTable, analyze_scheme
from rins_core.schedule import BUILTIN_SCHEMES, Scheme
from rins_core.turntable import MOUNTINGS
from rins_ros.scheme_files import load_scheme

FORMATS = ('table', 'csv', 'json')
MOUNT_NAMES = tuple(MOUNTINGS)

# What k is for each error kind, and the unit of the attitude error per unit k.
_ERROR_LABELS: dict[str, str] = {
    'scale_factor': 'gyro scale-factor',
    'installation': 'gyro installation',
    'bias': 'gyro bias',
}
_K_MEANING: dict[str, str] = {
    'scale_factor': 'scale factor k on every gyro, dimensionless',
    'installation': 'each of the six installation angles k, rad',
    'bias': 'bias k on every gyro, rad/s',
}
_ATTITUDE_UNIT: dict[str, str] = {
    'scale_factor': 'rad per unit k',
    'installation': 'rad per rad of k',
    'bias': 's, i.e. rad per rad/s of k',
}
_ATTITUDE_UNIT_SHORT: dict[str, str] = {
    'scale_factor': 'rad / k', 'installation': 'rad / k', 'bias': 's',
}
MODULATION_LABELS = ModulationLabels(error=_ERROR_LABELS, k_meaning=_K_MEANING,
                                     attitude_unit=_ATTITUDE_UNIT_SHORT)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``rins analyze`` options to ``parser``."""
    parser.add_argument(
        '--scheme', required=True, metavar='NAME|FILE',
        help='built-in scheme (' + ', '.join(sorted(BUILTIN_SCHEMES)) + ') or a scheme YAML '
             'file (see `rins schemes --show zha16`)')
    parser.add_argument('--mount', required=True, choices=MOUNT_NAMES,
                        help='IMU mounting on the inner gimbal')
    parser.add_argument('--error', required=True, choices=ERROR_KINDS,
                        help='gyro error, equal value k on every axis')
    parser.add_argument('--format', default='table', choices=FORMATS,
                        help='output format (default: table)')
    parser.add_argument('--plot', metavar='FILE.png', type=Path, default=None,
                        help='also draw both mountings side by side into this image file')


def _fixed(x: float) -> str:
    # Six decimals; adding 0.0 turns a rounded -0.0 into 0.0.
    return f'{round(float(x), 6) + 0.0:.6f}'


def format_table(table: ModulationTable, *, mount: str, scheme: Scheme) -> str:
    """An aligned, human-readable table with a header that states the units."""
    unit = _ATTITUDE_UNIT[table.error]
    lines = [
        f'Error modulation of scheme {scheme.name} ({len(scheme.moves)} steps, '
        f'{scheme.cycle_duration:g} s cycle), {mount} mounting',
        f'{_ERROR_LABELS[table.error].capitalize()} error: {_K_MEANING[table.error]}; '
        'vehicle level and still, no Earth rate.',
        'Cumulative errors after each step:',
        f'  phi  attitude error (E, N, U), in units of k: {unit}',
        '  dv   velocity error (E, N), in units of k g t_r (t_r: step duration; step-end '
        'simplification)',
        '',
    ]
    rows = [(str(s.step), *map(_fixed, (*s.attitude_error_enu, *s.velocity_error_en)))
            for s in table.steps]
    rows.append(('mean', *map(_fixed, (*table.mean_attitude_error_enu,
                                       *table.mean_velocity_error_en))))
    header = ('step', 'phi_E', 'phi_N', 'phi_U', 'dv_E', 'dv_N')
    width = max(len(cell) for row in [header, *rows] for cell in row[1:]) + 2
    for row in [header, *rows]:
        lines.append(f'{row[0]:>4} ' + ''.join(f'{cell:>{width}}' for cell in row[1:]))
    return '\n'.join(lines) + '\n'


CSV_HEADER = ('step', 'attitude_error_e_per_k', 'attitude_error_n_per_k',
              'attitude_error_u_per_k', 'velocity_error_e_per_k_g_tr',
              'velocity_error_n_per_k_g_tr')


def format_csv(table: ModulationTable) -> str:
    """CSV: a header row, one row per step, then a ``mean`` row; full precision."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator='\n')
    writer.writerow(CSV_HEADER)
    for s in table.steps:
        writer.writerow([s.step, *(repr(float(v)) for v in
                                   (*s.attitude_error_enu, *s.velocity_error_en))])
    writer.writerow(['mean', *(repr(float(v)) for v in
                               (*table.mean_attitude_error_enu, *table.mean_velocity_error_en))])
    return out.getvalue()


def table_to_dict(table: ModulationTable, *, mount: str) -> dict[str, Any]:
    """The JSON object of one table (plain floats, full precision)."""
    return {
        'scheme': table.scheme,
        'mount': mount,
        'error': table.error,
        'steps': [
            {'step': s.step,
             'attitude_error_enu': [float(v) for v in s.attitude_error_enu],
             'velocity_error_en': [float(v) for v in s.velocity_error_en]}
            for s in table.steps
        ],
        'mean_attitude_error_enu': [float(v) for v in table.mean_attitude_error_enu],
        'mean_velocity_error_en': [float(v) for v in table.mean_velocity_error_en],
    }


def format_json(table: ModulationTable, *, mount: str) -> str:
    """One JSON object, see :func:`table_to_dict`."""
    return json.dumps(table_to_dict(table, mount=mount), indent=2) + '\n'


def run(args: argparse.Namespace) -> int:
    """Run ``rins analyze``; every input is checked before any computation."""
    if args.mount not in MOUNTINGS:
        raise UsageError(f'--mount {args.mount!r}: allowed: ' + ', '.join(MOUNT_NAMES))
    if args.error not in ERROR_KINDS:
        raise UsageError(f'--error {args.error!r}: allowed: ' + ', '.join(ERROR_KINDS))
    if args.format not in FORMATS:
        raise UsageError(f'--format {args.format!r}: allowed: ' + ', '.join(FORMATS))
    scheme = load_scheme(args.scheme, name='--scheme')
    plot_path = None if args.plot is None else output_file(
        args.plot, option='--plot', suffixes=tuple('.' + s for s in image_types()))
    error: ErrorKind = args.error
    mounts = MOUNT_NAMES if plot_path is not None else (args.mount,)
    tables = {mount: analyze_scheme(scheme, mount, error) for mount in mounts}
    table = tables[args.mount]
    if args.format == 'json':
        sys.stdout.write(format_json(table, mount=args.mount))
    elif args.format == 'csv':
        sys.stdout.write(format_csv(table))
    else:
        sys.stdout.write(format_table(table, mount=args.mount, scheme=scheme))
    if plot_path is not None:
        plot_modulation(tables, scheme=scheme, path=plot_path, labels=MODULATION_LABELS)
    return 0

