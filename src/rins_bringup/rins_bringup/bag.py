"""
rosbag2 bags: the only module of rins that touches the ``rosbags`` library.

Bags are rosbag2 version 9 with the ROS 2 Jazzy type store, MCAP by default with zstd
chunk compression (what ``ros2 bag record --storage mcap`` with a compression preset
writes), so that ``ros2 bag info`` and ``ros2 bag play`` on a Jazzy install read them. The
MCAP files are written by :mod:`rins_bringup.mcap` (bounded loss on a crash, splitting,
whole arrays at once, recovery by :func:`reindex`); ``metadata.yaml`` and every read go
through rosbags.
Live messages arrive CDR-serialised off the wire; batch messages are built with the same
rclpy message builders the nodes use and serialised here with rosbags (rclpy's own
``serialize_message`` in these wheels appends stray bytes that strict readers reject), many
at a time by :class:`CdrBatch`. The bag timestamp of every message is its header stamp.

A writer is a context manager and closes on any exception, so a run that fails or is
interrupted still leaves a readable bag with everything written before.
"""

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
import os
from pathlib import Path
import shutil
from types import TracebackType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from rosbags.interfaces import Connection
from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from rins_bringup.mcap import Channel, McapError, McapFileWriter, Schema, recover
from rins_ros.cdr import CdrTemplate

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
    """CDR bytes of an rclpy (or rosbags) message, exactly as they travel on the wire."""
    if hasattr(msg, '__msgtype__'):  # already a rosbags message
        return bytes(TYPESTORE.serialize_cdr(msg, msg.__msgtype__))
    return bytes(TYPESTORE.serialize_cdr(to_rosbags(msg), msgtype_of(msg)))


def rosbags_message(msgtype: str, **fields: Any) -> Any:
    """A message of the Jazzy type store (for types without an rclpy package here)."""
    return TYPESTORE.types[msgtype](**fields)


class CdrBatch(CdrTemplate):
    """
    Serialise many messages of one fixed layout at once, varying named numeric fields.

    Building and serialising a message in Python costs tens of microseconds and a 72 h
    batch run writes over a million: :class:`rins_ros.cdr.CdrTemplate` with rosbags'
    serialiser fills a whole chunk with numpy instead.

    Parameters
    ----------
    make_template : callable returning an rclpy (or rosbags) message with every constant
        part set
    fields : mapping from a short name to ``(dotted path, kind)``; kind ``'f8'`` (float64),
        ``'i4'`` (int32) or ``'u4'`` (uint32), e.g. ``{'x': ('pose.pose.position.x', 'f8')}``;
        an index selects an array element: ``'pose.covariance[0]'``.
    """

    def __init__(self, make_template: Callable[[], Any],
                 fields: Mapping[str, tuple[str, str]]) -> None:
        super().__init__(make_template, fields, serialize=serialize)
        template = make_template()
        self.msgtype = getattr(template, '__msgtype__', None) or msgtype_of(template)

    def serialize(self, count: int, **values: Any) -> NDArray[np.uint8]:
        """
        ``(count, message_size)`` bytes: row i is the message with ``values[name][i]`` set.

        Fields not given keep the template's value; a scalar is broadcast.
        """
        return self.rows(count, **values)


class BagError(Exception):
    """A bag that cannot be written or read; the message names it."""


class DiskSpaceError(BagError):
    """Free space fell below the writer's limit: the bag was closed cleanly before it."""


class BagWriteError(BagError):
    """
    The file system refused a write (full, read-only, an I/O error).

    The bag is left as it was written so far; :func:`reindex` makes every complete chunk of
    it readable.
    """


DEFAULT_MIN_FREE_BYTES = 64 * 2**20
"""Free space below which a writer closes its bag (a closed bag needs little more)."""

RECORDER_CHUNK_BYTES = 256 * 2**10
"""Chunk size of a recorder: a crash loses at most the open chunk (or the last flush)."""

