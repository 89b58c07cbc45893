"""
MCAP files: a chunked, indexed writer and the recovery of a file whose writer died.

The format is the MCAP specification (https://mcap.dev/spec), profile ``ros2``, as rosbag2's
MCAP storage writes it: schemas ``ros2msg``, messages ``cdr``, zstd-compressed chunks each
followed by its message indexes, and a summary (schemas, channels, chunk indexes,
statistics, summary offsets) before the footer. Bags are read back by rosbags.

Why rins writes MCAP itself rather than through rosbags' writer: a recorder must bound what
a crash loses, so a chunk is closed and handed to the operating system after a bounded
amount of data or time (rosbags keeps a whole MiB in memory); a bag may be split into
several files; a batch run writes whole arrays of fixed-layout messages at once; and a file
cut short (``kill -9``, a full disk) is recovered up to its last complete chunk by
:func:`recover`.

Nothing here knows ROS message types: the caller passes schema texts and hashes (see
:mod:`rins_bringup.bag`).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
import io
import os
from pathlib import Path
import struct
from typing import BinaryIO
import zlib

try:  # the standard library's from Python 3.14 on
    from compression import zstd  # type: ignore[import-not-found]
except ImportError:
    from backports import zstd
import numpy as np
from numpy.typing import NDArray

from rins_core._jit import jit
from rins_ros.cdr import CdrFields, fill_rows

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'

OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

_U16 = struct.Struct('<H')
_U32 = struct.Struct('<I')
_U64 = struct.Struct('<Q')
_RECORD = struct.Struct('<BQ')
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')  # opcode, length, channel, sequence, log, publish
MESSAGE_OVERHEAD = _MESSAGE_HEAD.size
"""Bytes of a message record before its data (31)."""

ZSTD_LEVEL = 2
"""Chunk compression level. On a default batch bag's chunks (1 MiB of CDR each) level 2 took
0.85 ms/MiB against level 1's 0.82 and compressed 12.8:1 against 10.3:1: bags 20 % smaller
for 4 % more zstd time (about 0.4 ns per IMU sample). Level 3 was slower for the same ratio,
5 four times slower for 14:1, -3 30 % faster for 9.2:1 (``scripts/zstd_levels.py``)."""


@jit
def _fill_heads(records: NDArray[np.uint8], channel: int, length: int,
                log_times: NDArray[np.int64]) -> None:
    """The message record heads (``_MESSAGE_HEAD``, sequence 0, publish = log time)."""
    for i in range(records.shape[0]):
        records[i, 0] = OP_MESSAGE
        time = np.uint64(log_times[i])
        for b in range(8):
            shift = np.uint64(8 * b)
            records[i, 1 + b] = np.uint8((np.uint64(length) >> shift) & np.uint64(0xFF))
            records[i, 15 + b] = np.uint8((time >> shift) & np.uint64(0xFF))
            records[i, 23 + b] = np.uint8((time >> shift) & np.uint64(0xFF))
        records[i, 9] = np.uint8(channel & 0xFF)
        records[i, 10] = np.uint8((channel >> 8) & 0xFF)
        for b in range(4):
            records[i, 11 + b] = 0


class McapError(Exception):
    """A file that is not MCAP, or not recoverable."""


def _string(text: str) -> bytes:
    data = text.encode('utf-8')
    return _U32.pack(len(data)) + data


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD.pack(opcode, len(body)) + body


def _record_head(opcode: int, length: int) -> bytes:
    return _RECORD.pack(opcode, length)


def _string_map(values: Mapping[str, str]) -> bytes:
    body = b''.join(_string(k) + _string(v) for k, v in values.items())
    return _U32.pack(len(body)) + body


@dataclass(frozen=True)
class Schema:
    """An MCAP schema: a message type and its definition (``ros2msg`` text)."""

    id: int
    name: str
    encoding: str
    data: bytes

    def record(self) -> bytes:
        return _record(OP_SCHEMA, _U16.pack(self.id) + _string(self.name)
                       + _string(self.encoding) + _U32.pack(len(self.data)) + self.data)


@dataclass(frozen=True)
class Channel:
    """An MCAP channel: a topic, its schema and its metadata (QoS, type hash)."""

    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: Mapping[str, str]

    def record(self) -> bytes:
        return _record(OP_CHANNEL, _U16.pack(self.id) + _U16.pack(self.schema_id)
                       + _string(self.topic) + _string(self.message_encoding)
                       + _string_map(self.metadata))


@dataclass
class _ChunkIndex:
    start_time: int
    end_time: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compression: str
    compressed_size: int
    uncompressed_size: int

    def record(self) -> bytes:
        offsets = b''.join(_U16.pack(c) + _U64.pack(o) for c, o in self.index_offsets.items())
        return _record(OP_CHUNK_INDEX, _U64.pack(self.start_time) + _U64.pack(self.end_time)
                       + _U64.pack(self.offset) + _U64.pack(self.length)
                       + _U32.pack(len(offsets)) + offsets + _U64.pack(self.index_length)
                       + _string(self.compression) + _U64.pack(self.compressed_size)
                       + _U64.pack(self.uncompressed_size))


@dataclass
class _Stats:
    message_count: int = 0
    start_time: int = 2**63 - 1
    end_time: int = 0
    channel_counts: dict[int, int] = field(default_factory=dict)

    def add(self, channel: int, count: int, first: int, last: int) -> None:
        self.message_count += count
        self.channel_counts[channel] = self.channel_counts.get(channel, 0) + count
        self.start_time = min(self.start_time, first)
        self.end_time = max(self.end_time, last)


def _summary(schemas: list[Schema], channels: list[Channel], chunks: list[_ChunkIndex],
             stats: _Stats, summary_start: int, metadata_index: bytes) -> bytes:
    """Summary section and footer, for a data section that ends at ``summary_start``."""
    out = io.BytesIO()
    groups: list[tuple[int, int, int]] = []

    def group(opcode: int, records: list[bytes]) -> None:
        if records:
            start = summary_start + out.tell()
            for r in records:
                out.write(r)
            groups.append((opcode, start, summary_start + out.tell() - start))

    group(OP_SCHEMA, [s.record() for s in schemas])
    group(OP_CHANNEL, [c.record() for c in channels])
    group(OP_CHUNK_INDEX, [c.record() for c in chunks])
    group(OP_METADATA_INDEX, [metadata_index] if metadata_index else [])
    counts = b''.join(_U16.pack(c) + _U64.pack(n) for c, n in sorted(stats.channel_counts.items()))
    empty = stats.message_count == 0
    group(OP_STATISTICS, [_record(OP_STATISTICS, _U64.pack(stats.message_count)
                                  + _U16.pack(len(schemas)) + _U32.pack(len(channels))
                                  + _U32.pack(0) + _U32.pack(1 if metadata_index else 0)
                                  + _U32.pack(len(chunks))
                                  + _U64.pack(0 if empty else stats.start_time)
                                  + _U64.pack(0 if empty else stats.end_time)
                                  + _U32.pack(len(counts)) + counts)])
    offsets_start = summary_start + out.tell()
    for opcode, start, length in groups:
        out.write(_record(OP_SUMMARY_OFFSET, bytes([opcode]) + _U64.pack(start)
                          + _U64.pack(length)))
    out.write(_record(OP_FOOTER, _U64.pack(summary_start) + _U64.pack(offsets_start)
                      + _U32.pack(0)))
    out.write(MAGIC)
    return out.getvalue()


class McapFileWriter:
    """
    One MCAP file, written chunk by chunk.

    Parameters
    ----------
    path : the file to create (must not exist)
    library : the writing library's name, for the header
    chunk_size : a chunk is closed once it holds this many bytes (uncompressed)
    compress : zstd-compress the chunks

    A chunk is written to the file (and flushed to the operating system) when it is full or
    when :meth:`flush` is called, so a process killed at any moment leaves every earlier
    chunk intact for :func:`recover`.
    """

    def __init__(self, path: str | Path, *, library: str, chunk_size: int = 1 << 20,
                 compress: bool = True) -> None:
        self.path = Path(path)
        self._file: BinaryIO = self.path.open('xb')
        self._file.write(MAGIC)
        self._file.write(_record(OP_HEADER, _string(PROFILE) + _string(library)))
        self._chunk_size = chunk_size
        self._compression = 'zstd' if compress else ''
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._pending_definitions: list[bytes] = []
        self._chunks: list[_ChunkIndex] = []
        self._stats = _Stats()
        # The open chunk's records, built in place (no copy until zstd reads them).
        self._data = np.empty(2 * chunk_size + (1 << 16), dtype=np.uint8)
        self._view = self._data.data
        self._used = 0
        self._index: dict[int, list[NDArray[np.uint64]]] = {}
        self._chunk_start = 2**63 - 1
        self._chunk_end = 0
        self._closed = False

    @property
    def size(self) -> int:
        """Bytes written to the file so far plus the open chunk (uncompressed)."""
        return self._file.tell() + self._used

    @property
    def message_count(self) -> int:
        """Messages in the closed chunks."""
        return self._stats.message_count

    @property
    def time_span(self) -> tuple[int, int] | None:
        """(first, last) log time of the messages so far, None before any."""
        first = min(self._stats.start_time, self._chunk_start)
        last = max(self._stats.end_time, self._chunk_end)
        return None if first > last else (first, last)

    @property
    def chunk_count(self) -> int:
        """Chunks written to the file so far."""
        return len(self._chunks)

    @property
    def schema_ids(self) -> dict[str, int]:
        """Schema id per message type, of the schemas registered so far."""
        return {s.name: s.id for s in self._schemas}

    def add_schema(self, schema: Schema) -> None:
        """Register a schema (written into the next chunk, and into the summary)."""
        self._schemas.append(schema)
        self._pending_definitions.append(schema.record())

    def add_channel(self, channel: Channel) -> None:
        """Register a channel (written into the next chunk, and into the summary)."""
        self._channels.append(channel)
        self._pending_definitions.append(channel.record())

    def _reserve(self, size: int) -> int:
        """Room for ``size`` more bytes in the open chunk; its offset (opens the chunk)."""
        if self._used == 0 and self._pending_definitions:
            definitions = b''.join(self._pending_definitions)
            self._pending_definitions = []
            self._append(definitions)
        start = self._used
        if start + size > self._data.size:
            grown = np.empty(max(2 * self._data.size, start + size), dtype=np.uint8)
            grown[:start] = self._data[:start]
            self._data, self._view = grown, grown.data
        self._used = start + size
        return start

    def _append(self, data: bytes | memoryview) -> None:
        start = self._reserve(len(data))
        self._view[start:start + len(data)] = data

    def write(self, channel: int, log_time: int, data: bytes | memoryview) -> None:
        """One message."""
        if self._used == 0:
            self._reserve(0)  # the pending schemas and channels lead the chunk
        offset = self._used
        self._append(_MESSAGE_HEAD.pack(OP_MESSAGE, 22 + len(data), channel, 0, log_time,
                                        log_time))
        self._append(data)
        self._index.setdefault(channel, []).append(
            np.array([[log_time, offset]], dtype=np.uint64))
        self._chunk_start = min(self._chunk_start, log_time)
        self._chunk_end = max(self._chunk_end, log_time)
        if self._used >= self._chunk_size:
            self.flush()

    def write_rows(self, channel: int, log_times: NDArray[np.int64],
                   rows: NDArray[np.uint8]) -> None:
        """
        Many messages of one size at once: row ``i`` of ``rows`` is a message's data.

        The records are built in the chunk (compiled, no Python work per message), split
        into chunks of about ``chunk_size`` bytes.
        """
        count, size = rows.shape
        for first, last in self._pieces(count, size):
            records = self._records(channel, log_times[first:last], size)
            records[:, MESSAGE_OVERHEAD:] = rows[first:last]
            self._after_records(channel, log_times[first:last], records)

    def write_template_rows(self, channel: int, log_times: NDArray[np.int64],
                            template: NDArray[np.uint8], fields: CdrFields) -> None:
        """
        Many messages of one layout at once, built in the chunk.

        Message ``i`` is ``template`` with the numbers ``fields.bits[:, i]``
        (:meth:`rins_ros.cdr.CdrTemplate.fields`).

        The same bytes as :meth:`write_rows` of :meth:`~rins_ros.cdr.CdrTemplate.rows`,
        written into the chunk in one compiled pass.
        """
        size = template.shape[0]
        for first, last in self._pieces(log_times.shape[0], size):
            records = self._records(channel, log_times[first:last], size)
            fill_rows(records[:, MESSAGE_OVERHEAD:], template, fields.offsets, fields.sizes,
                      fields.bits[:, first:last])
            self._after_records(channel, log_times[first:last], records)

    def _pieces(self, count: int, size: int) -> list[tuple[int, int]]:
        per_chunk = max(1, self._chunk_size // (MESSAGE_OVERHEAD + size))
        return [(first, min(count, first + per_chunk)) for first in range(0, count, per_chunk)]

    def _records(self, channel: int, log_times: NDArray[np.int64], size: int
                 ) -> NDArray[np.uint8]:
        """``(count, MESSAGE_OVERHEAD + size)``: the next records in the chunk, heads filled."""
        if self._used == 0:
            self._reserve(0)
        count = log_times.shape[0]
        width = MESSAGE_OVERHEAD + size
        start = self._reserve(count * width)
        records = self._data[start:start + count * width].reshape(count, width)
        _fill_heads(records, channel, 22 + size, np.ascontiguousarray(log_times,
                                                                       dtype=np.int64))
        return records

    def _after_records(self, channel: int, log_times: NDArray[np.int64],
                       records: NDArray[np.uint8]) -> None:
        count, width = records.shape
        base = self._used - count * width
        offsets = base + np.arange(count, dtype=np.uint64) * np.uint64(width)
        self._index.setdefault(channel, []).append(
            np.stack([log_times.astype(np.uint64), offsets], axis=1))
        self._chunk_start = min(self._chunk_start, int(log_times.min()))
        self._chunk_end = max(self._chunk_end, int(log_times.max()))
        if self._used >= self._chunk_size:
            self.flush()

    def flush(self) -> None:
        """Write the open chunk (if any) and its message indexes, and hand them to the OS."""
        if self._used == 0:
            return
        body = self._view[:self._used]
        crc = zlib.crc32(body)
        compressed = zstd.compress(body, level=ZSTD_LEVEL) if self._compression else bytes(body)
        start = self._file.tell()
        self._file.write(_record_head(OP_CHUNK, 8 + 8 + 8 + 4 + 4 + len(self._compression)
                                      + 8 + len(compressed)))
        self._file.write(_U64.pack(self._chunk_start) + _U64.pack(self._chunk_end)
                         + _U64.pack(self._used) + _U32.pack(crc) + _string(self._compression)
                         + _U64.pack(len(compressed)))
        self._file.write(compressed)
        end = self._file.tell()
        index_offsets: dict[int, int] = {}
        for channel, parts in self._index.items():
            entries = np.concatenate(parts)
            # MCAP wants each index sorted by log time (stable for equal times).
            entries = entries[np.argsort(entries[:, 0], kind='stable')]
            index_offsets[channel] = self._file.tell()
            payload = entries.astype('<u8').tobytes()
            self._file.write(_record(OP_MESSAGE_INDEX, _U16.pack(channel)
                                     + _U32.pack(len(payload)) + payload))
            self._stats.add(channel, entries.shape[0], int(entries[0, 0]),
                            int(entries[-1, 0]))
        self._chunks.append(_ChunkIndex(
            self._chunk_start, self._chunk_end, start, end - start, index_offsets,
            self._file.tell() - end, self._compression, len(compressed), self._used))
        self._file.flush()
        self._used = 0
        self._index = {}
        self._chunk_start, self._chunk_end = 2**63 - 1, 0

    def close(self, *, metadata: Mapping[str, str] | None = None) -> None:
        """Write the last chunk, the ``rosbag2`` metadata record, the summary and the footer."""
        if self._closed:
            return
        self.flush()
        # Channels that never had a message still belong in the file (outside any chunk).
        for record in self._pending_definitions:
            self._file.write(record)
        self._pending_definitions = []
        metadata_index = b''
        if metadata is not None:
            offset = self._file.tell()
            record = _record(OP_METADATA, _string('rosbag2') + _string_map(metadata))
            self._file.write(record)
            metadata_index = _record(OP_METADATA_INDEX, _U64.pack(offset)
                                     + _U64.pack(len(record)) + _string('rosbag2'))
        self._file.write(_record(OP_DATA_END, _U32.pack(0)))
        self._file.write(_summary(self._schemas, self._channels, self._chunks, self._stats,
                                  self._file.tell(), metadata_index))
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()
        self._closed = True

    def abandon(self) -> None:
        """Close the file as it is (what a crash leaves), for :func:`recover` to repair."""
        if not self._closed:
            self._closed = True
            try:
                self._file.close()
            except OSError:
                pass  # what the buffer held is lost, as in a crash; recover() cuts it


@dataclass(frozen=True)
class Recovery:
    """
    What :func:`recover` found in a file.

    Attributes
    ----------
    complete : the file had its footer already (nothing was changed)
    messages : messages per topic in the complete chunks
    kept_bytes, dropped_bytes : the file's size after recovery and the incomplete tail cut
    """

    complete: bool
    messages: dict[str, int]
    kept_bytes: int
    dropped_bytes: int


def _has_footer(data: bytes) -> bool:
    return len(data) >= 8 + 9 + 20 + 8 and data[-8:] == MAGIC and data[-37] == OP_FOOTER


def recover(path: str | Path, *, metadata: Mapping[str, str] | None = None) -> Recovery:
    """
    Make a file cut short readable again, keeping every complete chunk.

    Scans the data section from the start; at the first record that is incomplete (or a
    chunk whose data does not decompress to its checksum) the file is cut, and a data end,
    a summary rebuilt from the complete chunks and a footer are appended. A file that
    already ends with a footer is left as it is.

    Raises
    ------
    McapError
        If the file does not start like an MCAP file.
    """
    path = Path(path)
    with path.open('rb') as stream:
        data = stream.read()
    if not data.startswith(MAGIC) or len(data) < 8 + 9 or data[8] != OP_HEADER:
        raise McapError(f'{path}: not an MCAP file (bad magic or no header)')
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    chunks: list[_ChunkIndex] = []
    stats = _Stats()
    complete = _has_footer(data)
    pos = 8 + 9 + _RECORD.unpack_from(data, 8)[1]
    good = pos
    while pos + 9 <= len(data):
        opcode, length = _RECORD.unpack_from(data, pos)
        end = pos + 9 + length
        if end > len(data) or opcode in (OP_DATA_END, OP_FOOTER):
            break  # an incomplete record, or the end of the data section
        body = data[pos + 9:end]
        if opcode == OP_CHUNK:
            parsed = _parse_chunk(body)
            if parsed is None:
                break
            chunk_schemas, chunk_channels, per_channel = parsed
            schemas.update(chunk_schemas)
            channels.update(chunk_channels)
            index_offsets: dict[int, int] = {}
            index_pos = end
            # Its message indexes follow; rebuild them rather than trust a cut-off tail.
            while index_pos + 9 <= len(data) and data[index_pos] == OP_MESSAGE_INDEX:
                _, index_length = _RECORD.unpack_from(data, index_pos)
                if index_pos + 9 + index_length > len(data):
                    break
                channel_id = _U16.unpack_from(data, index_pos + 9)[0]
                index_offsets[channel_id] = index_pos
                index_pos += 9 + index_length
            if set(index_offsets) != set(per_channel):
                break  # the chunk's indexes were cut short: drop it with the tail
            start_time, end_time = _U64.unpack_from(body, 0)[0], _U64.unpack_from(body, 8)[0]
            uncompressed = _U64.unpack_from(body, 16)[0]
            compression_length = _U32.unpack_from(body, 28)[0]
            compression = body[32:32 + compression_length].decode()
            compressed_size = _U64.unpack_from(body, 32 + compression_length)[0]
            chunks.append(_ChunkIndex(start_time, end_time, pos, end - pos, index_offsets,
                                      index_pos - end, compression, compressed_size,
                                      uncompressed))
            for channel_id, times in per_channel.items():
                stats.add(channel_id, len(times), min(times), max(times))
            pos = good = index_pos
            continue
        if opcode == OP_SCHEMA:
            schema = _parse_schema(body)
            schemas[schema.id] = schema
        elif opcode == OP_CHANNEL:
            channel = _parse_channel(body)
            channels[channel.id] = channel
        pos = good = end
    topics = {c.topic: 0 for c in channels.values()}
    for channel_id, count in stats.channel_counts.items():
        topics[channels[channel_id].topic] += count
    if complete:
        return Recovery(True, topics, len(data), 0)
    metadata_index = b''
    with path.open('r+b') as stream:
        stream.truncate(good)
        stream.seek(good)
        if metadata is not None:
            record = _record(OP_METADATA, _string('rosbag2') + _string_map(metadata))
            stream.write(record)
            metadata_index = _record(OP_METADATA_INDEX, _U64.pack(good)
                                     + _U64.pack(len(record)) + _string('rosbag2'))
        stream.write(_record(OP_DATA_END, _U32.pack(0)))
        stream.write(_summary(sorted(schemas.values(), key=lambda s: s.id),
                              sorted(channels.values(), key=lambda c: c.id), chunks, stats,
                              stream.tell(), metadata_index))
        stream.flush()
        os.fsync(stream.fileno())
        kept = stream.tell()
    return Recovery(False, topics, kept, len(data) - good)


def _read_string(body: bytes, pos: int) -> tuple[str, int]:
    length = _U32.unpack_from(body, pos)[0]
    return body[pos + 4:pos + 4 + length].decode('utf-8'), pos + 4 + length


def _parse_schema(body: bytes) -> Schema:
    schema_id = _U16.unpack_from(body, 0)[0]
    name, pos = _read_string(body, 2)
    encoding, pos = _read_string(body, pos)
    length = _U32.unpack_from(body, pos)[0]
    return Schema(schema_id, name, encoding, body[pos + 4:pos + 4 + length])


def _parse_channel(body: bytes) -> Channel:
    channel_id, schema_id = _U16.unpack_from(body, 0)[0], _U16.unpack_from(body, 2)[0]
    topic, pos = _read_string(body, 4)
    encoding, pos = _read_string(body, pos)
    map_length = _U32.unpack_from(body, pos)[0]
    pos += 4
    stop = pos + map_length
    metadata = {}
    while pos < stop:
        key, pos = _read_string(body, pos)
        value, pos = _read_string(body, pos)
        metadata[key] = value
    return Channel(channel_id, schema_id, topic, encoding, metadata)


def _parse_chunk(body: bytes
                 ) -> tuple[dict[int, Schema], dict[int, Channel], dict[int, list[int]]] | None:
    """The schemas, channels and message times of a chunk; None if it is damaged."""
    try:
        uncompressed_size = _U64.unpack_from(body, 16)[0]
        crc = _U32.unpack_from(body, 24)[0]
        compression, pos = _read_string(body, 28)
        size = _U64.unpack_from(body, pos)[0]
        payload = body[pos + 8:pos + 8 + size]
        if len(payload) != size:
            return None
        records = zstd.decompress(payload) if compression == 'zstd' else payload
    except (struct.error, zstd.ZstdError, UnicodeDecodeError):
        return None
    if compression not in ('', 'zstd') or len(records) != uncompressed_size or (
            crc and zlib.crc32(records) != crc):
        return None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    times: dict[int, list[int]] = {}
    pos = 0
    while pos + 9 <= len(records):
        opcode, length = _RECORD.unpack_from(records, pos)
        record = records[pos + 9:pos + 9 + length]
        if opcode == OP_MESSAGE:
            channel_id = _U16.unpack_from(record, 0)[0]
            times.setdefault(channel_id, []).append(_U64.unpack_from(record, 6)[0])
        elif opcode == OP_SCHEMA:
            schema = _parse_schema(record)
            schemas[schema.id] = schema
        elif opcode == OP_CHANNEL:
            channel = _parse_channel(record)
            channels[channel.id] = channel
        pos += 9 + length
    return schemas, channels, times
