"""Batch CDR rows equal the one-message serialisation, and rosbags reads them back."""

from pathlib import Path

from nav_msgs.msg import Odometry
import numpy as np

from rins_bringup.bag import TYPESTORE, CdrBatch, serialize
from rins_bringup.mcap import Channel, McapFileWriter, Schema


def odometry(sec: int, nanosec: int, x: float, qw: float, cov0: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.child_frame_id = 'base_link'
    msg.header.stamp.sec = sec
    msg.header.stamp.nanosec = nanosec
    msg.pose.pose.position.x = x
    msg.pose.pose.orientation.w = qw
    cov = [0.0] * 36
    cov[0] = cov0
    msg.pose.covariance = cov
    msg.twist.twist.linear.y = 0.25  # a constant part of the template
    return msg


FIELDS = {
    'sec': ('header.stamp.sec', 'i4'), 'nanosec': ('header.stamp.nanosec', 'u4'),
    'x': ('pose.pose.position.x', 'f8'), 'qw': ('pose.pose.orientation.w', 'f8'),
    'cov0': ('pose.covariance[0]', 'f8'),
}


def test_batch_rows_equal_single_serialization_and_deserialize() -> None:
    batch = CdrBatch(lambda: odometry(0, 0, 0.0, 1.0, -1.0), FIELDS)
    rng = np.random.default_rng(5)
    n = 50
    sec = rng.integers(0, 2**31 - 1, n)
    nanosec = rng.integers(0, 10**9, n)
    x, qw, cov0 = rng.normal(size=(3, n)) * 1e3
    rows = batch.serialize(n, sec=sec, nanosec=nanosec, x=x, qw=qw, cov0=cov0)
    assert rows.shape == (n, batch.message_size)
    for i in range(n):
        msg = odometry(int(sec[i]), int(nanosec[i]), float(x[i]), float(qw[i]), float(cov0[i]))
        assert rows[i].tobytes() == serialize(msg)
        back = TYPESTORE.deserialize_cdr(rows[i].tobytes(), 'nav_msgs/msg/Odometry')
        assert back.header.stamp.sec == sec[i] and back.header.stamp.nanosec == nanosec[i]
        assert back.pose.pose.position.x == x[i] and back.pose.covariance[0] == cov0[i]
        assert back.twist.twist.linear.y == 0.25 and back.child_frame_id == 'base_link'


def test_scalar_is_broadcast_and_other_fields_keep_the_template() -> None:
    batch = CdrBatch(lambda: odometry(0, 0, 0.0, 1.0, -1.0), FIELDS)
    rows = batch.serialize(3, x=2.5)
    assert all(r.tobytes() == serialize(odometry(0, 0, 2.5, 1.0, -1.0)) for r in rows)


def test_records_built_in_the_chunk_equal_rosbags_messages_written_as_rows(
        tmp_path: Path) -> None:
    """
    ``write_template_rows`` (template and numbers, compiled into the chunk) writes the file
    that ``write_rows`` of rosbags' serialisation of each message writes, across chunk
    boundaries (a 4 KiB chunk holds 5 of these messages) and after a single message.
    """
    batch = CdrBatch(lambda: odometry(0, 0, 0.0, 1.0, -1.0), FIELDS)
    rng = np.random.default_rng(7)
    n = 23
    sec = rng.integers(-2**31, 2**31 - 1, n)  # negative: the int32's two's complement
    nanosec = rng.integers(0, 2**32 - 1, n)
    x, qw, cov0 = rng.normal(size=(3, n)) * 1e3
    stamps = np.arange(n, dtype=np.int64) * 10_000_000 + 5
    first = serialize(odometry(1, 2, 3.0, 4.0, 5.0))
    files = {}
    for way in ('template', 'single'):
        writer = McapFileWriter(tmp_path / f'{way}.mcap', library='test', chunk_size=4096)
        writer.add_schema(Schema(1, 'nav_msgs/msg/Odometry', 'ros2msg', b''))
        writer.add_channel(Channel(1, 1, '/odom', 'cdr', {}))
        writer.write(1, 0, first)
        if way == 'template':
            writer.write_template_rows(1, stamps, batch.template, batch.fields(
                n, sec=sec, nanosec=nanosec, x=x, qw=qw, cov0=cov0))
        else:
            rows = np.array([np.frombuffer(serialize(odometry(
                int(sec[i]), int(nanosec[i]), float(x[i]), float(qw[i]), float(cov0[i]))),
                dtype=np.uint8) for i in range(n)])
            writer.write_rows(1, stamps, rows)
        writer.close()
        files[way] = (tmp_path / f'{way}.mcap').read_bytes()
    assert files['template'] == files['single']
    # 24 messages of 755 bytes in 4 KiB chunks: at least 5 chunks, so the split is exercised.
    assert files['template'].count(b'zstd') >= 5