MCAP_LIBRARY = 'rins'
ROS_DISTRO = 'jazzy'


@dataclass
class _BagFile:
    """One closed or open file of a bag: its name, message count and time span."""

    name: str
    count: int = 0
    start: int = 2**63 - 1
    end: int = 0


def _topic_metadata(topic: str, msgtype: str) -> dict[str, Any]:
    return {'name': topic, 'type': msgtype, 'serialization_format': 'cdr',
            'offered_qos_profiles': [], 'type_description_hash': TYPESTORE.hash_rihs01(msgtype)}


def bag_metadata(*, storage: str, files: Sequence[tuple[str, int, int, int]],
                 topics: Mapping[str, tuple[str, int]]) -> dict[str, Any]:
    """
    The ``metadata.yaml`` of a bag (rosbag2 version 9, as ``ros2 bag record`` writes it).

    Parameters
    ----------
    storage : 'mcap' or 'sqlite3'
    files : (relative path, message count, first stamp, last stamp) per file, in order
    topics : topic -> (type, message count)
    """
    count = sum(f[1] for f in files)
    start = min((f[2] for f in files if f[1]), default=0)
    end = max((f[3] for f in files if f[1]), default=0)
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': storage,
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': _topic_metadata(t, msgtype), 'message_count': n}
            for t, (msgtype, n) in topics.items()],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': [{'path': name, 'starting_time': {'nanoseconds_since_epoch': first if n else 0},
                   'duration': {'nanoseconds': max(0, last - first) if n else 0},
                   'message_count': n} for name, n, first, last in files],
        'custom_data': None,
        'ros_distro': ROS_DISTRO,
    }}


def _write_metadata(path: Path, metadata: Mapping[str, Any]) -> None:
    import yaml

    tmp = path / 'metadata.yaml.tmp'
    try:
        tmp.write_text(yaml.safe_dump(dict(metadata), sort_keys=False), encoding='utf-8')
        os.replace(tmp, path / 'metadata.yaml')
    except OSError:
        tmp.unlink(missing_ok=True)  # no truncated file left behind
        raise


