"""
Serialised messages of a fixed layout, filled with numbers without building a message each.

A topic's messages differ only in their numbers (frame ids, names and array lengths are the
same in all), so their CDR bytes are a constant template with numbers at fixed offsets,
found once from a probe message with a sentinel in each field. One message is then a copy
of the template with its numbers packed in (:meth:`CdrTemplate.pack`, for a node
publishing sample by sample: rclpy publishes bytes as they are, without converting and
serialising a Python message), and many are a numpy array filled column by column
(:meth:`CdrTemplate.rows`, for the batch bags) by a compiled kernel (:func:`fill_rows`), or
written by it straight into a bag's chunk (:meth:`CdrTemplate.fields` gives it the numbers).

The serialiser is given: the live nodes use :func:`serialize_wire` (rclpy's, as the
messages travel), the bags :func:`rins_bringup.bag.serialize` (rosbags').
"""

from collections.abc import Callable, Mapping
import struct
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from rins_core._jit import jit

KINDS: dict[str, np.dtype[Any]] = {
    'f8': np.dtype('<f8'), 'i4': np.dtype('<i4'), 'u4': np.dtype('<u4')}
"""Field kinds: float64, int32 (a stamp's sec) and uint32 (its nanosec), little-endian."""

_STRUCT = {'f8': struct.Struct('<d'), 'i4': struct.Struct('<i'), 'u4': struct.Struct('<I')}


_FORMATS = {'boolean': '?', 'octet': 'B', 'char': 'B', 'uint8': 'B', 'int8': 'b',
            'uint16': 'H', 'int16': 'h', 'uint32': 'I', 'int32': 'i', 'uint64': 'Q',
            'int64': 'q', 'float': 'f', 'double': 'd'}
"""struct codes of the ROS 2 primitive types (rosidl names)."""

ENCAPSULATION = b'\x00\x01\x00\x00'
"""CDR little-endian, as every ROS 2 message travels and is recorded."""


class _CdrWriter:
    """Little-endian CDR: each primitive aligned to its size (at most 8) within the payload."""

    def __init__(self) -> None:
        self.data = bytearray(ENCAPSULATION)

    def align(self, size: int) -> None:
        # Alignment counts from the end of the 4-byte encapsulation header.
        self.data += bytes(-(len(self.data) - 4) % size)

    def primitive(self, typename: str, value: Any) -> None:
        code = _FORMATS[typename]
        size = struct.calcsize(code)
        self.align(size)
        if isinstance(value, bytes):  # octet and byte fields hold bytes of length 1
            value = value[0]
        self.data += struct.pack('<' + code, value)

    def string(self, text: str) -> None:
        raw = text.encode('utf-8') + b'\x00'
        self.primitive('uint32', len(raw))
        self.data += raw

    def message(self, msg: Any) -> None:
        for name, slot in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES, strict=True):
            self.value(slot, getattr(msg, name))

    def value(self, slot: Any, value: Any) -> None:
        from rosidl_parser.definition import (
            AbstractNestedType,
            AbstractSequence,
            AbstractString,
            BasicType,
        )

        if isinstance(slot, AbstractNestedType):
            items = list(value)
            if isinstance(slot, AbstractSequence):
                self.primitive('uint32', len(items))
            for item in items:
                self.value(slot.value_type, item)
        elif isinstance(slot, BasicType):
            self.primitive(slot.typename, value)
        elif isinstance(slot, AbstractString):
            self.string(value)
        else:  # a nested message
            self.message(value)


def serialize_wire(msg: Any) -> bytes:
    """
    CDR bytes of an rclpy message as they travel between nodes and are recorded.

    Written here from the message's own type description rather than by rclpy's
    ``serialize_message``, which leaves its alignment padding and a tail after a trailing
    empty sequence (``JointState.effort``) with whatever its buffer held: a template made
    from those bytes would carry them into every message. These are the bytes rosbags
    writes (see the tests).
    """
    writer = _CdrWriter()
    writer.message(msg)
    return bytes(writer.data)


def _set_field(msg: Any, path: str, value: Any) -> None:
    """Set ``msg.<path>`` (dotted, with ``name[i]`` elements) to ``value``."""
    *parents, last = path.split('.')
    for part in parents:
        if part.endswith(']'):
            name, index = part[:-1].split('[')
            msg = getattr(msg, name)[int(index)]
        else:
            msg = getattr(msg, part)
    if last.endswith(']'):
        name, index = last[:-1].split('[')
        values = list(getattr(msg, name))
        values[int(index)] = value
        setattr(msg, name, values)
    else:
        setattr(msg, last, value)


