"""Complete message definitions (``ros2msg``) and type hashes, as rosbag2 stores them.

A complete definition is the type's own ``.msg`` text followed by every type it depends on,
depth first in sorted order, each once, each after a newline, a line of 80 ``=`` and a line
``MSG: pkg/Type``. The ``.msg`` and ``.json`` files are found through the ament index of the
running installation, never through a fixed path.
"""

import functools
import json
import os
import pathlib
import re
import sys

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

from hsv_bag.errors import BagError

SEPARATOR = '=' * 80
PRIMITIVE_TYPES = frozenset(
    (
        'bool',
        'byte',
        'char',
        'float32',
        'float64',
        'int8',
        'uint8',
        'int16',
        'uint16',
        'int32',
        'uint32',
        'int64',
        'uint64',
        'string',
        'wstring',
    )
)
# A field line: optional indentation, a type (with an optional array suffix), then a name.
_FIELD_TYPE = re.compile(r'^\s*([A-Za-z0-9_/]+)(?:<=\d+)?(?:\[[^\]]*\])?\s+\S', re.MULTILINE)
_TYPE_NAME = re.compile(r'^([A-Za-z0-9_]+)/(?:msg/)?([A-Za-z0-9_]+)$')
# Types whose first field is a time: a ``std_msgs/Header`` or a ``builtin_interfaces/Time``.
_TIME_FIRST_FIELDS = frozenset(('std_msgs/Header', 'builtin_interfaces/Time'))


def split_type_name(type_name: str) -> tuple[str, str]:
    """``'sensor_msgs/msg/JointState'`` (or ``'sensor_msgs/JointState'``) -> (package, name)."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise BagError(f'message type {type_name!r} is not of the form package/msg/Name')
    return match.group(1), match.group(2)


def share_directory(package: str) -> pathlib.Path:
    """The share directory of an installed package, from the ament index.

    Falls back to this interpreter's prefix when ``AMENT_PREFIX_PATH`` is unset (a plain venv
    with ROS from wheels has its ament index under ``sys.prefix``).
    """
    try:
        return pathlib.Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise BagError(f'package {package!r} is not installed (no ament index entry)') from None
    except OSError:
        marker = pathlib.Path(sys.prefix, 'share', 'ament_index', 'resource_index', 'packages')
        if (marker / package).exists():
            return pathlib.Path(sys.prefix, 'share', package)
        raise BagError(
            f'package {package!r} is not installed (AMENT_PREFIX_PATH is unset and '
            f'{os.fspath(marker)} has no entry for it)'
        ) from None


def _interface_file(type_name: str, suffix: str) -> str:
    package, name = split_type_name(type_name)
    path = share_directory(package) / 'msg' / f'{name}{suffix}'
    try:
        return path.read_text(encoding='utf-8')
    except OSError as exc:
        raise BagError(f'no definition for {type_name}: {exc.strerror}: {path}') from None


def _dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text, as written (``pkg/Type``), sorted."""
    found: set[str] = set()
    for line in text.splitlines():
        code = line.split('#', 1)[0]
        match = _FIELD_TYPE.match(code)
        if match is None:
            continue
        field_type = match.group(1)
        if field_type in PRIMITIVE_TYPES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.cache
def message_definition(type_name: str) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (e.g. ``std_msgs/msg/Float64``)."""
    seen: set[str] = set()

    def expand(name: str) -> str:
        package, _ = split_type_name(name)
        text = _interface_file(name, '.msg')
        for dependency in _dependencies(text, package):
            if dependency in seen:
                continue
            seen.add(dependency)
            text += f'\n{SEPARATOR}\nMSG: {dependency}\n' + expand(dependency)
        return text

    return expand(type_name)


@functools.cache
def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` type description hash of ``type_name``, from its ``.json`` file."""
    package, name = split_type_name(type_name)
    canonical = f'{package}/msg/{name}'
    try:
        hashes = json.loads(_interface_file(type_name, '.json'))['type_hashes']
        return str(next(h['hash_string'] for h in hashes if h['type_name'] == canonical))
    except (ValueError, KeyError, StopIteration):
        raise BagError(f'no type hash for {canonical} in its .json description') from None


def first_field_is_time(type_name: str) -> bool:
    """True if the type's first field is a Header or a Time (its stamp leads the CDR data)."""
    package, _ = split_type_name(type_name)
    text = _interface_file(type_name, '.msg')
    for line in text.splitlines():
        code = line.split('#', 1)[0].strip()
        if not code or '=' in code:  # blank, comment or constant
            continue
        field_type = code.split()[0]
        if '/' not in field_type and field_type not in PRIMITIVE_TYPES:
            field_type = f'{package}/{field_type}'
        return field_type in _TIME_FIRST_FIELDS
    return False
