"""Read rosbag2 MCAP bags (a directory or a bare ``.mcap`` file), recovering truncated files.

Each file is scanned record by record. A file that ends inside a record, or without the
footer and closing magic, is *truncated* (its writer was killed): every complete record before
that point is used, so every chunk closed before the kill is recovered. A file whose records
cannot be parsed (bad magic, bad opcode, chunk CRC mismatch, undecodable chunk, statistics that
disagree with the content) is *corrupted*: :class:`BagError` with a one-line reason.
"""

import dataclasses
import io
import mmap
import os
import pathlib
import re
import struct

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema, Statistics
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


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, type (``pkg/msg/Type``), log time (ns), CDR bytes."""

    topic: str
    type: str
    log_time: int
    data: bytes


@dataclasses.dataclass
class FileScan:
    """What one ``.mcap`` file holds: messages in file order, topics, and how it ends."""

    path: pathlib.Path
    size: int
    clean: bool = False
    profile: str = ''
    messages: list = dataclasses.field(default_factory=list)
    topics: dict = dataclasses.field(default_factory=dict)  # name -> (type, offered_qos str)
    rosbag2_metadata: str = ''


@dataclasses.dataclass
class BagInfo:
    """Summary of a bag: per-topic types and counts, time span (ns), files and how they end."""

    path: pathlib.Path
    files: list
    topics: dict  # name -> {'type': str, 'count': int}
    message_count: int
    start: int
    end: int
    has_metadata: bool
    problems: list

    @property
    def truncated(self):
        return not all(f.clean for f in self.files) or not self.has_metadata

    @property
    def duration(self):
        return self.end - self.start


def _corrupted(path, offset, reason):
    return BagError(f'{path}: corrupted MCAP at byte {offset}: {reason}')


def _parse(opcode, body):
    return _PARSERS[opcode](ReadDataStream(io.BytesIO(body)))


def _topic_entry(channel, schemas):
    schema = schemas.get(channel.schema_id)
    return (schema.name if schema else '', channel.metadata.get('offered_qos_profiles', ''))


def scan_file(path):
    """Scan one ``.mcap`` file; BagError if it is not an MCAP file or is corrupted."""
    path = pathlib.Path(path)
    try:
        with open(path, 'rb') as stream:
            if os.fstat(stream.fileno()).st_size < MAGIC_SIZE:
                raise BagError(f'{path}: not an MCAP file (bad magic)')
            data = mmap.mmap(stream.fileno(), 0, access=mmap.ACCESS_READ)
    except OSError as exc:
        raise BagError(f'cannot read {path}: {exc.strerror}') from None
    with data:
        return _scan(path, data)


def _scan(path, data):
    if data[:MAGIC_SIZE] != MAGIC:
        raise BagError(f'{path}: not an MCAP file (bad magic)')
    scan = FileScan(path=path, size=len(data))
    schemas, channels = {}, {}
    statistics = None
    offset = MAGIC_SIZE

    def take(record):
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            channels[record.id] = record
            scan.topics[record.topic] = _topic_entry(record, schemas)
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is None:
                raise ValueError(f'message on unknown channel {record.channel_id}')
            topic_type = scan.topics[channel.topic][0]
            scan.messages.append(
                BagMessage(channel.topic, topic_type, record.log_time, bytes(record.data))
            )

    while offset + _RECORD_HEAD.size <= len(data):
        opcode, length = _RECORD_HEAD.unpack_from(data, offset)
        start = offset + _RECORD_HEAD.size
        if opcode not in _VALID_OPCODES:
            raise _corrupted(path, offset, f'unknown record opcode 0x{opcode:02x}')
        if start + length > len(data):
            break  # the file ends inside this record: truncated
        body = data[start : start + length]
        try:
            if opcode == _MESSAGE:
                take(Message.read(ReadDataStream(io.BytesIO(body)), length))
            elif opcode in _PARSERS:
                record = _parse(opcode, body)
                if isinstance(record, Header):
                    scan.profile = record.profile
                elif isinstance(record, Chunk):
                    for inner in breakup_chunk(record, validate_crc=True):
                        take(inner)
                elif isinstance(record, Metadata) and record.name == 'rosbag2':
                    scan.rosbag2_metadata = record.metadata.get('serialized_metadata', '')
                elif isinstance(record, Statistics):
                    statistics = record
                elif isinstance(record, Footer):
                    scan.clean = data[start + length :] == MAGIC
                    break
                else:
                    take(record)
        except (McapError, ValueError, KeyError, struct.error, UnicodeDecodeError) as exc:
            raise _corrupted(path, offset, str(exc) or type(exc).__name__) from None
        except Exception as exc:  # zstandard.ZstdError and the like: undecodable chunk
            raise _corrupted(path, offset, f'{type(exc).__name__}: {exc}') from None
        offset = start + length
    if statistics is not None and statistics.message_count != len(scan.messages):
        raise _corrupted(
            path,
            offset,
            f'summary counts {statistics.message_count} messages, file holds {len(scan.messages)}',
        )
    return scan


def _bag_files(path):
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

    def index(file):
        match = _FILE_INDEX.search(file.name)
        return (int(match.group(1)) if match else -1, file.name)

    files = sorted(path.glob('*.mcap'), key=index)
    if not files:
        raise BagError(f'{path}: not a bag (no metadata.yaml and no .mcap file)')
    return files, None


class BagReader:
    """A bag opened for reading: ``info()`` and ``messages()``; everything scanned at open."""

    def __init__(self, path):
        self.path = pathlib.Path(path)
        if self.path.name == metadata.METADATA_FILE and self.path.is_file():
            self.path = self.path.parent  # the bag's metadata file stands for its directory
        files, self.metadata = _bag_files(self.path)
        self.scans = [scan_file(f) for f in files]

    def info(self):
        """The :class:`BagInfo` summary of the bag."""
        topics = {}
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

    def messages(self, topics=None):
        """Messages in log-time order (ties in file order), optionally of ``topics`` only."""
        wanted = None if topics is None else set(topics)
        selected = [
            m for s in self.scans for m in s.messages if wanted is None or m.topic in wanted
        ]
        return sorted(selected, key=lambda m: m.log_time)

    def offered_qos(self, topic):
        """The offered QoS string of ``topic``, from its channel metadata."""
        for scan in self.scans:
            if topic in scan.topics:
                return scan.topics[topic][1]
        raise BagError(f'topic {topic} is not in the bag')

    def _problems(self, topics):
        problems = []
        for scan in self.scans:
            if not scan.clean:
                problems.append(
                    f'{scan.path.name}: truncated (no footer), {len(scan.messages)} messages '
                    'recovered'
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
