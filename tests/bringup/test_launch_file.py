"""
launch/rins.launch.py (``ros2 launch``) runs what ``rins launch`` runs, checks its arguments
with the same code, ends by itself, and its parameters win over the user's config.

launch and launch_ros are not installable here, so the launch description is exercised
against stand-ins that record how it calls them (the calls follow launch 3.4 / launch_ros
0.26, jazzy), and what the nodes would receive is checked with rclpy itself.
"""

from pathlib import Path
import sys
import types
from typing import Any

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node

from rins_bringup.cli_support import UsageError
from rins_bringup.launcher import launch_overrides, node_command, override_params_file
from rins_bringup.system import NODES, RECORDED_TOPICS, Placement, layout, parse_instances
from rins_ros.parameters import declare_and_validate

REPO = Path(__file__).resolve().parents[2]
LAUNCH_FILE = REPO / 'src/rins_bringup/launch/rins.launch.py'
SHIPPED_CONFIG = REPO / 'config/rins.yaml'


class Recorded:
    """A stand-in for a launch class: keeps its arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args = args
        self.kwargs = kwargs


def _fake_launch(monkeypatch: pytest.MonkeyPatch, arguments: dict[str, str]) -> None:
    classes = {
        'launch': ['LaunchDescription'],
        'launch.actions': ['DeclareLaunchArgument', 'OpaqueFunction', 'EmitEvent',
                           'RegisterEventHandler', 'SetEnvironmentVariable'],
        'launch.event_handlers': ['OnProcessExit'],
        'launch.events': ['Shutdown'],
        'launch_ros.actions': ['Node'],
    }
    for module_name, names in classes.items():
        module = types.ModuleType(module_name)
        for name in names:
            setattr(module, name, type(name, (Recorded,), {}))
        monkeypatch.setitem(sys.modules, module_name, module)
    substitutions = types.ModuleType('launch.substitutions')

    class LaunchConfiguration:
        def __init__(self, name: str) -> None:
            self.name = name

        def perform(self, context: object) -> str:
            return arguments[self.name]

    substitutions.LaunchConfiguration = LaunchConfiguration  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, 'launch.substitutions', substitutions)


def _actions(monkeypatch: pytest.MonkeyPatch, **arguments: str) -> list[Any]:
    defaults = {'config': str(SHIPPED_CONFIG), 'rate': 'max', 'duration': '30', 'bag': '',
                'namespace': '', 'instances': ''}
    _fake_launch(monkeypatch, {**defaults, **arguments})
    namespace: dict[str, Any] = {}
    exec(compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), 'exec'), namespace)
    description = namespace['generate_launch_description']()
    opaque = description.args[0][-1]
    return list(opaque.kwargs['function'](context=None))


def test_launch_file_declares_the_arguments(monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_launch(monkeypatch, {})
    namespace: dict[str, Any] = {}
    exec(compile(LAUNCH_FILE.read_text(), str(LAUNCH_FILE), 'exec'), namespace)
    entries = namespace['generate_launch_description']().args[0]
    declared = [e.args[0] for e in entries if type(e).__name__ == 'DeclareLaunchArgument']
    assert declared == ['config', 'rate', 'duration', 'bag', 'namespace', 'instances']


def test_launch_file_starts_the_launchers_nodes_and_recorder(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    actions = _actions(monkeypatch, bag=str(tmp_path / 'bag'))
    nodes = [a for a in actions if type(a).__name__ == 'Node']
    recorder = next(n for n in nodes if n.kwargs['name'] == 'recorder')
    assert recorder.kwargs['package'] == 'rins_bringup'
    assert recorder.kwargs['executable'] == 'rins'
    assert recorder.kwargs['arguments'] == ['record', '--out', str(tmp_path / 'bag'),
                                            '--progress-topic', '/imu/data_raw',
                                            '/turntable/joint_states',
                                            '--topics', *RECORDED_TOPICS]
    started = [(n.kwargs['package'], n.kwargs['executable'], n.kwargs['name'])
               for n in nodes if n.kwargs['name'] != 'recorder']
    assert sorted(started) == sorted((n.package, n.executable, n.name) for n in NODES)
    for node in nodes:
        if node.kwargs['name'] != 'recorder':
            # The user's config first, the launcher's own parameters after it (they win).
            config, overrides = node.kwargs['parameters']
            assert config == SHIPPED_CONFIG and overrides.name == 'rins_launch_overrides.yaml'


def test_launch_file_ends_when_the_time_source_exits(monkeypatch: pytest.MonkeyPatch) -> None:
    actions = _actions(monkeypatch)
    handlers = [a for a in actions if type(a).__name__ == 'RegisterEventHandler']
    assert len(handlers) == 1
    on_exit = handlers[0].args[0]
    assert type(on_exit).__name__ == 'OnProcessExit'
    assert on_exit.kwargs['target_action'].kwargs['name'] == 'turntable_node'
    (emit,) = on_exit.kwargs['on_exit']
    assert type(emit.kwargs['event']).__name__ == 'Shutdown'


@pytest.mark.parametrize(('arguments', 'message'), [
    ({'rate': 'fast'}, "--rate 'fast': allowed: max, or a finite real-time factor > 0"),
    ({'duration': '0'}, "--duration '0': allowed: a finite number > 0 s"),
    ({'duration': 'inf'}, "--duration 'inf': allowed: a finite number > 0 s"),
])
def test_launch_file_checks_arguments_as_rins_launch_does(
        monkeypatch: pytest.MonkeyPatch, arguments: dict[str, str], message: str) -> None:
    with pytest.raises(UsageError, match=message.replace('(', r'\(')):
        _actions(monkeypatch, **arguments)


def test_launcher_command_line_passes_the_overrides_after_the_config(tmp_path: Path) -> None:
    turntable = next(n for n in NODES if n.name == 'turntable_node')
    override_file = tmp_path / 'o.yaml'
    argv = node_command(Placement(turntable), config=Path('/tmp/x.yaml'),
                        override_file=override_file)
    assert argv[0].endswith('lib/rins_turntable/turntable_node')
    files = [argv[i + 1] for i, a in enumerate(argv) if a == '--params-file']
    assert files == ['/tmp/x.yaml', str(override_file)]


@pytest.mark.parametrize(('rate', 'duration', 'recorder'), [(0.0, 20.0, True), (5.0, 7.5, False)])
def test_every_override_wins_over_the_shipped_config(tmp_path: Path, rate: float,
                                                     duration: float, recorder: bool) -> None:
    # What a node receives with the shipped config and the launcher's file, through rcl's
    # own argument parsing, exactly as the launched processes get them.
    overrides = launch_overrides(rate=rate, duration=duration, with_recorder=recorder)
    override_file = override_params_file(overrides, tmp_path)
    for node in NODES:
        context = Context()
        rclpy.init(context=context, args=[
            node.executable, '--ros-args', '-r', f'__node:={node.name}', '--params-file',
            str(SHIPPED_CONFIG), '--params-file', str(override_file)])
        try:
            probe = Node(node.name, context=context)
            values = declare_and_validate(probe, node.params)
            for key, expected in overrides[node.name].items():
                if key == 'use_sim_time':
                    assert probe.get_parameter(key).value is expected
                else:
                    assert values[key] == expected, (node.name, key)
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=context)


def test_a_users_node_section_cannot_defeat_the_launcher(tmp_path: Path) -> None:
    # The failure the issue found: a `turntable_node:` section of the user's file beat the
    # launcher's `-p` values (a `/**` entry). The launcher's own file comes later and wins.
    user = tmp_path / 'user.yaml'
    user.write_text('turntable_node:\n  ros__parameters:\n    real_time_factor: 1.0\n'
                    '    duration_s: 0.0\n    wait_for_subscribers: 0\n')
    overrides = launch_overrides(rate=0.0, duration=20.0, with_recorder=True)
    override_file = override_params_file(overrides, tmp_path)
    turntable = next(n for n in NODES if n.name == 'turntable_node')
    context = Context()
    rclpy.init(context=context, args=['t', '--ros-args', '--params-file', str(user),
                                      '--params-file', str(override_file)])
    try:
        probe = Node('turntable_node', context=context)
        values = declare_and_validate(probe, turntable.params)
        assert values['real_time_factor'] == 0.0 and values['duration_s'] == 20.0
        assert values['wait_for_subscribers'] == 3
        probe.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def test_instances_share_one_time_source_each_in_its_namespace(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    actions = _actions(monkeypatch, instances='traditional,body_diagonal',
                       bag=str(tmp_path / 'bag'))
    nodes = {(n.kwargs.get('namespace', '/'), n.kwargs['name']): n for n in actions
             if type(n).__name__ == 'Node'}
    assert set(nodes) == {('/', 'recorder'), ('/', 'turntable_node'),
                          ('/traditional', 'imu_sim_node'), ('/traditional', 'nav_node'),
                          ('/body_diagonal', 'imu_sim_node'), ('/body_diagonal', 'nav_node')}
    shared = [('turntable/joint_states', '/turntable/joint_states')]
    assert nodes[('/traditional', 'nav_node')].kwargs['remappings'] == shared
    recorded = nodes[('/', 'recorder')].kwargs['arguments']
    assert '/traditional/imu/data_raw' in recorded and '/body_diagonal/nav/fix' in recorded
    overrides = launch_overrides(rate=0.0, duration=30.0, with_recorder=True, system=layout(
        instances=parse_instances('traditional,body_diagonal')))
    assert overrides['turntable_node']['backpressure_consumers'] == (
        'traditional/imu_sim_node,traditional/nav_node,body_diagonal/imu_sim_node,'
        'body_diagonal/nav_node,recorder')
    assert overrides['body_diagonal/nav_node'] == {
        'use_sim_time': True, 'frame_prefix': 'body_diagonal', 'mount': 'body_diagonal'}