class BagWriter:
    """
    Write a rosbag2 bag at ``path`` (a new directory).

    Parameters
    ----------
    path : directory to create (with any missing parent folders); must not exist
    storage : 'mcap' (default) or 'sqlite3'
    compress : zstd chunk compression (MCAP only)
    max_bag_size : bytes; start a new file once the current one is this large (0: never)
    max_bag_duration_ns : start a new file once the current one spans this long (0: never)
    chunk_bytes : MCAP chunk size; a process killed loses at most the open chunk
    min_free_bytes : close the bag cleanly and raise :class:`DiskSpaceError` when the free
        space of its file system falls below this (0: no check)

    MCAP files are named ``<bag>_<i>.mcap`` as rosbag2 names them. ``metadata.yaml`` is
    rewritten whenever a file is closed, listing the closed files: a writer that dies
    leaves a bag whose closed files read as they are and whose last file
    :func:`reindex` repairs.
    """

    def __init__(self, path: str | Path, *, storage: Storage = 'mcap', compress: bool = True,
                 max_bag_size: int = 0, max_bag_duration_ns: int = 0,
                 chunk_bytes: int = 1 << 20, min_free_bytes: int = DEFAULT_MIN_FREE_BYTES
                 ) -> None:
        if storage not in STORAGES:
            raise BagError(f'storage = {storage!r}: allowed: mcap, sqlite3')
        if storage != 'mcap' and (max_bag_size or max_bag_duration_ns):
            raise BagError('bag splitting (--max-bag-size, --max-bag-duration): allowed with '
                           'storage mcap only')
        self.path = Path(path)
        self.storage = storage
        self._compress = compress
        self._max_size = int(max_bag_size)
        self._max_duration = int(max_bag_duration_ns)
        self._chunk_bytes = int(chunk_bytes)
        self._min_free = int(min_free_bytes)
        self._topics: dict[str, tuple[int, str]] = {}
        self._counts: dict[str, int] = {}
        self._files: list[_BagFile] = []
        self._mcap: McapFileWriter | None = None
        self._sqlite: Writer | None = None
        self._sqlite_connections: dict[str, Connection] = {}
        self._closed = False
        try:
            self.path.mkdir(parents=True)
        except FileExistsError:
            raise BagError(f'{self.path}: exists already; allowed: a new path') from None
        except OSError as exc:
            raise BagError(f'{self.path}: cannot create the bag: {exc.strerror or exc}'
                           ) from exc
        if storage == 'sqlite3':
            # A database survives a killed writer by itself; rosbags writes it.
            shutil.rmtree(self.path)
            self._sqlite = Writer(self.path, version=9, storage_plugin=StoragePlugin.SQLITE3)
            self._sqlite.open()
        else:
            with self._writing():
                self._open_file()
                self._check_space()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far."""
        return dict(self._counts)

    @property
    def files(self) -> list[str]:
        """The bag's files so far (names relative to the bag)."""
        return [f.name for f in self._files]

    def _open_file(self) -> None:
        name = f'{self.path.name}_{len(self._files)}.mcap'
        self._files.append(_BagFile(name))
        self._mcap = McapFileWriter(self.path / name, library=MCAP_LIBRARY,
                                    chunk_size=self._chunk_bytes, compress=self._compress)
        schemas: dict[str, int] = {}
        for topic, (channel, msgtype) in self._topics.items():
            self._add_to_file(topic, channel, msgtype, schemas)

    def _add_to_file(self, topic: str, channel: int, msgtype: str,
                     schemas: dict[str, int]) -> None:
        assert self._mcap is not None
        if msgtype not in schemas:
            schemas[msgtype] = len(schemas) + 1
            msgdef, _ = TYPESTORE.generate_msgdef(msgtype, ros_version=2)
            self._mcap.add_schema(Schema(schemas[msgtype], msgtype, 'ros2msg',
                                         msgdef.encode('utf-8')))
        self._mcap.add_channel(Channel(channel, schemas[msgtype], topic, 'cdr', {
            'offered_qos_profiles': '[]',
            'topic_type_hash': TYPESTORE.hash_rihs01(msgtype)}))

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Register ``topic`` with its type, e.g. ``'nav_msgs/msg/Odometry'``."""
        if topic in self._topics:
            return
        if msgtype not in TYPESTORE.fielddefs:
            raise BagError(f'{topic}: type {msgtype!r} is not a ROS 2 Jazzy type')
        channel = len(self._topics) + 1
        self._topics[topic] = (channel, msgtype)
        self._counts[topic] = 0
        if self._sqlite is not None:
            self._sqlite_connections[topic] = self._sqlite.add_connection(
                topic, msgtype, typestore=TYPESTORE)
            return
        assert self._mcap is not None
        schemas = self._mcap.schema_ids
        self._add_to_file(topic, channel, msgtype, schemas)

    def _after_write(self, count: int, topic: str, first: int, last: int) -> None:
        self._counts[topic] += count
        current = self._files[-1]
        current.count += count
        current.start = min(current.start, first)
        current.end = max(current.end, last)
        mcap = self._mcap
        if mcap is None:
            return
        if (self._max_size and mcap.size >= self._max_size) or (
                self._max_duration and current.end - current.start >= self._max_duration):
            self._close_file()
            self._open_file()
            self._check_space()

    @contextmanager
    def _writing(self) -> Iterator[None]:
        """Turn a write the file system refused into a :class:`BagWriteError`."""
        try:
            yield
        except OSError as exc:
            # Nothing more can be written (a summary neither): leave the file as it is.
            self._closed = True
            if self._mcap is not None:
                self._mcap.abandon()
                self._mcap = None
            raise BagWriteError(
                f'{self.path}: writing failed ({exc.strerror or exc}) after '
                f'{sum(self._counts.values())} messages; the bag is left unfinished: '
                f'rins bag reindex {self.path} recovers every complete chunk') from exc

    def write(self, topic: str, stamp_ns: int, data: bytes | memoryview) -> None:
        """Write one serialised message with bag time ``stamp_ns``."""
        stamp_ns = int(stamp_ns)
        if self._sqlite is not None:
            self._sqlite.write(self._sqlite_connections[topic], stamp_ns, data)
            self._counts[topic] += 1
            return
        assert self._mcap is not None
        with self._writing():
            chunks = self._mcap.chunk_count
            self._mcap.write(self._topics[topic][0], stamp_ns, data)
            wrote_chunk = self._mcap.chunk_count != chunks
            # Counted before the space check, so that a bag it closes lists it too.
            self._after_write(1, topic, stamp_ns, stamp_ns)
            if wrote_chunk:
                self._check_space()

    def write_rows(self, topic: str, stamps_ns: Sequence[int] | NDArray[np.int64],
                   rows: NDArray[np.uint8]) -> None:
        """Write serialised messages, one per row of ``rows``, at ``stamps_ns``."""
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        if stamps.size == 0:
            return
        if self._sqlite is not None:
            for stamp, row in zip(stamps.tolist(), rows, strict=True):
                self.write(topic, stamp, row.data)
            return
        assert self._mcap is not None
        with self._writing():
            self._mcap.write_rows(self._topics[topic][0], stamps, np.ascontiguousarray(rows))
            # Counted before the space check, so that a bag it closes lists them too.
            self._after_write(int(stamps.size), topic, int(stamps.min()), int(stamps.max()))
            self._check_space()

    def write_batch(self, topic: str, stamps_ns: NDArray[np.int64], batch: CdrTemplate,
                    **values: Any) -> None:
        """
        Write messages of one layout at ``stamps_ns``: ``batch``'s template with ``values``.

        The rows of :meth:`CdrBatch.serialize`, built straight into the MCAP chunk.
        """
        stamps = np.asarray(stamps_ns, dtype=np.int64)
        if stamps.size == 0:
            return
        if self._sqlite is not None:
            self.write_rows(topic, stamps, batch.rows(int(stamps.size), **values))
            return
        assert self._mcap is not None
        with self._writing():
            self._mcap.write_template_rows(self._topics[topic][0], stamps, batch.template,
                                           batch.fields(int(stamps.size), **values))
            self._after_write(int(stamps.size), topic, int(stamps.min()), int(stamps.max()))
            self._check_space()

    def flush(self) -> None:
        """Hand everything written so far to the operating system (closes the MCAP chunk)."""
        if self._mcap is not None:
            with self._writing():
                self._mcap.flush()
                self._check_space()

    def _check_space(self) -> None:
        if not self._min_free:
            return
        free = shutil.disk_usage(self.path).free
        if free < self._min_free:
            self.close()
            raise DiskSpaceError(
                f'{self.path}: {free / 2**20:.4g} MiB free on its file system, below the '
                f'{self._min_free / 2**20:.4g} MiB limit: the bag is closed with '
                f'{sum(self._counts.values())} messages')

    def _close_file(self) -> None:
        assert self._mcap is not None
        self._mcap.close()
        self._mcap = None
        self._write_metadata()

    def _write_metadata(self) -> None:
        topics = {t: (msgtype, self._counts[t]) for t, (_, msgtype) in self._topics.items()}
        _write_metadata(self.path, bag_metadata(
            storage=self.storage, files=[(f.name, f.count, f.start, f.end)
                                         for f in self._files], topics=topics))

    def close(self) -> None:
        """Finish the bag (indexes, summary, metadata.yaml); safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self._sqlite is not None:
            self._sqlite.close()
        elif self._mcap is not None:
            with self._writing():
                self._close_file()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()


