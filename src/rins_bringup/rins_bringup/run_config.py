"""
From a params file and command-line options to a validated :class:`RunConfig`.

The batch runner reads the same ``config/*.yaml`` the live nodes get with
``--params-file``: the ``turntable_node``, ``imu_sim_node`` and ``nav_node`` sections (and
the ``/**`` section shared by all), validated against the same parameter specs. Command-line
options override file values. Everything is checked before any work starts.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rins_bringup.params_file import WILDCARD, load_params_file
from rins_core.batch import RunConfig
from rins_core.config import (
    calibration_from_params,
    check_vertical_channel,
    filter_settings_from_params,
    imu_errors_from_params,
    mounting_from_params,
    sample_period_ns,
    turntable_from_params,
)
from rins_core.params import ConfigError, ParamSpec, validate_params
from rins_core.schedule import check_sample_rate
from rins_core.trajectory import scenario_from_params
from rins_ros.live_params import IMU_SIM_NODE_PARAMS, NAV_NODE_PARAMS, TURNTABLE_NODE_PARAMS
from rins_ros.scheme_files import load_scheme

NODE_SPECS: dict[str, tuple[ParamSpec, ...]] = {
    'turntable_node': TURNTABLE_NODE_PARAMS,
    'imu_sim_node': IMU_SIM_NODE_PARAMS,
    'nav_node': NAV_NODE_PARAMS,
}


@dataclass(frozen=True)
class RunOptions:
    """Command-line overrides (None: keep the file's or the default value)."""

    scheme: str | None = None
    mount: str | None = None
    errors: str | None = None
    error_draw: str | None = None
    seed: int | None = None
    hours: float | None = None
    rate_hz: float | None = None
    output_rate_hz: float | None = None
    start: str | None = None
    align_minutes: float | None = None
    vertical_channel: str | None = None


def node_sections(config: str | Path | None) -> dict[str, dict[str, Any]]:
    """
    The raw parameters per node from a params file (or none), wildcard merged.

    Raises
    ------
    ConfigError
        For a file that cannot be read or parsed, an unknown node section, or a wildcard
        key that no node declares.
    """
    sections = load_params_file(config) if config is not None else {}
    unknown = sorted(set(sections) - set(NODE_SPECS) - {WILDCARD})
    if unknown:
        raise ConfigError(f'{config}: unknown node section {unknown[0]!r}; allowed: '
                          + ', '.join([*NODE_SPECS, WILDCARD]))
    shared = sections.get(WILDCARD, {})
    all_names = {s.name for specs in NODE_SPECS.values() for s in specs}
    stray = sorted(set(shared) - all_names)
    if stray:
        raise ConfigError(f'{config}: {WILDCARD}.{stray[0]}: no node has this parameter')
    result = {}
    for node, specs in NODE_SPECS.items():
        names = {s.name for s in specs}
        result[node] = {**{k: v for k, v in shared.items() if k in names},
                        **sections.get(node, {})}
    return result


def _override(values: dict[str, Any], key: str, value: Any) -> None:
    if value is not None:
        values[key] = value


def effective_parameters(config: str | Path | None, options: RunOptions
                         ) -> dict[str, dict[str, Any]]:
    """The validated parameters per node: defaults, then the file, then the options."""
    raw = node_sections(config)
    _override(raw['turntable_node'], 'scheme', options.scheme)
    _override(raw['turntable_node'], 'rate_hz', options.rate_hz)
    for node in ('turntable_node', 'imu_sim_node', 'nav_node'):
        _override(raw[node], 'mount', options.mount)
    _override(raw['imu_sim_node'], 'errors', options.errors)
    _override(raw['imu_sim_node'], 'error_draw', options.error_draw)
    _override(raw['imu_sim_node'], 'seed', options.seed)
    _override(raw['nav_node'], 'output_rate_hz', options.output_rate_hz)
    _override(raw['nav_node'], 'start', options.start)
    _override(raw['nav_node'], 'vertical_channel', options.vertical_channel)
    if options.align_minutes is not None:
        if not options.align_minutes > 0:
            raise ConfigError(f'--align-minutes = {options.align_minutes!r}: allowed: > 0')
        raw['nav_node']['align_duration_s'] = options.align_minutes * 60.0
    return {node: dict(validate_params(NODE_SPECS[node], raw[node], section=node))
            for node in NODE_SPECS}


def check_live_config(config: str | Path | None) -> dict[str, dict[str, Any]]:
    """
    Validate a live run's params file as the nodes will, before any of them starts.

    Beyond the parameters themselves, what each node builds from them at start-up: the
    turntable's scheme (its file, and every move long enough for the sample rate), the
    mounting, the scenario, the IMU errors and the calibration.

    Raises
    ------
    ConfigError
        Naming the parameter, its value and what is allowed.
    """
    params = effective_parameters(config, RunOptions())
    tt, imu, nav = params['turntable_node'], params['imu_sim_node'], params['nav_node']
    rate_hz = float(tt['rate_hz'])
    sample_period_ns(rate_hz, name='turntable_node.rate_hz')
    scheme = load_scheme(str(tt['scheme']), name='turntable_node.scheme')
    check_sample_rate(scheme, rate_hz, name='turntable_node.scheme')
    turntable_from_params(tt, scheme)
    for section in (imu, nav):
        mounting_from_params(section)
    scenario_from_params(imu, section='imu_sim_node')
    scenario_from_params(nav, section='nav_node')
    imu_errors_from_params(imu)
    calibration_from_params(nav)
    check_vertical_channel(nav)
    return params


def build_run_config(config: str | Path | None, options: RunOptions) -> RunConfig:
    """
    Validate everything and build the run's configuration.

    Raises
    ------
    ConfigError
        Naming the option or parameter, its value and what is allowed.
    """
    params = effective_parameters(config, options)
    tt, imu, nav = params['turntable_node'], params['imu_sim_node'], params['nav_node']
    mounting = ('mount', 'mount_matrix', 'mount_euler_deg')
    if any(imu[k] != nav[k] or imu[k] != tt[k] for k in mounting):
        raise ConfigError('turntable_node, imu_sim_node and nav_node have different '
                          f'mountings; put the mounting in the {WILDCARD} section so all '
                          'share it')
    rate_hz = float(tt['rate_hz'])
    sample_period_ns(rate_hz, name='turntable_node.rate_hz')
    if options.hours is not None and not options.hours > 0:
        raise ConfigError(f'--hours = {options.hours!r}: allowed: > 0')
    hours = options.hours if options.hours is not None else 72.0
    output_rate = float(nav['output_rate_hz'])
    output_every = round(rate_hz / output_rate)
    if output_every < 1 or abs(output_every * output_rate - rate_hz) > 1e-9 * rate_hz:
        raise ConfigError(f'nav_node.output_rate_hz = {output_rate!r}: allowed: the IMU rate '
                          f'({rate_hz:g} Hz) divided by a whole number')
    if hours * 3600.0 * output_rate < 1.0:
        raise ConfigError(f'--hours = {hours!r}: allowed: at least one output period '
                          f'({1.0 / output_rate:g} s at nav_node.output_rate_hz = '
                          f'{output_rate:g} Hz)')
    try:
        check_vertical_channel(nav)
        nav_filter = filter_settings_from_params(nav)
        if nav_filter is not None:
            nav_filter.schedule(rate_hz)
    except ConfigError as exc:
        raise ConfigError(f'nav_node.{exc}') from exc
    scheme = load_scheme(str(tt['scheme']), name='turntable_node.scheme')
    check_sample_rate(scheme, rate_hz, name='turntable_node.scheme')
    mount, C_m_p = mounting_from_params(imu)
    height_every = _height_reference_every(nav, rate_hz)
    return RunConfig(
        scenario=scenario_from_params(imu),
        turntable=turntable_from_params(tt, scheme),
        C_m_p=C_m_p, mount=mount,
        errors=imu_errors_from_params(imu),
        seed=int(imu['seed']),
        rate_hz=rate_hz,
        duration_s=hours * 3600.0,
        output_every=output_every,
        calibration=calibration_from_params(nav),
        encoder_seed=int(tt['encoder_seed']),
        label=f'{scheme.name}/{mount}',
        nav_filter=nav_filter,
        error_draw=str(imu['error_draw']),
        vertical_channel=str(nav['vertical_channel']),
        vertical_time_constant_s=float(nav['vertical_time_constant_s']),
        height_reference_every=height_every,
        height_reference_sigma_m=float(nav['aiding_height_sigma_m']),
        held_height_sigma=float(nav['held_height_sigma_m']),
        held_vertical_velocity_sigma=float(nav['held_vertical_velocity_sigma_mps']),
    )


def _height_reference_every(nav: dict[str, Any], rate_hz: float) -> int:
    """Samples between the simulated height references (0: none), checked."""
    period = float(nav['aiding_height_period_s'])
    channel = str(nav['vertical_channel'])
    if channel == 'damped' and period == 0.0:
        raise ConfigError("nav_node.aiding_height_period_s = 0.0: allowed: > 0 with "
                          "vertical_channel 'damped' in a batch run (its loop needs the "
                          'height reference the run simulates)')
    if period == 0.0:
        return 0
    every = round(period * rate_hz)
    if every < 1 or abs(every - period * rate_hz) > 1e-9 * period * rate_hz:
        raise ConfigError(f'nav_node.aiding_height_period_s = {period!r}: allowed: a whole '
                          f'number of IMU samples ({1.0 / rate_hz:g} s at {rate_hz:g} Hz)')
    return every

