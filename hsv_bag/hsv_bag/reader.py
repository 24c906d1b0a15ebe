"""Read rosbag2 MCAP bags (a directory or a bare ``.mcap`` file), recovering what is readable.

Each file is scanned record by record. A file that ends inside a record, or without the
footer and closing magic, is *truncated* (its writer was killed): every complete record before
that point is used, so every chunk closed before the kill is recovered. A file with damaged
records (a chunk whose CRC does not match or that does not decompress, a record that does not
parse, bytes that are no record) is *damaged*: each damaged chunk or record is skipped, the
scan resumes at the next readable chunk (found from the summary's chunk index, else by
searching the bytes for a chunk that passes its CRC), and each :class:`Loss` says where, why
and, when the file tells (its message indexes, its statistics), how many messages of which
time span were lost. Only a file that is not MCAP at all (bad magic) is refused:
:class:`BagError` with a one-line reason.
"""

import contextlib
import dataclasses
import io
import mmap
import os
import pathlib
import re
import struct
from collections.abc import Iterable, Iterator
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import MAGIC_SIZE, breakup_chunk

from hsv_bag import metadata
from hsv_bag.errors import BagError

MAGIC = b'\x89MCAP0\r\n'
_RECORD_HEAD = struct.Struct('<BQ')
_FILE_INDEX = re.compile(r'_(\d+)\.mcap$')
_PARSERS = {
    Opcode.HEADER: Header.read,
    Opcode.SCHEMA: Schema.read,
    Opcode.CHANNEL: Channel.read,
    Opcode.CHUNK: Chunk.read,
    Opcode.METADATA: Metadata.read,
    Opcode.STATISTICS: Statistics.read,
    Opcode.FOOTER: Footer.read,
}
_MESSAGE = Opcode.MESSAGE
_VALID_OPCODES = frozenset(int(op) for op in Opcode)
_LOSSES_LISTED = 10  # damaged parts listed one by one per file; the rest counted


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type (``pkg/msg/Type``), log time (ns), CDR bytes."""

    topic: str
    type: str
    log_time: int
    data: bytes


@dataclasses.dataclass
class Loss:
    """A damaged part of a file: its byte offset, why it could not be read, and what it held
    when the file says (message count, first and last log time in ns; None when unknown)."""

    offset: int
    reason: str
    messages: int | None = None
    start: int | None = None
    end: int | None = None

    def describe(self, file_name: str) -> str:
        held = '' if self.messages is None else f', {self.messages} messages lost'
        span = ''
        if self.start is not None and self.end is not None:
            span = f' (log time {self.start / 1e9:.6f} to {self.end / 1e9:.6f} s)'
        return f'{file_name}: damaged at byte {self.offset}: {self.reason}{held}{span}'


@dataclasses.dataclass
class FileScan:
    """What one ``.mcap`` file holds: messages in file order, topics, how it ends, what is lost.

    ``expected`` is the message count of the file's statistics record (None without one).
    """

    path: pathlib.Path
    size: int
    clean: bool = False
    profile: str = ''
    messages: list[BagMessage] = dataclasses.field(default_factory=list)
    # name -> (type, offered_qos str)
    topics: dict[str, tuple[str, str]] = dataclasses.field(default_factory=dict)
    rosbag2_metadata: str = ''
    losses: list[Loss] = dataclasses.field(default_factory=list)
    expected: int | None = None

    @property
    def lost(self) -> int:
        """Messages known to be lost: by the statistics' count, else by the message indexes."""
        if self.expected is not None:
            return max(self.expected - len(self.messages), 0)
        return sum(loss.messages or 0 for loss in self.losses)


@dataclasses.dataclass
class BagInfo:
    """Summary of a bag: per-topic types and counts, time span (ns), files and how they end."""

    path: pathlib.Path
    files: list[FileScan]
    topics: dict[str, dict[str, Any]]  # name -> {'type': str, 'count': int}
    message_count: int
    start: int
    end: int
    has_metadata: bool
    problems: list[str]

    @property
    def truncated(self) -> bool:
        return not all(f.clean for f in self.files) or not self.has_metadata

    @property
    def damaged(self) -> bool:
        """True if some part of a file could not be read (see each file's ``losses``)."""
        return any(f.losses for f in self.files)

    @property
    def lost(self) -> int:
        """Messages known to be lost in damaged parts, over all files."""
        return sum(f.lost for f in self.files)

    @property
    def duration(self) -> int:
        return self.end - self.start


def _parse(opcode: int, body: bytes) -> Any:
    return _PARSERS[Opcode(opcode)](ReadDataStream(io.BytesIO(body)))


def _topic_entry(channel: Channel, schemas: dict[int, Schema]) -> tuple[str, str]:
    schema = schemas.get(channel.schema_id)
    return (schema.name if schema else '', channel.metadata.get('offered_qos_profiles', ''))


