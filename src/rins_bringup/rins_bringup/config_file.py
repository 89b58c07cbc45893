"""
Render the default params file (``config/rins.yaml``) from the parameter specs.

Every key gets a comment with its meaning, unit and default. Parameters that two nodes
share (the mounting and the vehicle scenario) go into the ``/**`` section once, so the
IMU simulator and the navigator cannot disagree about them.
"""

from rins_bringup.run_config import NODE_SPECS
from rins_core.params import ParamSpec

HEADER = """\
# rins parameters, in the ROS 2 --params-file format: `ros2 run <pkg> <node> --ros-args
# --params-file config/rins.yaml`, `rins launch --config`, and `rins simulate --config`.
# Generated from the parameter specs by `rins config`; every value here is the default.
# Lists of 1 value apply to every axis; 3 values are x, y, z of the IMU frame m.
"""


def _yaml_value(value: object) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return f"'{value}'"
    if isinstance(value, list):
        return '[' + ', '.join(_yaml_value(v) for v in value) + ']'
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _lines(specs: tuple[ParamSpec, ...]) -> list[str]:
    out = []
    for s in specs:
        unit = f' [{s.unit}]' if s.unit else ''
        allowed = f'; one of: {", ".join(s.choices)}' if s.choices else ''
        out.append(f'    # {s.description}{unit}{allowed}; default {_yaml_value(s.default)}')
        out.append(f'    {s.name}: {_yaml_value(s.default)}')
    return out


def shared_names() -> list[str]:
    """Parameters declared by more than one node: they live in the ``/**`` section."""
    seen: dict[str, int] = {}
    for specs in NODE_SPECS.values():
        for s in specs:
            seen[s.name] = seen.get(s.name, 0) + 1
    return [name for name, count in seen.items() if count > 1]


def launcher_owned() -> set[str]:
    """
    Parameters that ``rins launch`` and the launch file set themselves: not in the config.

    A ``<node>:`` entry in a user's params file would otherwise sit next to the launcher's
    value (the launcher's file comes later and wins, but the shipped file should not
    suggest that these can be configured there).
    """
    from rins_bringup.launcher import launch_overrides

    owned: set[str] = set()
    for values in launch_overrides(rate=1.0, duration=1.0, with_recorder=True).values():
        owned.update(values)
    return owned


def render_default_config() -> str:
    """The text of ``config/rins.yaml``."""
    shared = set(shared_names())
    owned = launcher_owned()
    first: dict[str, ParamSpec] = {}
    for specs in NODE_SPECS.values():
        for s in specs:
            first.setdefault(s.name, s)
    parts = [HEADER, '/**:', '  ros__parameters:']
    parts += _lines(tuple(first[n] for n in first if n in shared))
    for node, specs in NODE_SPECS.items():
        own = tuple(s for s in specs if s.name not in shared and s.name not in owned)
        parts += ['', f'{node}:', '  ros__parameters:'] + _lines(own)
    return '\n'.join(parts) + '\n'