class CdrFields(NamedTuple):
    """
    The numbers of many messages as :func:`fill_rows` writes them into the template.

    Attributes
    ----------
    offsets : (F,) int64, byte offset of each field in a message
    sizes : (F,) int64, its size in bytes (8 or 4)
    bits : (F, count) uint64, the field's little-endian bytes of each message, as an integer
        (a float64's bit pattern; an int32 or uint32 in the low 4 bytes)
    """

    offsets: NDArray[np.int64]
    sizes: NDArray[np.int64]
    bits: NDArray[np.uint64]


@jit
def fill_rows(out: NDArray[np.uint8], template: NDArray[np.uint8], offsets: NDArray[np.int64],
              sizes: NDArray[np.int64], bits: NDArray[np.uint64]) -> None:
    """
    Fill each row of ``out`` with the template and the numbers of its message.

    Row i (its first ``len(template)`` columns) is the template with field f's ``sizes[f]``
    low bytes of ``bits[f, i]`` at ``offsets[f]`` (little-endian).

    ``out`` may be a strided view (the data part of a bag chunk's records): one pass over
    the bytes, no Python per message.
    """
    size = template.shape[0]
    for i in range(out.shape[0]):
        for j in range(size):
            out[i, j] = template[j]
        for f in range(offsets.shape[0]):
            value = bits[f, i]
            at = offsets[f]
            for b in range(sizes[f]):
                out[i, at + b] = np.uint8((value >> np.uint64(8 * b)) & np.uint64(0xFF))


class CdrTemplate:
    """
    Serialise messages of one fixed layout, varying named numeric fields.

    Parameters
    ----------
    make_template : callable returning a message with every constant part set (called
        twice: the template, and the probe that locates the fields)
    fields : mapping from a short name to ``(dotted path, kind)``; kind ``'f8'`` (float64),
        ``'i4'`` (int32) or ``'u4'`` (uint32), e.g. ``{'x': ('pose.pose.position.x', 'f8')}``;
        an index selects an array element: ``'pose.covariance[0]'``.
    serialize : message -> CDR bytes (:func:`serialize_wire` by default)

    Raises
    ------
    ValueError
        If a field changes the message length or its sentinel is not found exactly once.
    """

    def __init__(self, make_template: Callable[[], Any], fields: Mapping[str, tuple[str, str]],
                 *, serialize: Callable[[Any], bytes] = serialize_wire) -> None:
        self._fields = dict(fields)
        template = make_template()
        base = serialize(template)
        self._bytes = bytes(base)
        self._template = np.frombuffer(self._bytes, dtype=np.uint8).copy()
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
            pattern = np.array([sentinels[name]], dtype=KINDS[kind]).tobytes()
            offset = probed.find(pattern)
            if offset < 0 or probed.find(pattern, offset + 1) >= 0:
                raise ValueError(f'field {name}: sentinel not found exactly once')
            self._offsets[name] = offset
        self._packers = {name: (_STRUCT[kind].pack_into, self._offsets[name])
                         for name, (_, kind) in self._fields.items()}

    @property
    def message_size(self) -> int:
        """Bytes per serialised message."""
        return len(self._bytes)

    def pack(self, **values: float) -> bytes:
        """One message's bytes with ``values[name]`` set; fields not given keep the template's."""
        buffer = bytearray(self._bytes)
        packers = self._packers
        for name, value in values.items():
            pack_into, offset = packers[name]
            pack_into(buffer, offset, value)
        return bytes(buffer)

    @property
    def template(self) -> NDArray[np.uint8]:
        """The template's bytes (every message's constant part)."""
        return self._template

    def fields(self, count: int, **values: Any) -> CdrFields:
        """
        The numbers of ``count`` messages for :func:`fill_rows`.

        ``values[name][i]`` is message i's; a scalar is broadcast, fields not given keep the
        template's value.
        """
        names = list(values)
        bits = np.empty((len(names), count), dtype=np.uint64)
        sizes = np.empty(len(names), dtype=np.int64)
        offsets = np.empty(len(names), dtype=np.int64)
        for f, name in enumerate(names):
            dtype = KINDS[self._fields[name][1]]
            # Cast as astype does (a float64 column is used as it is, without a copy).
            column = np.asarray(values[name]).astype(dtype, copy=False)
            # The field's bytes as an integer: a float's bit pattern, an integer's (low 4
            # bytes of the 64 for the 4-byte kinds: two's complement, as the cast wraps);
            # a scalar is broadcast by the assignment.
            bits[f] = column.view(np.uint64) if dtype.itemsize == 8 else column
            sizes[f] = dtype.itemsize
            offsets[f] = self._offsets[name]
        return CdrFields(offsets, sizes, bits)

    def rows(self, count: int, **values: Any) -> NDArray[np.uint8]:
        """
        ``(count, message_size)`` bytes: row i is the message with ``values[name][i]`` set.

        Fields not given keep the template's value; a scalar is broadcast.
        """
        out = np.empty((count, self.message_size), dtype=np.uint8)
        fill_rows(out, self._template, *self.fields(count, **values))
        return out


