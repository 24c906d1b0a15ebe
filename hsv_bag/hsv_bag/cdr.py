"""CDR bytes without ROS: read a leading stamp without decoding, and write and read the
JointState and Clock layouts of the simulator's hot path with one ``struct`` each way.

Messages as objects (through rclpy's serializer) are :mod:`hsv_bag.ros.messages`.
"""

import math
import struct
from collections.abc import Iterable, Sequence

_ENCAPSULATION = {b'\x00\x01': '<', b'\x00\x00': '>'}  # CDR little / big endian


def leading_stamp(data: bytes | bytearray | memoryview) -> int | None:
    """Nanoseconds of the builtin_interfaces/Time at the start of CDR ``data`` (a Header's
    stamp or a Clock's time); None if the data is too short or its encoding is unknown."""
    order = _ENCAPSULATION.get(bytes(data[:2]))
    if order is None or len(data) < 12:
        return None
    sec, nanosec = struct.unpack_from(f'{order}iI', data, 4)
    return sec * 1_000_000_000 + nanosec


_LITTLE_ENDIAN = b'\x00\x01\x00\x00'  # the encapsulation header rmw_fastrtps writes
_STAMP = struct.Struct('<iI')
_JOINT_STATE_FIELDS = ('position', 'velocity', 'effort')


class JointStateLayout:
    """The CDR bytes of a ``sensor_msgs/JointState`` whose names never change, written and read
    with one ``struct`` each, for the messages sent every step of a lockstep run.

    A message of this layout has an empty ``frame_id``, ``names`` in this order, and for each
    field of ``filled`` (of position, velocity, effort) one value per name; the other fields
    are empty. Little-endian plain CDR (XCDR1), the encoding rmw_fastrtps publishes; padding
    bytes are zero.

    Parameters
    ----------
    names : sequence of str
        The joint names, in their order in the message.
    filled : sequence of str
        The fields that hold ``len(names)`` values, in message order.
    """

    def __init__(self, names: Iterable[str], filled: Sequence[str]) -> None:
        names = tuple(names)
        unknown = sorted(set(filled) - set(_JOINT_STATE_FIELDS))
        if unknown:
            raise ValueError(f'unknown JointState fields {unknown}')
        body = bytearray(_STAMP.size)  # offsets count from the body, after the encapsulation
        body += struct.pack('<I', 1) + b'\x00'  # frame_id ''

        def pad(alignment: int) -> None:
            body.extend(bytes(-len(body) % alignment))

        pad(4)
        body += struct.pack('<I', len(names))
        for name in names:
            text = name.encode() + b'\x00'
            pad(4)
            body += struct.pack('<I', len(text)) + text
        pad(4)
        self._names_block = bytes(body[_STAMP.size :])
        self._names_offset = len(_LITTLE_ENDIAN) + _STAMP.size
        values_start = len(body)
        fmt = '<'
        self._counts: list[tuple[int, int]] = []  # (index in the unpacked values, count) of each
        # field's length
        self._slices: list[
            slice
        ] = []  # where each filled field's values sit in the unpacked values
        index = 0
        for field in _JOINT_STATE_FIELDS:
            count = len(names) if field in filled else 0
            self._counts.append((index, count))
            fmt += 'I'
            body += bytes(4)
            index += 1
            if count:
                fmt += 'x' * (-len(body) % 8) + f'{count}d'
                pad(8)
                body += bytes(8 * count)
                self._slices.append(slice(index, index + count))
                index += count
        self._values = struct.Struct(fmt)
        self._values_offset = len(_LITTLE_ENDIAN) + values_start
        self.size = len(_LITTLE_ENDIAN) + len(body)
        self.names = names
        self.filled = tuple(f for f in _JOINT_STATE_FIELDS if f in filled)

    def encode(self, stamp_ns: int, *values: Iterable[float]) -> bytes:
        """CDR bytes of the message stamped ``stamp_ns`` (ns, >= 0) with one sequence of
        floats per filled field, in the fields' order."""
        flat: list[float] = []
        values_iter = iter(values)
        for _, count in self._counts:
            flat.append(count)
            if count:
                flat.extend(next(values_iter))
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        return b''.join(
            (_LITTLE_ENDIAN, _STAMP.pack(sec, nanosec), self._names_block, self._values.pack(*flat))
        )

    def decode(self, data: bytes | bytearray | memoryview) -> tuple[int, list[list[float]]] | None:
        """(stamp ns, [values of each filled field]) of CDR ``data`` in this layout, each value
        finite; None if ``data`` is anything else (decode it in full then: other names or
        an order, other lengths, non-zero padding, big-endian, a non-finite value)."""
        if (
            len(data) < self.size  # a serializer may leave slack after the last field
            or data[:4] != _LITTLE_ENDIAN
            or data[self._names_offset : self._values_offset] != self._names_block
        ):
            return None
        unpacked = self._values.unpack_from(data, self._values_offset)
        if any(unpacked[index] != count for index, count in self._counts):
            return None
        values = [list(unpacked[s]) for s in self._slices]
        if not all(math.isfinite(v) for field in values for v in field):
            return None
        sec, nanosec = _STAMP.unpack_from(data, len(_LITTLE_ENDIAN))
        return sec * 1_000_000_000 + nanosec, values


def clock_bytes(stamp_ns: int) -> bytes:
    """CDR bytes of a ``rosgraph_msgs/Clock`` at ``stamp_ns`` (ns, >= 0)."""
    return _LITTLE_ENDIAN + _STAMP.pack(*divmod(stamp_ns, 1_000_000_000))
