"""Convert between ROS messages and CDR bytes, through rclpy's serializer and the generated
message classes (the bag library's only ROS import)."""

import functools
import importlib
from typing import Any

from hsv_bag.definitions import split_type_name
from hsv_bag.errors import BagError


@functools.cache
def message_class(type_name: str) -> type:
    """The generated Python class of ``pkg/msg/Type``."""
    package, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.msg'), name)
    except (ImportError, AttributeError):
        raise BagError(f'message type {type_name} is not installed') from None


def decode(type_name: str, data: bytes | bytearray | memoryview) -> Any:
    """The ROS message of ``type_name`` held in CDR ``data``; BagError if it does not decode."""
    from rclpy.serialization import deserialize_message

    try:
        return deserialize_message(bytes(data), message_class(type_name))
    except Exception as exc:  # the C deserializer raises plain exceptions on bad data
        raise BagError(f'a {type_name} message does not decode: {exc}') from None


def encode(message: Any) -> bytes:
    """CDR bytes of a ROS message."""
    from rclpy.serialization import serialize_message

    return serialize_message(message)
