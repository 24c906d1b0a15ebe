"""Write a rosbag2 directory of MCAP files, laid out as rosbag2's MCAP storage plugin writes it.

Each file has profile ``ros2``; one schema per type (encoding ``ros2msg``, the complete
definition); one channel per topic (message encoding ``cdr``, metadata ``offered_qos_profiles``
and ``topic_type_hash``); zstd-compressed chunks with message indexes, a summary, and a
``rosbag2`` metadata record (``serialized_metadata``) at open and at close. ``metadata.yaml``
is written at close. Messages are given already serialized (CDR bytes) with their log time in
nanoseconds of simulation time, which is also their publish time.

Chunks are closed and flushed to the operating system when they reach ``chunk_size`` bytes or
when :meth:`BagWriter.flush` is called, so a killed writer leaves every closed chunk readable.
"""

import os
import pathlib
import shutil
from collections.abc import Iterable, Mapping
from typing import Any

from mcap.writer import CompressionType, Writer

from hsv_bag import definitions, metadata, qos
from hsv_bag.errors import BagError

LIBRARY = 'hsv_bag writer (python mcap)'
# Per-message record overhead inside a chunk: opcode, length, channel, sequence, two times.
_MESSAGE_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
_NO_SPLIT = 0


def _describe(exc: OSError) -> str:
    return exc.strerror or str(exc)


class _StorageFile:
    """One open ``.mcap`` file: its stream, MCAP writer, schema and channel ids."""

    def __init__(self, path: pathlib.Path, chunk_size: int) -> None:
        self.path = path
        try:
            self.stream = open(path, 'wb')  # closed in finish()
        except OSError as exc:
            raise BagError(f'cannot create bag file {path}: {_describe(exc)}') from None
        self.mcap = Writer(
            self.stream,
            chunk_size=1 << 62,  # chunks are closed by BagWriter, at its own chunk size
            compression=CompressionType.ZSTD,
        )
        self.chunk_size = chunk_size
        self.pending = 0
        self.schemas: dict[str, int] = {}  # type name -> schema id
        self.channels: dict[str, int] = {}  # topic -> channel id
        self.mcap.start(profile='ros2', library=LIBRARY)
        self.flush()

    def flush(self) -> None:
        self.mcap.flush()
        self.pending = 0

    def size(self) -> int:
        return self.stream.tell()

    def finish(self) -> None:
        try:
            self.mcap.finish()
            self.stream.flush()
            os.fsync(self.stream.fileno())
        finally:
            self.stream.close()


