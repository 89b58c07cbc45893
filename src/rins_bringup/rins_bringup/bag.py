"""
rosbag2 bags through the ``rosbags`` library: the only module of rins that touches it.

Bags are written as rosbag2 version 9 with the ROS 2 Jazzy type store, MCAP by default with
zstd chunk compression (what ``ros2 bag record --storage mcap`` with a compression preset
writes), so that ``ros2 bag info`` and ``ros2 bag play`` on a Jazzy install read them.
Live messages arrive CDR-serialised off the wire; batch messages are built with the same
rclpy message builders the nodes use and serialised here with rosbags (rclpy's own
``serialize_message`` in these wheels appends stray bytes that strict readers reject), many
at a time by :class:`CdrBatch`. The bag timestamp of every message is its header stamp.

A writer is a context manager and closes on any exception, so a run that fails or is
interrupted still leaves a readable bag with everything written before.
"""

from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import Stores, get_typestore

# Pinned: Stores.LATEST resolves to a newer distribution than the Jazzy nodes speak.
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)

Storage = Literal['mcap', 'sqlite3']
STORAGES: tuple[Storage, ...] = ('mcap', 'sqlite3')


_PRIMITIVE_DTYPES = {
    'double': np.float64, 'float': np.float32, 'int8': np.int8, 'uint8': np.uint8,
    'int16': np.int16, 'uint16': np.uint16, 'int32': np.int32, 'uint32': np.uint32,
    'int64': np.int64, 'uint64': np.uint64, 'octet': np.uint8, 'char': np.uint8,
    'byte': np.uint8,
}


def msgtype_of(msg: Any) -> str:
    """The rosbag2 type name of an rclpy message, e.g. ``'nav_msgs/msg/Odometry'``."""
    package = type(msg).__module__.split('.')[0]
    return f'{package}/msg/{type(msg).__name__}'


def to_rosbags(msg: Any) -> Any:
    """Convert an rclpy message to the equivalent rosbags message object, recursively."""
    fields = {}
    for name, kind in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        element = kind.split('<')[-1].rstrip('>').split('[')[0]
        if hasattr(value, 'get_fields_and_field_types'):
            fields[name] = to_rosbags(value)
        elif element in _PRIMITIVE_DTYPES and ('sequence<' in kind or '[' in kind):
            fields[name] = np.asarray(value, dtype=_PRIMITIVE_DTYPES[element])
        elif isinstance(value, list | tuple) and value and hasattr(value[0],
                                                                   'get_fields_and_field_types'):
            fields[name] = [to_rosbags(v) for v in value]
        elif isinstance(value, bytes) and len(value) == 1:
            fields[name] = value[0]
        else:
            fields[name] = value
    return TYPESTORE.types[msgtype_of(msg)](**fields)


def serialize(msg: Any) -> bytes:
    """CDR bytes of an rclpy message, exactly as they travel on the wire."""
    return bytes(TYPESTORE.serialize_cdr(to_rosbags(msg), msgtype_of(msg)))


_KINDS = {'f8': np.dtype('<f8'), 'i4': np.dtype('<i4'), 'u4': np.dtype('<u4')}


def _set_field(msg: Any, path: str, value: Any) -> None:
    *parents, last = path.split('.')
    for part in parents:
        msg = getattr(msg, part)
    if last.endswith(']'):
        name, index = last[:-1].split('[')
        values = list(getattr(msg, name))
        values[int(index)] = value
        setattr(msg, name, values)
    else:
        setattr(msg, last, value)


