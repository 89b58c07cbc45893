"""
The interface packages that scripts/bootstrap.sh builds into the venv (interfaces/tf2_msgs).

tf2_msgs is not among the ROS wheels on PyPI, so the bootstrap builds it from its public
message definitions. It is only worth having if it is the same type as a real Jazzy install's
tf2_msgs: same RIHS01 type hash (the hash DDS discovery announces and rosbag2 records), which
rosbags' Jazzy type store gives independently of anything built here, and if it works on the
wire between processes that have nothing but the venv.
"""

import importlib.util
import json
import os
from pathlib import Path
import subprocess
import sys
import textwrap
import time
from types import ModuleType

import pytest
from rosbags.typesys import Stores, get_typestore

REPO = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)
MESSAGES = ['tf2_msgs/msg/TFMessage', 'tf2_msgs/msg/TF2Error']
JAZZY = get_typestore(Stores.ROS2_JAZZY)


def _clean_env(tmp_path: Path) -> dict[str, str]:
    # Nothing but this test run's DDS isolation (tests/conftest.py) and a log folder: no
    # AMENT_PREFIX_PATH, PYTHONPATH or LD_LIBRARY_PATH, as for a user who never sourced ROS.
    return {'ROS_DOMAIN_ID': os.environ['ROS_DOMAIN_ID'],
            'ROS_AUTOMATIC_DISCOVERY_RANGE': os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'],
            'ROS_LOG_DIR': str(tmp_path / 'ros_log')}