class BagWriter:
    """A rosbag2 directory being written.

    :param directory: the bag directory; created, and must not exist or be empty.
    :param chunk_size: uncompressed bytes after which a chunk is closed and flushed.
    :param max_file_size: bytes after which a new ``.mcap`` file is started (0: never).
    :param max_file_duration: nanoseconds of log time per file (0: no limit).
    :param min_free_bytes: refuse to start with less free space than this on the disk.
    :param custom_data: string mapping stored as the bag's ``custom_data``.
    """

    def __init__(
        self,
        directory: str | os.PathLike[str],
        *,
        chunk_size: int = 768 * 1024,
        max_file_size: int = _NO_SPLIT,
        max_file_duration: int = _NO_SPLIT,
        min_free_bytes: int = 0,
        custom_data: Mapping[str, str] | None = None,
    ) -> None:
        self.directory = pathlib.Path(directory)
        self.chunk_size = int(chunk_size)
        self.max_file_size = int(max_file_size)
        self.max_file_duration = int(max_file_duration)
        self.custom_data = dict(custom_data or {})
        if self.chunk_size <= 0 or self.max_file_size < 0 or self.max_file_duration < 0:
            raise BagError('chunk size must be positive, split size and duration non-negative')
        self._prepare_directory(min_free_bytes)
        self.topics: dict[str, metadata.TopicInfo] = {}
        self.files: list[metadata.FileInfo] = []
        self._file: _StorageFile  # the open file, made by _open_file
        self._closed = False
        self._open_file()

    # ----------------------------------------------------------------- public interface
    def add_topic(
        self, name: str, type_name: str, offered_qos_profiles: Iterable[Any] = ()
    ) -> metadata.TopicInfo:
        """Declare a topic before its first message; the definition comes from the index."""
        if name in self.topics:
            raise BagError(f'topic {name} is already in the bag')
        definition = definitions.message_definition(type_name)  # BagError if unknown
        topic = metadata.TopicInfo(
            name=name,
            type=type_name,
            offered_qos_profiles=[qos.qos_dict(p) for p in offered_qos_profiles],
            type_description_hash=definitions.type_hash(type_name),
        )
        self.topics[name] = topic
        self._register(topic, definition)
        return topic

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time: int) -> None:
        """Append one serialized message of a declared topic, logged at ``log_time`` ns."""
        if self._closed:
            raise BagError('bag is closed')
        info = self.topics.get(topic)
        if info is None:
            raise BagError(f'topic {topic} was not added to the bag')
        log_time = int(log_time)
        if log_time < 0:
            raise BagError(f'negative log time {log_time} ns on {topic}')
        self._maybe_split(log_time)
        channel = self._file.channels[topic]
        try:
            self._file.mcap.add_message(channel, log_time, bytes(data), log_time, 0)
        except OSError as exc:
            raise BagError(f'cannot write {self._file.path}: {_describe(exc)}') from None
        info.message_count += 1
        self.files[-1].add(log_time)
        self._file.pending += len(data) + _MESSAGE_OVERHEAD
        if self._file.pending >= self.chunk_size:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress and hand everything written so far to the OS."""
        if self._closed or self._file.pending == 0:
            return
        try:
            self._file.flush()
        except OSError as exc:
            raise BagError(f'cannot write {self._file.path}: {_describe(exc)}') from None
        if self.max_file_size and self._file.size() >= self.max_file_size:
            self._split()

    def close(self) -> None:
        """Finish the open file (summary, footer) and write ``metadata.yaml``."""
        if self._closed:
            return
        self._closed = True
        try:
            self._finish_file()
            text = metadata.dump(self._metadata())
            target = self.directory / metadata.METADATA_FILE
            partial = target.with_suffix('.yaml.partial')
            partial.write_text(text, encoding='utf-8')
            partial.replace(target)
        except OSError as exc:
            raise BagError(f'cannot finish bag {self.directory}: {_describe(exc)}') from None

    @property
    def message_count(self) -> int:
        return sum(t.message_count for t in self.topics.values())

    @property
    def paths(self) -> list[pathlib.Path]:
        """Paths of the ``.mcap`` files written so far."""
        return [self.directory / f.path for f in self.files]

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # ----------------------------------------------------------------- internals
    def _prepare_directory(self, min_free_bytes: int) -> None:
        path = self.directory
        if path.exists() and (not path.is_dir() or any(path.iterdir())):
            raise BagError(f'output {path} already exists and is not an empty directory')
        try:
            path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise BagError(f'cannot create bag directory {path}: {_describe(exc)}') from None
        if not os.access(path, os.W_OK | os.X_OK):
            raise BagError(f'bag directory {path} is not writable')
        free = shutil.disk_usage(path).free
        if free < min_free_bytes:
            raise BagError(
                f'only {free / 1e6:.1f} MB free on the disk of {path}, '
                f'{min_free_bytes / 1e6:.1f} MB required'
            )

    def _open_file(self) -> None:
        name = f'{self.directory.name}_{len(self.files)}.mcap'
        try:
            self._file = _StorageFile(self.directory / name, self.chunk_size)
            self.files.append(metadata.FileInfo(path=name))
            self._write_record()
            for topic in self.topics.values():
                self._register(topic, definitions.message_definition(topic.type))
        except OSError as exc:
            raise BagError(f'cannot write bag file {name}: {_describe(exc)}') from None

    def _register(self, topic: metadata.TopicInfo, definition: str) -> None:
        file = self._file
        schema = file.schemas.get(topic.type)
        if schema is None:
            schema = file.mcap.register_schema(topic.type, 'ros2msg', definition.encode())
            file.schemas[topic.type] = schema
        file.channels[topic.name] = file.mcap.register_channel(
            topic.name,
            topic.serialization_format,
            schema,
            {
                'offered_qos_profiles': qos.serialize_profiles(topic.offered_qos_profiles),
                'topic_type_hash': topic.type_description_hash,
            },
        )

    def _maybe_split(self, log_time: int) -> None:
        current = self.files[-1]
        if (
            self.max_file_duration
            and current.starting_time is not None
            and log_time - current.starting_time > self.max_file_duration
        ):
            self._split()

    def _split(self) -> None:
        self._finish_file()
        self._open_file()

    def _finish_file(self) -> None:
        try:
            self._write_record()
            self._file.finish()
        except OSError as exc:
            raise BagError(f'cannot finish {self._file.path}: {_describe(exc)}') from None

    def _write_record(self) -> None:
        text = metadata.dump(self._metadata(), root=False)
        self._file.mcap.add_metadata('rosbag2', {'serialized_metadata': text})

    def _metadata(self) -> dict[str, Any]:
        return metadata.bag_metadata(list(self.topics.values()), self.files, self.custom_data)