def _reason(exc: BaseException) -> str:
    # zstandard.ZstdError and the like carry their message; McapError may not.
    return str(exc) or type(exc).__name__


def scan_file(path: str | os.PathLike[str]) -> FileScan:
    """Scan one ``.mcap`` file; BagError if it cannot be read or is not an MCAP file."""
    path = pathlib.Path(path)
    try:
        with open(path, 'rb') as stream:
            if os.fstat(stream.fileno()).st_size < MAGIC_SIZE:
                raise BagError(f'{path}: not an MCAP file (bad magic)')
            data = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as exc:
        raise BagError(f'cannot read {path}: {exc.strerror}') from None
    with data:
        if data[:MAGIC_SIZE] != MAGIC:
            raise BagError(f'{path}: not an MCAP file (bad magic)')
        return _FileScanner(path, data).scan()


def _records(data: mmap.mmap, offset: int, end: int) -> Iterator[tuple[int, int, bytes]]:
    """(offset, opcode, body) of the well-framed records in ``data[offset:end]``."""
    while offset + _RECORD_HEAD.size <= end:
        opcode, length = _RECORD_HEAD.unpack_from(data, offset)
        start = offset + _RECORD_HEAD.size
        if start + length > end:
            return
        yield offset, opcode, data[start : start + length]
        offset = start + length