def test_tf2_msgs_imports_from_the_venv_with_no_environment(tmp_path: Path) -> None:
    code = ('import tf2_msgs, tf2_msgs.msg as m\n'
            'from rclpy.type_support import check_for_type_support\n'
            'check_for_type_support(m.TFMessage); check_for_type_support(m.TF2Error)\n'
            'print(tf2_msgs.__file__); print(m.TF2Error.TRANSFORM_ERROR)')
    result = subprocess.run([str(VENV / 'bin' / 'python'), '-c', code], env=_clean_env(tmp_path),
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    module_file, transform_error = result.stdout.split()
    assert Path(module_file).is_relative_to(VENV / 'lib'), module_file
    assert transform_error == '6'  # upstream's TF2Error.TRANSFORM_ERROR


def test_tf2_msgs_is_in_the_venvs_ament_index() -> None:
    index = VENV / 'share' / 'ament_index' / 'resource_index'
    assert (index / 'packages' / 'tf2_msgs').is_file()
    interfaces = (index / 'rosidl_interfaces' / 'tf2_msgs').read_text().split()
    assert {'msg/TFMessage.msg', 'msg/TF2Error.msg'} <= set(interfaces), interfaces


@pytest.mark.parametrize('name', MESSAGES)
def test_generated_type_hashes_equal_rosbags_jazzy_store(name: str) -> None:
    # The type description the generator wrote (and compiled into the typesupport) hashes the
    # message and every type it refers to; each must be Jazzy's, so geometry_msgs too.
    description = VENV / 'share' / (name + '.json')
    hashes = {entry['type_name']: entry['hash_string']
              for entry in json.loads(description.read_text())['type_hashes']}
    assert name in hashes
    for type_name, hash_string in hashes.items():
        assert hash_string == JAZZY.hash_rihs01(type_name), type_name


def test_the_hash_on_the_wire_equals_rosbags_jazzy_store() -> None:
    # What discovery announces for a live publisher: the hash the typesupport carries.
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node
    from tf2_msgs.msg import TF2Error, TFMessage

    context = Context()
    rclpy.init(context=context)
    try:
        node = Node('type_hash_probe', context=context)
        for name, msg_type in zip(MESSAGES, [TFMessage, TF2Error], strict=True):
            topic = f'/type_hash_probe/{name.rsplit("/", 1)[1].lower()}'
            node.create_publisher(msg_type, topic, 1)
            infos = node.get_publishers_info_by_topic(topic)
            assert [str(info.topic_type_hash) for info in infos] == [JAZZY.hash_rihs01(name)]
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


PUBLISHER = textwrap.dedent("""
    import sys
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    def transform(parent, child, sec, xyz, xyzw):
        t = TransformStamped()
        t.header.stamp.sec, t.header.stamp.nanosec = sec, 123456789
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x, t.transform.translation.y, t.transform.translation.z = xyz
        q = t.transform.rotation
        q.x, q.y, q.z, q.w = xyzw
        return t

    rclpy.init()
    node = rclpy.create_node('tf_publisher')
    publisher = node.create_publisher(TFMessage, sys.argv[1], 10)
    message = TFMessage(transforms=[
        transform('base_link', 'outer_gimbal', 1700000000, (0.5, -1.25, 2.0),
                  (0.0, 0.0, 0.6, 0.8)),
        transform('outer_gimbal', 'inner_gimbal', 1700000001, (1e-9, 0.0, -3.5),
                  (0.36, 0.48, 0.0, 0.8)),
    ])
    node.create_timer(0.05, lambda: publisher.publish(message))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
""")


def test_a_tfmessage_crosses_processes(tmp_path: Path) -> None:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from tf2_msgs.msg import TFMessage

    topic = '/interfaces_test/tf'
    publisher = subprocess.Popen([str(VENV / 'bin' / 'python'), '-c', PUBLISHER, topic],
                                 env=_clean_env(tmp_path), stderr=subprocess.PIPE, text=True)
    context = Context()
    rclpy.init(context=context)
    received: list[TFMessage] = []
    try:
        node = Node('tf_subscriber', context=context)
        node.create_subscription(TFMessage, topic, received.append, 10)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        # Discovery and the child's start-up (rclpy import) take seconds on a busy machine.
        deadline = time.monotonic() + 60.0
        while not received and time.monotonic() < deadline and publisher.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        infos = node.get_publishers_info_by_topic(topic)
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        publisher.send_signal(2)
        _, err = publisher.communicate(timeout=60)
    assert received, f'no TFMessage within 60 s; publisher exit {publisher.returncode}: {err}'
    assert publisher.returncode == 0, err
    # The hash the other process announced in discovery (its node name may not be known yet).
    assert [str(i.topic_type_hash) for i in infos] == [JAZZY.hash_rihs01('tf2_msgs/msg/TFMessage')]
    got = [(t.header.stamp.sec, t.header.stamp.nanosec, t.header.frame_id, t.child_frame_id,
            t.transform.translation.x, t.transform.translation.y, t.transform.translation.z,
            t.transform.rotation.x, t.transform.rotation.y, t.transform.rotation.z,
            t.transform.rotation.w) for t in received[0].transforms]
    # CDR carries float64 bit for bit, so equality is exact.
    assert got == [
        (1700000000, 123456789, 'base_link', 'outer_gimbal', 0.5, -1.25, 2.0, 0.0, 0.0, 0.6, 0.8),
        (1700000001, 123456789, 'outer_gimbal', 'inner_gimbal', 1e-9, 0.0, -3.5, 0.36, 0.48,
         0.0, 0.8)]


def _fix_cmake_exports() -> ModuleType:
    spec = importlib.util.spec_from_file_location('fix_cmake_exports',
                                                  REPO / 'interfaces' / 'fix_cmake_exports.py')
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_cmake_export_in_the_venv_names_the_wheel_builders_paths() -> None:
    fix = _fix_cmake_exports()
    files = fix.export_files(VENV)
    # The message wheels' generator_py exports are the ones that carried them.
    assert any(p.name == 'export_geometry_msgs__rosidl_generator_pyExport.cmake' for p in files)
    assert [p for p in files if '/opt/python/' in p.read_text()] == []


def test_the_export_fix_maps_both_include_dirs_and_is_idempotent(tmp_path: Path) -> None:
    fix = _fix_cmake_exports()
    cmake = tmp_path / 'share' / 'std_msgs' / 'cmake' / 'export_std_msgs__pyExport.cmake'
    cmake.parent.mkdir(parents=True)
    cmake.write_text(
        'set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES\n'
        '  INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;'
        '/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"\n)\n')
    python_include, numpy_include = fix.include_dirs()
    assert fix.fix(tmp_path) == [cmake]
    fixed = cmake.read_text()
    assert f'"{python_include};{numpy_include}"' in fixed
    assert fix.fix(tmp_path) == []  # a second run changes nothing
    assert cmake.read_text() == fixed


def test_the_export_fix_refuses_a_builder_path_it_cannot_map(tmp_path: Path) -> None:
    fix = _fix_cmake_exports()
    cmake = tmp_path / 'share' / 'foo' / 'cmake' / 'fooExport.cmake'
    cmake.parent.mkdir(parents=True)
    text = ('set(X "/opt/python/cp311-cp311/include/python3.11")\n'
            'set(Y "/opt/python/cp311-cp311/lib")\n')
    cmake.write_text(text)
    with pytest.raises(fix.ExportPathError, match=r'fooExport\.cmake:2 names /opt/python/cp311'):
        fix.fix(tmp_path)
    assert cmake.read_text() == text  # nothing half-written
