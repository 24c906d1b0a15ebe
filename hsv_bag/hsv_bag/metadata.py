"""rosbag2 bag metadata, version 9: the ``metadata.yaml`` file and the MCAP ``rosbag2`` record.

The layout is rosbag2's ``BagMetadata`` as ``ros2 bag record`` writes it in Jazzy. Times are
integer nanoseconds of simulation time.
"""

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import yaml

from hsv_bag.errors import BagError

METADATA_FILE = 'metadata.yaml'
VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_ID = 'mcap'
ROOT_KEY = 'rosbag2_bagfile_information'


@dataclasses.dataclass
class TopicInfo:
    """One topic of a bag: name, type (``pkg/msg/Type``), offered QoS dicts, message count."""

    name: str
    type: str
    offered_qos_profiles: list
    type_description_hash: str = ''
    serialization_format: str = 'cdr'
    message_count: int = 0


@dataclasses.dataclass
class FileInfo:
    """One storage file of a bag: relative path, first and last log time (ns), message count."""

    path: str
    starting_time: int | None = None
    end_time: int | None = None
    message_count: int = 0

    @property
    def duration(self) -> int:
        """Nanoseconds from the first to the last message of the file."""
        if self.starting_time is None or self.end_time is None:
            return 0
        return self.end_time - self.starting_time

    def add(self, log_time: int) -> None:
        """Account for one message logged at ``log_time`` ns."""
        self.starting_time = (
            log_time if self.starting_time is None else min(self.starting_time, log_time)
        )
        self.end_time = log_time if self.end_time is None else max(self.end_time, log_time)
        self.message_count += 1


class _Dumper(yaml.SafeDumper):
    """Block YAML with indented sequences, the way yaml-cpp (and so rosbag2) writes them."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        return super().increase_indent(flow, False)


def _represent_none(dumper: yaml.SafeDumper, _: None) -> yaml.ScalarNode:
    return dumper.represent_scalar('tag:yaml.org,2002:null', '~')


_Dumper.add_representer(type(None), _represent_none)


def bag_metadata(
    topics: Sequence[TopicInfo],
    files: Sequence[FileInfo],
    custom_data: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """The BagMetadata mapping (without the root key) for ``topics`` and ``files``."""
    started = [f.starting_time for f in files if f.starting_time is not None]
    start = min(started) if started else 0
    end = max((f.end_time for f in files if f.end_time is not None), default=start)
    return {
        'version': VERSION,
        'storage_identifier': STORAGE_ID,
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(t.message_count for t in topics),
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type,
                    'serialization_format': t.serialization_format,
                    'offered_qos_profiles': list(t.offered_qos_profiles),
                    'type_description_hash': t.type_description_hash,
                },
                'message_count': t.message_count,
            }
            for t in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [
            {
                'path': f.path,
                'starting_time': {'nanoseconds_since_epoch': f.starting_time or 0},
                'duration': {'nanoseconds': f.duration},
                'message_count': f.message_count,
            }
            for f in files
        ],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def dump(metadata: Mapping[str, Any], root: bool = True) -> str:
    """YAML text of a BagMetadata mapping; with ``root`` under ``rosbag2_bagfile_information``."""
    document = {ROOT_KEY: dict(metadata)} if root else dict(metadata)
    return yaml.dump(document, Dumper=_Dumper, default_flow_style=False, sort_keys=False)


def load(text: str, source: object) -> dict[str, Any]:
    """The BagMetadata mapping from ``metadata.yaml`` text; BagError if it is not one."""
    try:
        document = yaml.safe_load(text)
        metadata = document[ROOT_KEY]
        version = int(metadata['version'])
        metadata['relative_file_paths'] = [str(p) for p in metadata['relative_file_paths']]
        for entry in metadata['topics_with_message_count']:
            entry['topic_metadata']['name'], entry['topic_metadata']['type']  # noqa: B018
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1})' if mark is not None else ''
        raise BagError(f'{source}: not valid YAML{where}') from None
    except (TypeError, KeyError, ValueError):
        raise BagError(f'{source}: not rosbag2 metadata (missing or bad fields)') from None
    if version > VERSION:
        raise BagError(f'{source}: rosbag2 metadata version {version} is newer than {VERSION}')
    return metadata
