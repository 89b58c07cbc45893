"""
The figures rins draws, on matplotlib's Agg canvas (no display, no global pyplot state).

The command modules compute; this module draws the comparison, modulation, IMU-output and
sweep figures. The figures of one command's own results (rins align, calibrate, allan and
align-study) are drawn beside them, on the same footing: every figure is a PNG-ready
:class:`~matplotlib.figure.Figure` made by :func:`new_figure` and written by
:func:`save_figure` (or ``savefig`` at the same 110 dpi), and every mounting has one colour
in every figure (:data:`MOUNT_COLORS`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from rins_core.units import ARCSEC, DEG, HOUR

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from rins_core.analysis import ModulationTable
    from rins_core.batch import RunResult
    from rins_core.schedule import Scheme
    from rins_core.turntable import Turntable

Array = NDArray[np.float64]
GroupKey = tuple[Any, ...]
GroupLabel = Callable[[GroupKey, Sequence[GroupKey]], str]

MOUNT_COLORS = {'traditional': 'tab:red', 'body_diagonal': 'tab:blue'}
"""The colour of each mounting, in every figure."""


def new_figure(size: tuple[float, float], *, layout: str = 'constrained') -> Figure:
    """A figure of ``size`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout=layout)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path, *, title: str | None = None) -> None:
    """Finish a figure drawn outside this module: its title, then the PNG at 110 dpi."""
    if title is not None:
        fig.suptitle(title)
    fig.savefig(path, dpi=110)


def image_types() -> list[str]:
    """The file suffixes (without the dot) the Agg canvas can write."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    return sorted(FigureCanvasAgg(Figure()).get_supported_filetypes())


@dataclass(frozen=True)
class ModulationLabels:
    """Texts of the modulation figure per error kind: its name, what k is, the unit."""

    error: Mapping[str, str]
    k_meaning: Mapping[str, str]
    attitude_unit: Mapping[str, str]


PLOT_BUCKETS = 4096
"""Buckets of :func:`line_envelope`: about three per pixel column of the widest figure (13 in
at 110 dpi, 1430 px)."""


def line_envelope(x: Array, y: Array, buckets: int = PLOT_BUCKETS) -> tuple[Array, Array]:
    """
    The points of a long line that its drawing shows (M4: Jugel et al. 2014, VLDB 7(10) 797).

    Per bucket the first, lowest, highest and last point.
    A line of more points than a figure has pixel columns is drawn as one vertical stroke
    per column from its lowest to its highest point, joined at the ends; these four points
    per bucket (a fraction of a column) draw the same strokes, the extremes and the axis
    limits exactly, at a fraction of the memory (a 72 h run at 1 Hz: 259200 points per line,
    about 10 MiB each inside matplotlib). Short lines are returned as they are.

    Parameters
    ----------
    x : (N,) increasing abscissae (time)
    y : (N,) values; NaN is kept where it is the bucket's lowest or highest (a gap)
    buckets : int, the number of equal index ranges
    """
    n = y.shape[0]
    if n <= 4 * buckets:
        return x, y
    size = -(-n // buckets)
    rows = -(-n // size)
    padded = np.concatenate([y, np.full(rows * size - n, y[-1])]).reshape(rows, size)
    start = np.arange(rows) * size
    keep = np.concatenate([start, np.minimum(start + size - 1, n - 1),
                           np.minimum(start + padded.argmin(axis=1), n - 1),
                           np.minimum(start + padded.argmax(axis=1), n - 1)])
    index = np.unique(keep)
    return x[index], y[index]


def plot_comparison(results: Mapping[str, RunResult], path: Path, *,
                    window_s: tuple[float, float] | None = None, title: str = '') -> None:
    """
    The paper's six error panels against time, one line per mounting.

    x- and y-axis attitude error (``phi`` East and North, arcsec), East and North velocity
    error (m/s), latitude and longitude error (nmi). ``window_s`` zooms on a time span.
    """
    fig = new_figure((13, 10), layout='tight')
    axes = fig.subplots(3, 2, sharex=True)
    styles = {mount: (color, f'{mount.replace("_", "-")} mounting')
              for mount, color in MOUNT_COLORS.items()}
    panels = [
        (axes[0, 0], 'x-axis attitude error (East)', 'arcsec',
         lambda r: r.errors.attitude[:, 0] / ARCSEC),
        (axes[0, 1], 'y-axis attitude error (North)', 'arcsec',
         lambda r: r.errors.attitude[:, 1] / ARCSEC),
        (axes[1, 0], 'East velocity error', 'm/s', lambda r: r.errors.velocity[:, 0]),
        (axes[1, 1], 'North velocity error', 'm/s', lambda r: r.errors.velocity[:, 1]),
        (axes[2, 0], 'latitude error', 'nmi', lambda r: r.errors.lat_nmi),
        (axes[2, 1], 'longitude error', 'nmi', lambda r: r.errors.lon_nmi),
    ]
    zoom = window_s is not None
    for ax, name, unit, get in panels:
        for mount, result in results.items():
            t = result.time
            mask = slice(None) if window_s is None else (t >= window_s[0]) & (t <= window_s[1])
            x = t[mask] if zoom else t[mask] / HOUR
            color, label = styles.get(mount, ('tab:gray', mount))
            ax.plot(*line_envelope(x, get(result)[mask]), color=color, lw=0.9, label=label)
        ax.set_title(name)
        ax.set_ylabel(unit)
        ax.grid(alpha=0.3)
        ax.axhline(0.0, color='black', lw=0.5)
    for ax in axes[2]:
        ax.set_xlabel('time [s]' if zoom else 'time [h]')
    axes[0, 0].legend(loc='best', fontsize=9)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)


def plot_modulation(tables: dict[str, ModulationTable], *, scheme: Scheme, path: Path,
                    labels: ModulationLabels) -> None:
    """
    Draw per-step attitude error (grouped bars) and velocity error (steps) per mounting.

    One column per mounting, the same y scale in each row; legends give the cycle means.
    """
    error = next(iter(tables.values())).error
    fig = new_figure((14, 8.5))
    axes = fig.subplots(2, len(tables), sharex=True, sharey='row', squeeze=False)
    colours = {'E': 'tab:blue', 'N': 'tab:orange', 'U': 'tab:green'}
    width = 0.27
    # Legends in one row between the title and the axes, so they never hide a bar.
    legend_style: dict[str, Any] = {
        'loc': 'lower left', 'bbox_to_anchor': (0.0, 1.0), 'ncol': 3, 'fontsize': 9,
        'columnspacing': 1.2, 'handlelength': 1.5, 'frameon': False, 'borderaxespad': 0.2}
    for col, (mount, table) in enumerate(tables.items()):
        att, vel = table.attitude, table.velocity
        steps = np.arange(1, len(att) + 1)
        ax = axes[0, col]
        for i, axis in enumerate('ENU'):
            mean = table.mean_attitude_error_enu[i] + 0.0
            ax.bar(steps + (i - 1) * width, att[:, i], width, color=colours[axis],
                   label=f'{axis}, cycle mean {round(mean, 4) + 0.0:+.4f}')
        ax.axhline(0.0, color='black', linewidth=0.8)
        ax.set_title(f'{mount.replace("_", "-")} mounting: attitude error after each step',
                     pad=22)
        ax.set_ylabel(f'attitude error $\\phi$ / k  [{labels.attitude_unit[error]}]')
        ax.legend(**legend_style)
        ax.grid(axis='y', alpha=0.3)
        ax.set_xlabel('step')
        ax.tick_params(labelbottom=True)
        ax = axes[1, col]
        for i, axis in enumerate('EN'):
            mean = table.mean_velocity_error_en[i] + 0.0
            ax.plot(steps, vel[:, i], marker='o', color=colours[axis],
                    label=f'{axis}, cycle mean {round(mean, 4) + 0.0:+.4f}')
        ax.axhline(0.0, color='black', linewidth=0.8)
        ax.set_title(f'{mount.replace("_", "-")} mounting: velocity error after each step',
                     pad=22)
        ax.set_xlabel('step')
        ax.set_ylabel(r'velocity error $\delta v$ / (k g $t_r$)')
        ax.legend(**legend_style)
        ax.grid(alpha=0.3)
        ax.set_xticks(steps)
    fig.suptitle(f'Error modulation of scheme {scheme.name}: {labels.error[error]} error, '
                 f'{labels.k_meaning[error]}', fontsize=13)
    fig.savefig(path, dpi=110)


def plot_imu_outputs(path: Path, t: Array, gyro: Array, accel: Array, turntable: Turntable,
         title: str) -> None:
    """Six stacked panels, gyro left and accelerometers right, step boundaries marked."""
    fig = new_figure((14, 8.5))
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


_EXTRA_COLORS = ('tab:green', 'tab:purple', 'tab:orange', 'tab:brown', 'tab:olive', 'tab:cyan')


def _colors(keys: Sequence[GroupKey]) -> list[str]:
    if len({k[0] for k in keys}) == 1 and len(set(keys)) == len(keys) \
            and all(k[1] in MOUNT_COLORS for k in keys):
        return [MOUNT_COLORS[k[1]] for k in keys]
    palette = [*MOUNT_COLORS.values(), *_EXTRA_COLORS]
    return [palette[i % len(palette)] for i in range(len(keys))]


def plot_final_errors(groups: Mapping[GroupKey, Sequence[Mapping[str, Any]]], path: Path, *,
                      title: str, label: GroupLabel) -> None:
    """
    Box plots of the final latitude and longitude error per configuration, every run a dot.

    ``groups`` maps a configuration key to its runs' rows; ``label(key, keys)`` names it.
    """
    keys = list(groups)
    labels = [label(k, keys) for k in keys]
    colors = _colors(keys)
    rng = np.random.default_rng(0)  # horizontal jitter of the dots only
    fig = new_figure((max(8.0, 2.2 * len(keys) + 4), 5.5), layout='tight')
    axes = fig.subplots(1, 2)
    for ax, name, what in ((axes[0], 'lat_error_final_nmi', 'latitude'),
                           (axes[1], 'lon_error_final_nmi', 'longitude')):
        data = [np.array([float(r[name]) for r in groups[k]]) for k in keys]
        boxes = ax.boxplot(data, widths=0.5, whis=(5, 95), showfliers=False,
                           patch_artist=True, medianprops={'color': 'black'})
        for patch, color in zip(boxes['boxes'], colors, strict=True):
            patch.set_facecolor(color)
            patch.set_alpha(0.25)
        for i, (values, color) in enumerate(zip(data, colors, strict=True), start=1):
            x = i + rng.uniform(-0.12, 0.12, values.size)
            ax.scatter(x, values, s=18, color=color, alpha=0.85, zorder=3,
                       edgecolors='white', linewidths=0.4)
        ax.set_xticks(range(1, len(keys) + 1), labels)
        ax.axhline(0.0, color='black', lw=0.6)
        ax.set_title(f'final {what} error ({len(data[0]) if data else 0} seeds per box)')
        ax.set_ylabel('nmi')
        ax.grid(axis='y', alpha=0.3)
    fig.suptitle(title + '\nbox: 25-75 %, median line, whiskers 5-95 %; dots: runs')
    fig.savefig(path, dpi=110)


def plot_envelopes(groups: Mapping[GroupKey, Sequence[Mapping[str, Any]]], path: Path, *,
                   title: str, label: GroupLabel) -> None:
    """Mean and 5-95 % band of |lat| and |lon| error against time, per configuration."""
    keys = list(groups)
    colors = _colors(keys)
    fig = new_figure((12, 8.5), layout='tight')
    axes = fig.subplots(2, 1, sharex=True)
    for ax, name, what in ((axes[0], 'series_lat_abs_nmi', '|latitude error|'),
                           (axes[1], 'series_lon_abs_nmi', '|longitude error|')):
        for key, color in zip(keys, colors, strict=True):
            members = groups[key]
            t = np.asarray(members[0]['series_t_h'])
            # Runs of one group share their output times; interpolate in case they do not.
            stack = np.array([np.interp(t, r['series_t_h'], r[name]) for r in members])
            p5, p95 = np.percentile(stack, [5.0, 95.0], axis=0)
            text = label(key, keys).replace('\n', ', ')
            ax.fill_between(t, p5, p95, color=color, alpha=0.12, lw=0)
            ax.plot(t, p95, color=color, lw=0.7, ls='--')
            ax.plot(t, stack.mean(axis=0), color=color, lw=1.8,
                    label=f'{text}: mean; band 5-95 %, dashed 95 % ({len(members)} runs)')
        ax.set_title(what)
        ax.set_ylabel('nmi')
        ax.set_ylim(bottom=0.0)
        ax.grid(alpha=0.3)
        ax.legend(loc='upper left', fontsize=9)
    axes[1].set_xlabel('time [h]')
    axes[1].set_xlim(left=0.0)
    fig.suptitle(title)
    fig.savefig(path, dpi=110)
