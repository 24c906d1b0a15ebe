"""Convert between ROS messages and CDR bytes, and read a leading stamp without decoding.

This is the one module of the bag library that needs rclpy (for its serializer and the
generated message classes).
"""

import functools
import importlib
import struct

from hsv_bag.definitions import split_type_name
from hsv_bag.errors import BagError

_ENCAPSULATION = {b'\x00\x01': '<', b'\x00\x00': '>'}  # CDR little / big endian


@functools.cache
def message_class(type_name):
    """The generated Python class of ``pkg/msg/Type``."""
    package, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {type_name} is not installed') from None


def decode(type_name, data):
    """The ROS message of ``type_name`` held in CDR ``data``; BagError if it does not decode."""
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(bytes(data), message_class(type_name))
    except Exception as exc:  # the C deserializer raises plain exceptions on bad data
        raise BagError(f'a {type_name} message does not decode: {exc}') from None


def encode(message):
    """CDR bytes of a ROS message."""
    from rclpy.serialization import serialize_message

    return serialize_message(message)


def leading_stamp(data):
    """Nanoseconds of the builtin_interfaces/Time at the start of CDR ``data`` (a Header's
    stamp or a Clock's time); None if the data is too short or its encoding is unknown."""
    order = _ENCAPSULATION.get(bytes(data[:2]))
    if order is None or len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from(f'{order}iI', data, 4)
    return sec * 1_000_000_000 + nanosec