# The layouts of the rins topics: which numbers vary between the messages of a topic.
STAMP_FIELDS = {'sec': ('header.stamp.sec', 'i4'), 'nanosec': ('header.stamp.nanosec', 'u4')}
"""A ``std_msgs/Header`` stamp."""
_VEC = ('x', 'y', 'z')
_QUAT = ('x', 'y', 'z', 'w')
ODOMETRY_FIELDS = {
    **STAMP_FIELDS,
    **{f'p{a}': (f'pose.pose.position.{a}', 'f8') for a in _VEC},
    **{f'q{a}': (f'pose.pose.orientation.{a}', 'f8') for a in _QUAT},
    **{f'v{a}': (f'twist.twist.linear.{a}', 'f8') for a in _VEC},
    **{f'w{a}': (f'twist.twist.angular.{a}', 'f8') for a in _VEC},
}
"""``nav_msgs/Odometry``: pose (p, q) and twist (v, w); covariances constant."""
FIX_FIELDS = {**STAMP_FIELDS, 'lat': ('latitude', 'f8'), 'lon': ('longitude', 'f8'),
              'alt': ('altitude', 'f8')}
"""``sensor_msgs/NavSatFix``: degrees and metres; status and covariance constant."""
JOINT_FIELDS = {**STAMP_FIELDS, 'alpha': ('position[0]', 'f8'), 'beta': ('position[1]', 'f8'),
                'alpha_rate': ('velocity[0]', 'f8'), 'beta_rate': ('velocity[1]', 'f8')}
"""``sensor_msgs/JointState`` of the turntable (outer, inner)."""
IMU_FIELDS = {**STAMP_FIELDS, **{f'w{a}': (f'angular_velocity.{a}', 'f8') for a in _VEC},
              **{f'a{a}': (f'linear_acceleration.{a}', 'f8') for a in _VEC}}
"""``sensor_msgs/Imu`` without orientation (/imu/data_raw); covariances constant."""
IMU_DATA_FIELDS = {**IMU_FIELDS, **{f'q{a}': (f'orientation.{a}', 'f8') for a in _QUAT}}
"""``sensor_msgs/Imu`` with orientation (imu/data); covariances constant."""
CLOCK_FIELDS = {'sec': ('clock.sec', 'i4'), 'nanosec': ('clock.nanosec', 'u4')}
"""``rosgraph_msgs/Clock``."""


def tf_fields(count: int, *, translated: tuple[int, ...] = ()) -> dict[str, tuple[str, str]]:
    """
    ``tf2_msgs/TFMessage`` of ``count`` transforms, translated ones in ``translated``.

    Per transform ``i`` its stamp (``sec{i}``, ``nanosec{i}``) and rotation (``q{i}x`` ..
    ``q{i}w``), and for those in ``translated`` the translation (``p{i}x`` ..).
    """
    fields: dict[str, tuple[str, str]] = {}
    for i in range(count):
        fields[f'sec{i}'] = (f'transforms[{i}].header.stamp.sec', 'i4')
        fields[f'nanosec{i}'] = (f'transforms[{i}].header.stamp.nanosec', 'u4')
        fields.update({f'q{i}{a}': (f'transforms[{i}].transform.rotation.{a}', 'f8')
                       for a in _QUAT})
        if i in translated:
            fields.update({f'p{i}{a}': (f'transforms[{i}].transform.translation.{a}', 'f8')
                           for a in _VEC})
    return fields