class _FileScanner:
    """One pass over a file's records, skipping damaged ones (see the module docstring)."""

    _FOOTER_SIZE = _RECORD_HEAD.size + 20

    def __init__(self, path: pathlib.Path, data: mmap.mmap) -> None:
        self.data = data
        self.scan_result = FileScan(path=path, size=len(data))
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.chunk_index: dict[int, ChunkIndex] = {}  # chunk offset -> its index, from the summary
        self.summary_end: int | None = (
            None  # offset of the footer, when the file has a readable one
        )
        self._read_summary()

    def _read_summary(self) -> None:
        """Schemas, channels and the chunk index from the summary section: a damaged chunk may
        hold the only data-section copy of a channel that later chunks use."""
        footer_at = len(self.data) - MAGIC_SIZE - self._FOOTER_SIZE
        if footer_at < MAGIC_SIZE or self.data[-MAGIC_SIZE:] != MAGIC:
            return
        opcode, length = _RECORD_HEAD.unpack_from(self.data, footer_at)
        if opcode != Opcode.FOOTER or length != self._FOOTER_SIZE - _RECORD_HEAD.size:
            return
        self.summary_end = footer_at
        footer = _parse(opcode, self.data[footer_at + _RECORD_HEAD.size : -MAGIC_SIZE])
        if not MAGIC_SIZE <= footer.summary_start < footer_at:
            return
        for _, opcode, body in _records(self.data, footer.summary_start, footer_at):
            try:
                if opcode == Opcode.SCHEMA:
                    record = _parse(opcode, body)
                    self.schemas[record.id] = record
                elif opcode == Opcode.CHANNEL:
                    record = _parse(opcode, body)
                    self.channels[record.id] = record
                elif opcode == Opcode.CHUNK_INDEX:
                    record = ChunkIndex.read(ReadDataStream(io.BytesIO(body)))
                    self.chunk_index[record.chunk_start_offset] = record
            except (McapError, ValueError, KeyError, struct.error, UnicodeDecodeError):
                continue  # a damaged summary record: the data section may still have it

    def _take(self, record: Any) -> None:
        scan = self.scan_result
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
            scan.topics[record.topic] = _topic_entry(record, self.schemas)
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                raise ValueError(f'message on unknown channel {record.channel_id}')
            if channel.topic not in scan.topics:  # its definition was in a damaged chunk
                scan.topics[channel.topic] = _topic_entry(channel, self.schemas)
            topic_type = scan.topics[channel.topic][0]
            scan.messages.append(
                BagMessage(channel.topic, topic_type, record.log_time, bytes(record.data))
            )

    def _lose(self, offset: int, reason: str, chunk: Chunk | None = None) -> Loss:
        loss = Loss(offset, reason)
        index = self.chunk_index.get(offset)
        if index is not None:
            loss.start, loss.end = index.message_start_time, index.message_end_time
        elif chunk is not None:
            loss.start, loss.end = chunk.message_start_time, chunk.message_end_time
        self.scan_result.losses.append(loss)
        return loss

    def _chunk(self, offset: int, body: bytes) -> Loss | None:
        """Take a chunk's records, all or none; a Loss if it is damaged, else None."""
        stream = ReadDataStream(io.BytesIO(body))
        try:
            chunk = Chunk.read(stream)
        except (McapError, ValueError, struct.error, UnicodeDecodeError) as exc:
            return self._lose(offset, f'unreadable chunk header: {_reason(exc)}')
        if stream.count != len(body):
            return self._lose(
                offset, f'chunk header declares {stream.count} bytes, the record has {len(body)}'
            )
        try:
            records = breakup_chunk(chunk, validate_crc=True)
        except Exception as exc:  # CRC mismatch, zstandard.ZstdError...: undecodable chunk
            return self._lose(offset, f'chunk: {_reason(exc)}', chunk)
        for record in records:
            if isinstance(record, Channel):
                self.channels[record.id] = record
        known = [r for r in records if not isinstance(r, Message) or r.channel_id in self.channels]
        for record in known:
            self._take(record)
        if len(known) < len(records):
            loss = self._lose(offset, 'messages on a channel whose definition is lost', chunk)
            loss.messages = len(records) - len(known)
        return None

    def _resync(self, offset: int) -> int | None:
        """Offset of the next readable chunk after ``offset`` (None: nothing more to read)."""
        for start in sorted(o for o in self.chunk_index if o > offset):
            if start + _RECORD_HEAD.size <= len(self.data):
                return start
        position = offset
        while True:
            position = self.data.find(bytes([Opcode.CHUNK]), position + 1)
            if position < 0 or position + _RECORD_HEAD.size > len(self.data):
                return None
            _, length = _RECORD_HEAD.unpack_from(self.data, position)
            body_start = position + _RECORD_HEAD.size
            if body_start + length > len(self.data):
                continue
            try:
                body = self.data[body_start : body_start + length]
                chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
                breakup_chunk(chunk, validate_crc=True)
            except Exception:  # not a chunk: keep searching
                continue
            if chunk.uncompressed_crc:  # a CRC of 0 means "not computed": no proof
                return position

    def scan(self) -> FileScan:
        """The :class:`FileScan` of the file."""
        data, scan = self.data, self.scan_result
        offset = MAGIC_SIZE
        last_loss: Loss | None = (
            None  # the damaged chunk that the message indexes that follow describe
        )
        while offset + _RECORD_HEAD.size <= len(data):
            opcode, length = _RECORD_HEAD.unpack_from(data, offset)
            start = offset + _RECORD_HEAD.size
            overruns = start + length > len(data)
            if opcode not in _VALID_OPCODES or overruns:
                what = (
                    f'unknown record opcode 0x{opcode:02x}'
                    if opcode not in _VALID_OPCODES
                    else f'record length {length} runs past the end of the file'
                )
                resume = self._resync(offset)
                if overruns and resume is None and self.summary_end is None:
                    break  # nothing readable after it: the file was cut there (truncated)
                self._lose(offset, f'{what}; unreadable up to byte {resume or len(data)}')
                last_loss = None
                if resume is None:
                    break
                offset = resume
                continue
            body = data[start : start + length]
            if opcode == Opcode.MESSAGE_INDEX and last_loss is not None:
                with contextlib.suppress(McapError, ValueError, struct.error):
                    entries = MessageIndex.read(ReadDataStream(io.BytesIO(body))).records
                    last_loss.messages = (last_loss.messages or 0) + len(entries)
                offset = start + length
                continue
            last_loss = None
            if opcode == Opcode.CHUNK:
                last_loss = self._chunk(offset, body)
                offset = start + length
                continue
            try:
                if opcode == _MESSAGE:
                    self._take(Message.read(ReadDataStream(io.BytesIO(body)), length))
                elif opcode in _PARSERS:
                    record = _parse(opcode, body)
                    if isinstance(record, Header):
                        scan.profile = record.profile
                    elif isinstance(record, Metadata) and record.name == 'rosbag2':
                        scan.rosbag2_metadata = record.metadata.get('serialized_metadata', '')
                    elif isinstance(record, Statistics):
                        self.statistics = record
                    elif isinstance(record, Footer):
                        scan.clean = data[start + length :] == MAGIC
                        break
                    else:
                        self._take(record)
            except (McapError, ValueError, KeyError, struct.error, UnicodeDecodeError) as exc:
                kind = Opcode(opcode).name.lower()
                loss = self._lose(offset, f'unreadable {kind} record: {_reason(exc)}')
                if opcode == _MESSAGE:
                    loss.messages = 1
            offset = start + length
        if self.statistics is not None:
            scan.expected = self.statistics.message_count
            if scan.expected != len(scan.messages) and not scan.losses:
                self._lose(
                    offset,
                    f'statistics count {scan.expected} messages, the file holds '
                    f'{len(scan.messages)}',
                )
        return scan


