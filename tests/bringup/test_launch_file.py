"""launch/rins.launch.py (ros2 launch) and `rins launch` start the same nodes with the same
parameters: the file is generated from the same description, and its code is checked."""

import ast
from pathlib import Path

import pytest

from rins_bringup.launch_file import render_launch_file
from rins_bringup.launcher import launch_overrides, node_command
from rins_bringup.system import NODES, RECORDED_TOPICS

LAUNCH_FILE = Path(__file__).resolve().parents[2] / 'src/rins_bringup/launch/rins.launch.py'


def test_committed_launch_file_is_generated() -> None:
    # After changing system.py or launcher.py: python -m rins_bringup.launch_file
    assert LAUNCH_FILE.read_text() == render_launch_file()


def _launch_file_namespace() -> dict[str, object]:
    tree = ast.parse(LAUNCH_FILE.read_text())
    # Everything but the launch imports (not installed here): constants and functions.
    body = [n for n in tree.body if not isinstance(n, ast.ImportFrom)]
    namespace: dict[str, object] = {}
    exec(compile(ast.Module(body=body, type_ignores=[]), str(LAUNCH_FILE), 'exec'), namespace)
    return namespace


def test_launch_file_nodes_and_topics_are_the_launchers() -> None:
    ns = _launch_file_namespace()
    assert ns['NODES'] == [(n.package, n.executable, n.name) for n in NODES]
    assert ns['RECORDED_TOPICS'] == list(RECORDED_TOPICS)


@pytest.mark.parametrize(('rate', 'duration', 'recorder'),
                         [(1.0, 60.0, True), (0.0, 120.0, False), (5.0, 7.5, True)])
def test_launch_file_sets_the_launchers_parameters(rate: float, duration: float,
                                                   recorder: bool) -> None:
    ns = _launch_file_namespace()
    theirs = ns['launch_overrides'](rate=rate, duration=duration,  # type: ignore[operator]
                                    with_recorder=recorder)
    assert theirs == launch_overrides(rate=rate, duration=duration, with_recorder=recorder)


def test_launcher_command_line_carries_the_overrides() -> None:
    turntable = next(n for n in NODES if n.name == 'turntable_node')
    argv = node_command(turntable, config=Path('/tmp/x.yaml'), overrides=launch_overrides(
        rate=0.0, duration=120.0, with_recorder=True)['turntable_node'])
    assert argv[0].endswith('lib/rins_turntable/turntable_node')
    assert ['--params-file', '/tmp/x.yaml'] == argv[argv.index('--params-file'):][:2]
    assert 'real_time_factor:=0.0' in argv and 'wait_for_subscribers:=3' in argv
    assert "backpressure_consumers:='imu_sim_node,nav_node,recorder'" in argv
