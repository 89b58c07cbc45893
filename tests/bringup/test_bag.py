"""Bags written by rins read back with rosbags: types, stamps and contents."""

from pathlib import Path

import pytest
from sensor_msgs.msg import JointState

from rins_bringup.bag import BagWriter, bag_topics, read_bag, serialize


def joint_state(stamp_ns: int, alpha: float) -> bytes:
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
    msg.name = ['outer', 'inner']
    msg.position = [alpha, -alpha]
    return serialize(msg)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_roundtrip(tmp_path: Path, storage: str) -> None:
    path = tmp_path / 'bag'
    stamps = [k * 10_000_000 for k in range(1, 201)]
    with BagWriter(path, storage=storage) as bag:  # type: ignore[arg-type]
        bag.add_topic('/turntable/joint_states', 'sensor_msgs/msg/JointState')
        for k, stamp in enumerate(stamps):
            bag.write('/turntable/joint_states', stamp, joint_state(stamp, 0.001 * k))
    assert (path / 'metadata.yaml').exists()
    assert bag_topics(path) == {'/turntable/joint_states': ('sensor_msgs/msg/JointState', 200)}
    messages = list(read_bag(path))
    assert [m[2] for m in messages] == stamps
    for k, (_, msgtype, stamp, msg) in enumerate(messages):
        assert msgtype == 'sensor_msgs/msg/JointState'
        assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == stamp
        assert list(msg.position) == [0.001 * k, -0.001 * k]


def test_exception_inside_the_writer_still_leaves_a_readable_bag(tmp_path: Path) -> None:
    path = tmp_path / 'bag'
    with pytest.raises(RuntimeError, match='simulated failure'):
        with BagWriter(path) as bag:
            bag.add_topic('/turntable/joint_states', 'sensor_msgs/msg/JointState')
            for k in range(1, 51):
                bag.write('/turntable/joint_states', k, joint_state(k, 0.0))
            raise RuntimeError('simulated failure')
    assert len(list(read_bag(path))) == 50