def _bag_files(path: pathlib.Path) -> tuple[list[pathlib.Path], dict[str, Any] | None]:
    """The ``.mcap`` files of a bag path and its metadata (None without ``metadata.yaml``)."""
    if path.is_file():
        return [path], None
    if not path.is_dir():
        raise BagError(f'{path}: no such bag (neither a directory nor a file)')
    yaml_path = path / metadata.METADATA_FILE
    if yaml_path.exists():
        try:
            text = yaml_path.read_text(encoding='utf-8')
        except (OSError, UnicodeDecodeError) as exc:
            raise BagError(f'cannot read {yaml_path}: {exc}') from None
        meta = metadata.load(text, yaml_path)
        if meta.get('storage_identifier') != metadata.STORAGE_ID:
            raise BagError(f'{yaml_path}: storage {meta.get("storage_identifier")!r} is not mcap')
        files = [path / pathlib.PurePath(p).name for p in meta['relative_file_paths']]
        missing = [str(f) for f in files if not f.exists()]
        if missing:
            raise BagError(f'{path}: bag files missing: {", ".join(missing)}')
        return files, meta

    def index(file: pathlib.Path) -> tuple[int, str]:
        match = _FILE_INDEX.search(file.name)
        return (int(match.group(1)) if match else -1, file.name)

    files = sorted(path.glob('*.mcap'), key=index)
    if not files:
        raise BagError(f'{path}: not a bag (no metadata.yaml and no .mcap file)')
    return files, None


class BagReader:
    """A bag opened for reading: ``info()`` and ``messages()``; everything scanned at open."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = pathlib.Path(path)
        if self.path.name == metadata.METADATA_FILE and self.path.is_file():
            self.path = self.path.parent  # the bag's metadata file stands for its directory
        files, self.metadata = _bag_files(self.path)
        self.scans = [scan_file(f) for f in files]

    def info(self) -> BagInfo:
        """The :class:`BagInfo` summary of the bag."""
        topics: dict[str, dict[str, Any]] = {}
        for scan in self.scans:
            for name, (type_name, _) in scan.topics.items():
                topics.setdefault(name, {'type': type_name, 'count': 0})
            for message in scan.messages:
                topics[message.topic]['count'] += 1
        times = [m.log_time for s in self.scans for m in s.messages]
        problems = self._problems(topics)
        return BagInfo(
            path=self.path,
            files=self.scans,
            topics=topics,
            message_count=len(times),
            start=min(times, default=0),
            end=max(times, default=0),
            has_metadata=self.metadata is not None or self.path.is_file(),
            problems=problems,
        )

    def messages(self, topics: Iterable[str] | None = None) -> list[BagMessage]:
        """Messages in log-time order (ties in file order), optionally of ``topics`` only."""
        wanted = None if topics is None else set(topics)
        selected = [
            m for s in self.scans for m in s.messages if wanted is None or m.topic in wanted
        ]
        return sorted(selected, key=lambda m: m.log_time)

    def _declared(self, topic: str) -> tuple[str, str] | None:
        """(type, offered QoS string) of ``topic``, from the first file that declares it."""
        for scan in self.scans:
            if topic in scan.topics:
                return scan.topics[topic]
        return None

    def topic_type(self, topic: str) -> str | None:
        """The message type of ``topic`` (``pkg/msg/Type``), or None if it is not in the bag."""
        entry = self._declared(topic)
        return None if entry is None else entry[0]

    def offered_qos(self, topic: str) -> str:
        """The offered QoS string of ``topic``, from its channel metadata."""
        entry = self._declared(topic)
        if entry is None:
            raise BagError(f'topic {topic} is not in the bag')
        return entry[1]

    def _problems(self, topics: dict[str, dict[str, Any]]) -> list[str]:
        problems = []
        for scan in self.scans:
            if not scan.clean:
                problems.append(
                    f'{scan.path.name}: truncated (no footer), {len(scan.messages)} messages '
                    'recovered'
                )
            described = [loss.describe(scan.path.name) for loss in scan.losses]
            if len(described) > _LOSSES_LISTED:
                more = len(described) - _LOSSES_LISTED + 1
                described[_LOSSES_LISTED - 1 :] = [f'{scan.path.name}: {more} more damaged parts']
            problems.extend(described)
            if scan.losses and scan.expected is not None:
                problems.append(
                    f'{scan.path.name}: {len(scan.messages)} of {scan.expected} messages '
                    f'recovered, {scan.lost} lost'
                )
            if scan.profile != 'ros2':
                problems.append(f'{scan.path.name}: MCAP profile {scan.profile!r}, not ros2')
        if self.path.is_dir() and self.metadata is None:
            problems.append('no metadata.yaml: the recording did not finish')
        if self.metadata is not None:
            for entry in self.metadata['topics_with_message_count']:
                name = entry['topic_metadata']['name']
                declared = int(entry.get('message_count', 0))
                held = topics.get(name, {}).get('count', 0)
                if declared != held:
                    problems.append(f'{name}: metadata.yaml counts {declared}, files hold {held}')
        return problems