@dataclass(frozen=True)
class ReindexReport:
    """
    What :func:`reindex` did.

    Attributes
    ----------
    files : per file: (name, messages kept, bytes of an incomplete tail cut, was complete)
    topics : topic -> (type, messages)
    """

    files: list[tuple[str, int, int, bool]]
    topics: dict[str, tuple[str, int]]

    @property
    def total(self) -> int:
        """Messages in the bag after reindexing."""
        return sum(n for _, n in self.topics.values())


def reindex(path: str | Path) -> ReindexReport:
    """
    Rebuild ``metadata.yaml`` of an MCAP bag from its files, repairing a file cut short.

    As ``ros2 bag reindex`` does, from the ``.mcap`` files alone; a file whose writer died
    (no summary, no footer) keeps every complete chunk (:func:`rins_bringup.mcap.recover`),
    the incomplete tail is cut.

    Raises
    ------
    BagError
        If ``path`` holds no MCAP file or a file that is not MCAP.
    """
    path = Path(path)
    if not path.is_dir():
        raise BagError(f'{path}: not a folder')

    def order(p: Path) -> tuple[int, str]:
        stem = p.stem.rsplit('_', 1)
        return (int(stem[1]) if len(stem) == 2 and stem[1].isdigit() else 0, p.name)

    files = sorted(path.glob('*.mcap'), key=order)
    if not files:
        raise BagError(f'{path}: no .mcap file to reindex')
    report_files = []
    for file in files:
        try:
            recovery = recover(file)
        except McapError as exc:
            raise BagError(str(exc)) from exc
        except OSError as exc:  # e.g. still no room for the rebuilt summary
            raise BagError(f'{file}: cannot repair it: {exc.strerror or exc}; free some space '
                           'and run rins bag reindex again') from exc
        report_files.append((file.name, sum(recovery.messages.values()),
                             recovery.dropped_bytes, recovery.complete))
    # Counts, types and time spans from the repaired files, read back as readers will.
    topics: dict[str, tuple[str, int]] = {}
    spans = []
    from rosbags.rosbag2.storage_mcap import McapReader

    for file in files:
        reader = McapReader(file)
        reader.open()
        try:
            for connection in reader.connections:
                old = topics.get(connection.topic, (connection.msgtype, 0))
                topics[connection.topic] = (connection.msgtype, old[1] + connection.msgcount)
            meta = reader.metadata
            count = meta.message_count
            spans.append((file.name, count, meta.start_time if count else 0,
                          meta.end_time - 1 if count else 0))
        finally:
            reader.close()
    try:
        _write_metadata(path, bag_metadata(storage='mcap', files=spans, topics=topics))
    except OSError as exc:
        raise BagError(f'{path}: cannot write metadata.yaml: {exc.strerror or exc}; free some '
                       'space and run rins bag reindex again') from exc
    return ReindexReport(report_files, topics)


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
    """
    Topic -> (msgtype, message count) of a bag.

    Raises
    ------
    BagError
        For a folder that is not a readable bag, saying what to do (a bag whose writer died
        is made readable by ``rins bag reindex``).
    """
    path = Path(path)
    if not (path / 'metadata.yaml').is_file():
        hint = ('; its writer died before finishing it: rins bag reindex repairs it'
                if any(path.glob('*.mcap')) else '')
        raise BagError(f'{path}: not a rosbag2 bag (no metadata.yaml){hint}')
    try:
        with Reader(path) as reader:
            return {c.topic: (c.msgtype, c.msgcount) for c in reader.connections}
    except Exception as exc:  # rosbags raises several types for a damaged bag
        first_line = (str(exc).splitlines() or [''])[0]
        raise BagError(f'{path}: not a readable rosbag2 bag ({type(exc).__name__}: '
                       f'{first_line}); if its writer died, rins bag reindex repairs it'
                       ) from exc
