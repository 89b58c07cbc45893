"""
The launch description of ``ros2 launch rins_bringup rins.launch.py``.

It is the live system of ``rins launch``, for a full ROS 2 install: the same nodes
(:data:`rins_bringup.system.NODES`), the same parameters
(:func:`rins_bringup.launcher.launch_overrides`, in a params file after the user's config
so they win), the same checks of the arguments (:func:`rins_bringup.launcher.launch_settings`
and the parameter validation of the batch runner) and the same recorder. The run ends by
itself: when the time source exits (``duration`` reached, or a stall or a domain clash) a
``Shutdown`` follows; each node, stopping, first takes what is queued for it and waits for
its subscribers' acknowledgements, so the order in which launch signals them does not lose
messages (:mod:`rins_ros.node_main`).

``launch`` and ``launch_ros`` are imported inside the functions: they exist only on a ROS 2
install, not in the venv that the rest of rins runs in.

Arguments: ``config:=FILE``, ``rate:=1|N|max``, ``duration:=S``, ``bag:=DIR`` (empty: no
recording), ``namespace:=NS``, ``instances:=traditional,body_diagonal`` (as ``rins launch
--namespace`` and ``--instances``).
"""

import os
from pathlib import Path
import tempfile
from typing import Any

from rins_bringup.cli_support import UsageError
from rins_bringup.launcher import (
    FASTDDS_PROFILE,
    launch_overrides,
    launch_settings,
    override_params_file,
)
from rins_bringup.run_config import RunOptions, effective_parameters
from rins_bringup.system import LayoutError, layout, parse_instances

ARGUMENTS = (
    ('config', '', 'params file for every node (the --params-file format)'),
    ('rate', '1', '1 (wall-paced), N (N times faster) or max'),
    ('duration', '60.0', 'simulated seconds to run'),
    ('bag', '', 'bag folder to record to (empty: no recording)'),
    ('namespace', '', 'run the whole system under /NS, frames prefixed NS/'),
    ('instances', '', 'several IMUs on one turntable, e.g. traditional,body_diagonal'),
)


def generate_launch_description() -> Any:
    """The launch description: the arguments, then the nodes once they are known."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction

    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default, description=text)
          for name, default, text in ARGUMENTS),
        OpaqueFunction(function=launch_actions),
    ])


def launch_actions(context: Any) -> list[Any]:
    """The processes of the run, with the arguments checked as ``rins launch`` checks them."""
    from launch.actions import EmitEvent, RegisterEventHandler, SetEnvironmentVariable
    from launch.event_handlers import OnProcessExit
    from launch.events import Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def argument(name: str) -> str:
        return str(LaunchConfiguration(name).perform(context))

    config = argument('config')
    rate, duration = launch_settings(argument('rate'), argument('duration'))
    effective_parameters(config or None, RunOptions())
    bag = argument('bag')
    try:
        instances = argument('instances')
        system = layout(namespace=argument('namespace'),
                        instances=parse_instances(instances) if instances else ())
    except LayoutError as exc:
        raise UsageError(str(exc)) from exc
    folder = Path(tempfile.mkdtemp(prefix='rins_launch_'))
    override_file = override_params_file(launch_overrides(
        rate=rate, duration=duration, with_recorder=bool(bag), system=system), folder)
    actions: list[Any] = []
    if not any(k in os.environ for k in ('FASTRTPS_DEFAULT_PROFILES_FILE',
                                         'FASTDDS_DEFAULT_PROFILES_FILE')):
        actions.append(SetEnvironmentVariable('FASTRTPS_DEFAULT_PROFILES_FILE',
                                              str(FASTDDS_PROFILE)))
    if bag:
        actions.append(Node(package='rins_bringup', executable='rins', name='recorder',
                            arguments=['record', '--out', bag, '--progress-topic',
                                       *system.progress_topics, '--topics', *system.recorded],
                            output='screen'))
    nodes = {}
    for placement in reversed(system.placements):  # consumers before the time source
        node = placement.node
        parameters = ([Path(config)] if config else []) + [override_file]
        nodes[placement.full_name] = Node(
            package=node.package, executable=node.executable, name=node.name,
            namespace='/' + placement.namespace, remappings=list(placement.remaps),
            parameters=parameters, output='screen')
        actions.append(nodes[placement.full_name])
    actions.append(RegisterEventHandler(OnProcessExit(
        target_action=nodes[system.time_source.full_name],
        on_exit=[EmitEvent(event=Shutdown(reason='rins: the time source has finished'))])))
    return actions