def stamp_columns(stamps_ns: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """``(sec, nanosec)`` of integer-nanosecond stamps (>= 0)."""
    sec, nanosec = np.divmod(np.asarray(stamps_ns, dtype=np.int64), 1_000_000_000)
    return sec, nanosec


# The reader side: the numbers of a received message straight from its CDR bytes (a raw
# subscription), without rclpy building a Python message of it.

_U32 = struct.Struct('<I')
_STAMP = struct.Struct('<iI')
_IMU_BODY = struct.Struct('<37d')  # orientation 4, its covariance 9, then (3 + 9) twice


class CdrError(ValueError):
    """Bytes that are not a little-endian CDR message of the expected type."""


def stamp_ns(data: bytes, offset: int = 4) -> int:
    """
    The stamp (ns) of a serialised message whose ``builtin_interfaces/Time`` is at ``offset``.

    At 4, right after the encapsulation header, for a message that begins with a Header or
    a Time (the recorder also reads the first transform's at 8 of a ``tf2_msgs/TFMessage``).
    """
    sec, nanosec = _STAMP.unpack_from(data, offset)
    return int(sec) * 1_000_000_000 + int(nanosec)


def _check_encapsulation(data: bytes, what: str) -> None:
    if len(data) < 16 or data[:2] != ENCAPSULATION[:2]:
        raise CdrError(f'{what}: {len(data)} bytes starting {data[:4].hex()}: not a '
                       'little-endian CDR message')


def _string_end(data: bytes, offset: int, what: str) -> int:
    """The offset after the CDR string whose length field is at ``offset``."""
    (length,) = _U32.unpack_from(data, offset)
    end = offset + 4 + length
    if length == 0 or end > len(data):
        raise CdrError(f'{what}: a string of {length} bytes at byte {offset} of '
                       f'{len(data)}')
    return end


def _aligned(offset: int, size: int) -> int:
    # Alignment counts from the end of the 4-byte encapsulation header.
    return offset + (-(offset - 4) % size)


class ImuReading(NamedTuple):
    """The numbers of a ``sensor_msgs/Imu``: stamp (ns) and the 37 float64 of its body."""

    stamp_ns: int
    orientation: tuple[float, float, float, float]
    orientation_covariance: tuple[float, ...]
    angular_velocity: tuple[float, float, float]
    angular_velocity_covariance: tuple[float, ...]
    linear_acceleration: tuple[float, float, float]
    linear_acceleration_covariance: tuple[float, ...]


def read_imu(data: bytes) -> ImuReading:
    """
    A ``sensor_msgs/Imu`` from its CDR bytes (as a raw subscription receives them).

    Raises
    ------
    CdrError
        If the bytes are not a little-endian CDR message of that layout.
    """
    _check_encapsulation(data, 'sensor_msgs/Imu')
    stamp = stamp_ns(data)
    offset = _aligned(_string_end(data, 12, 'sensor_msgs/Imu frame_id'), 8)
    if offset + _IMU_BODY.size > len(data):
        raise CdrError(f'sensor_msgs/Imu: {len(data)} bytes, {offset + _IMU_BODY.size} '
                       'needed')
    v = _IMU_BODY.unpack_from(data, offset)
    return ImuReading(stamp, v[0:4], v[4:13], v[13:16],  # type: ignore[arg-type]
                      v[16:25], v[25:28], v[28:37])  # type: ignore[arg-type]


class JointReading(NamedTuple):
    """The numbers of a ``sensor_msgs/JointState``: stamp (ns), names, values per joint."""

    stamp_ns: int
    name: list[str]
    position: tuple[float, ...]
    velocity: tuple[float, ...]


def read_joint_state(data: bytes) -> JointReading:
    """
    A ``sensor_msgs/JointState`` from its CDR bytes (as a raw subscription receives them).

    ``effort`` is not read (nothing here uses it). Fast CDR pads before an empty float64
    sequence and rosbags does not, so what follows an empty sequence is read only when
    the two agree: an empty ``position`` gives an empty ``velocity``.

    Raises
    ------
    CdrError
        If the bytes are not a little-endian CDR message of that layout.
    """
    what = 'sensor_msgs/JointState'
    _check_encapsulation(data, what)
    try:
        stamp = stamp_ns(data)
        offset = _aligned(_string_end(data, 12, what + ' frame_id'), 4)
        (count,) = _U32.unpack_from(data, offset)
        offset += 4
        names = []
        for _ in range(count):
            end = _string_end(data, offset, what + ' name')
            names.append(data[offset + 4:end - 1].decode('utf-8'))
            offset = _aligned(end, 4)
        sequences: list[tuple[float, ...]] = []
        for _ in range(2):  # position, velocity
            (length,) = _U32.unpack_from(data, offset)
            if length == 0:
                break
            offset = _aligned(offset + 4, 8)
            if offset + 8 * length > len(data):
                raise CdrError(f'{what}: a sequence of {length} float64 at byte {offset} '
                               f'of {len(data)}')
            sequences.append(struct.unpack_from(f'<{length}d', data, offset))
            offset += 8 * length
    except (struct.error, UnicodeDecodeError) as exc:
        raise CdrError(f'{what}: {len(data)} bytes that do not parse: {exc}') from exc
    sequences += [()] * (2 - len(sequences))
    return JointReading(stamp, names, sequences[0], sequences[1])