class CdrBatch:
    """
    Serialise many messages of one fixed layout at once, varying named numeric fields.

    Building and serialising a message in Python costs tens of microseconds and a 72 h
    batch run writes over a million. A topic's messages differ only in their numbers
    (frame ids, names and array lengths are the same in all), so the bytes are a constant
    template with numbers at fixed offsets, found once from a probe message with a sentinel
    in each field; a whole chunk is then filled with numpy.

    Parameters
    ----------
    make_template : callable returning an rclpy message with every constant part set
    fields : mapping from a short name to ``(dotted path, kind)``; kind ``'f8'`` (float64),
        ``'i4'`` (int32) or ``'u4'`` (uint32), e.g. ``{'x': ('pose.pose.position.x', 'f8')}``;
        an index selects an array element: ``'pose.covariance[0]'``.
    """

    def __init__(self, make_template: Callable[[], Any],
                 fields: Mapping[str, tuple[str, str]]) -> None:
        self._fields = dict(fields)
        template = make_template()
        self.msgtype = msgtype_of(template)
        base = serialize(template)
        self._template = np.frombuffer(base, dtype=np.uint8).copy()
        probe = make_template()
        sentinels: dict[str, Any] = {}
        for i, (name, (path, kind)) in enumerate(self._fields.items()):
            # Values no real message carries, distinct per field.
            sentinels[name] = 1.0e300 / (i + 3.0) if kind == 'f8' else 0x5A5A0000 + 37 * i
            _set_field(probe, path, sentinels[name])
        probed = serialize(probe)
        if len(probed) != len(base):
            raise ValueError('a batched field changes the message length')
        self._offsets: dict[str, int] = {}
        for name, (_, kind) in self._fields.items():
            pattern = np.array([sentinels[name]], dtype=_KINDS[kind]).tobytes()
            offset = probed.find(pattern)
            if offset < 0 or probed.find(pattern, offset + 1) >= 0:
                raise ValueError(f'field {name}: sentinel not found exactly once')
            self._offsets[name] = offset

    @property
    def message_size(self) -> int:
        """Bytes per serialised message."""
        return int(self._template.size)

    def serialize(self, count: int, **values: Any) -> NDArray[np.uint8]:
        """
        ``(count, message_size)`` bytes: row i is the message with ``values[name][i]`` set.

        Fields not given keep the template's value; a scalar is broadcast.
        """
        out = np.tile(self._template, (count, 1))
        for name, value in values.items():
            dtype = _KINDS[self._fields[name][1]]
            offset = self._offsets[name]
            column = np.ascontiguousarray(
                np.broadcast_to(np.asarray(value).astype(dtype), (count,)))
            out[:, offset:offset + dtype.itemsize] = column.view(np.uint8).reshape(
                count, dtype.itemsize)
        return out


class BagWriter:
    """
    Write a rosbag2 bag at ``path`` (a new directory).

    Parameters
    ----------
    path : directory to create; must not exist
    storage : 'mcap' (default) or 'sqlite3'
    compress : zstd chunk compression (MCAP only)
    """

    def __init__(self, path: str | Path, *, storage: Storage = 'mcap',
                 compress: bool = True) -> None:
        if storage not in STORAGES:
            raise ValueError(f'storage = {storage!r}: allowed: mcap, sqlite3')
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self.path = Path(path)
        self._writer = Writer(self.path, version=9, storage_plugin=plugin)
        if compress and storage == 'mcap':
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, Connection] = {}
        self._closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` with its type, e.g. ``'nav_msgs/msg/Odometry'``."""
        if topic in self._connections:
            return
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE)

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write one serialised message with bag time ``stamp_ns``."""
        self._writer.write(self._connections[topic], int(stamp_ns), data)

    def write_rows(self, topic: str, stamps_ns: Sequence[int] | NDArray[np.int64],
                   rows: NDArray[np.uint8]) -> None:
        """Write serialised messages, one per row of ``rows``, at ``stamps_ns``."""
        connection = self._connections[topic]
        write = self._writer.write
        for stamp, row in zip(np.asarray(stamps_ns).tolist(), rows, strict=True):
            write(connection, stamp, row.data)

    def close(self) -> None:
        """Finish the bag (index, summary, metadata.yaml); safe to call twice."""
        if not self._closed:
            self._closed = True
            self._writer.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


def read_bag(path: str | Path, topics: Sequence[str] | None = None
             ) -> Iterator[tuple[str, str, int, Any]]:
    """
    Messages of a bag in time order: ``(topic, msgtype, bag_time_ns, message)``.

    Messages are deserialised with the Jazzy type store (rosbags message classes).
    """
    with Reader(Path(path)) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, stamp, raw in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, stamp, TYPESTORE.deserialize_cdr(
                raw, connection.msgtype)


def read_raw(path: str | Path, topics: Sequence[str] | None = None
             ) -> Iterator[tuple[str, str, int, bytes]]:
    """Like :func:`read_bag` but yielding the serialised bytes (for replay)."""
    with Reader(Path(path)) as reader:
        connections = [c for c in reader.connections if topics is None or c.topic in topics]
        for connection, stamp, raw in reader.messages(connections=connections):
            yield connection.topic, connection.msgtype, stamp, bytes(raw)


def bag_topics(path: str | Path) -> dict[str, tuple[str, int]]:
    """Topic -> (msgtype, message count) of a bag."""
    with Reader(Path(path)) as reader:
        return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
