"""Who published a message: publisher GIDs, which rclpy 7 (Jazzy) does not give to Python.

A DDS publisher (writer) has a globally unique id, its GID; ``Node.get_publishers_info_by_topic``
lists the GIDs of a topic's publishers with their node names. rcl hands every message it
takes over with the GID of its publisher (``rmw_message_info_t.publisher_gid``), but rclpy's
message info keeps only the timestamps and sequence numbers, and it has no call for the GID of
a publisher of its own. Both are needed to accept messages only from known publishers (a run
takes its nodes' states, not those of another run in the domain), so this module calls the two
C functions through ctypes on the handles rclpy already holds:

- :func:`publisher_gid`: ``rmw_get_gid_for_publisher`` of the loaded RMW implementation;
- :class:`SerializedTaker`: ``rcl_take_serialized_message``, the serialized message with its
  publisher's GID;
- :class:`MessageTaker`: ``rcl_take``, the message (converted by its type's own C code, as
  rclpy converts it) with its publisher's GID.

GIDs are written as hex strings (the 16 bytes of ``rmw_gid_t.data``), as in the run status
(:data:`hsv_sim.contract.run_status.WRITERS`).
"""

import ctypes
from collections.abc import Sequence
from typing import Any

import rclpy
from rclpy.publisher import Publisher
from rclpy.subscription import Subscription

GID_SIZE = 16  # RMW_GID_STORAGE_SIZE in Jazzy
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401  # nothing to take


class _Gid(ctypes.Structure):
    _fields_ = [('implementation_identifier', ctypes.c_char_p), ('data', ctypes.c_uint8 * GID_SIZE)]


class _MessageInfo(ctypes.Structure):
    """rmw_message_info_t (rmw/types.h, Jazzy)."""

    _fields_ = [
        ('source_timestamp', ctypes.c_int64),
        ('received_timestamp', ctypes.c_int64),
        ('publication_sequence_number', ctypes.c_uint64),
        ('reception_sequence_number', ctypes.c_uint64),
        ('publisher_gid', _Gid),
        ('from_intra_process', ctypes.c_bool),
    ]


class _Allocator(ctypes.Structure):
    """rcutils_allocator_t."""

    _fields_ = [
        ('allocate', ctypes.c_void_p),
        ('deallocate', ctypes.c_void_p),
        ('reallocate', ctypes.c_void_p),
        ('zero_allocate', ctypes.c_void_p),
        ('state', ctypes.c_void_p),
    ]


class _ByteArray(ctypes.Structure):
    """rcutils_uint8_array_t, i.e. rcl_serialized_message_t."""

    _fields_ = [
        ('buffer', ctypes.POINTER(ctypes.c_uint8)),
        ('buffer_length', ctypes.c_size_t),
        ('buffer_capacity', ctypes.c_size_t),
        ('allocator', _Allocator),
    ]


_libraries: dict[str, ctypes.CDLL] = {}


def _library(name: str) -> ctypes.CDLL:
    """A library rclpy has loaded (found by its name among the loaded ones), prototyped."""
    if not _libraries:
        rcl = ctypes.CDLL('librcl.so')
        rcl.rcl_publisher_get_rmw_handle.restype = ctypes.c_void_p
        rcl.rcl_publisher_get_rmw_handle.argtypes = [ctypes.c_void_p]
        rcl.rcl_take_serialized_message.restype = ctypes.c_int32
        rcl.rcl_take.restype = ctypes.c_int32
        rcl.rcl_take.argtypes = [
            ctypes.c_void_p,
            ctypes.c_void_p,
            ctypes.POINTER(_MessageInfo),
            ctypes.c_void_p,
        ]
        rcl.rcl_take_serialized_message.argtypes = [
            ctypes.c_void_p,
            ctypes.POINTER(_ByteArray),
            ctypes.POINTER(_MessageInfo),
            ctypes.c_void_p,
        ]
        rmw = ctypes.CDLL(f'lib{rclpy.get_rmw_implementation_identifier()}.so')
        rmw.rmw_get_gid_for_publisher.restype = ctypes.c_int32
        rmw.rmw_get_gid_for_publisher.argtypes = [ctypes.c_void_p, ctypes.POINTER(_Gid)]
        rcutils = ctypes.CDLL('librcutils.so')
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_uint8_array_init.restype = ctypes.c_int32
        rcutils.rcutils_uint8_array_init.argtypes = [
            ctypes.POINTER(_ByteArray),
            ctypes.c_size_t,
            ctypes.POINTER(_Allocator),
        ]
        rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_ByteArray)]
        _libraries.update(rcl=rcl, rmw=rmw, rcutils=rcutils)
    return _libraries[name]


def gid_text(gid: bytes | Sequence[int]) -> str:
    """A GID (bytes, a list of ints, rclpy's ``TopicEndpointInfo.endpoint_gid``) as hex."""
    return bytes(gid)[:GID_SIZE].hex()


def publisher_gid(publisher: Publisher) -> str:
    """The GID of an rclpy ``Publisher`` (hex)."""
    gid = _Gid()
    with publisher.handle:
        rmw_handle = _library('rcl').rcl_publisher_get_rmw_handle(publisher.handle.pointer)
        if not rmw_handle or _library('rmw').rmw_get_gid_for_publisher(rmw_handle, gid) != 0:
            raise RuntimeError(f'no GID for the publisher of {publisher.topic_name}')
    return gid_text(gid.data)


class SerializedTaker:
    """Takes the messages of one rclpy subscription (created with ``raw=True``) as
    (serialized bytes, publisher GID hex) pairs, for one thread at a time."""

    def __init__(self, subscription: Subscription) -> None:
        self.subscription = subscription
        self._buffer = _ByteArray()
        allocator = _library('rcutils').rcutils_get_default_allocator()
        if _library('rcutils').rcutils_uint8_array_init(self._buffer, 0, allocator) != 0:
            raise MemoryError('cannot set up a serialized message buffer')
        self._info = _MessageInfo()

    def take(self) -> tuple[bytes, str] | None:
        """The next message and its publisher's GID, or None if there is none."""
        with self.subscription.handle:
            result = _library('rcl').rcl_take_serialized_message(
                self.subscription.handle.pointer, self._buffer, self._info, None
            )
        if result == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            return None
        if result != RCL_RET_OK:
            raise RuntimeError(f'taking from {self.subscription.topic_name} failed ({result})')
        data = ctypes.string_at(self._buffer.buffer, self._buffer.buffer_length)
        return data, gid_text(self._info.publisher_gid.data)

    def close(self) -> None:
        if self._buffer.buffer:
            _library('rcutils').rcutils_uint8_array_fini(self._buffer)
            self._buffer = _ByteArray()


def _capsule_function(capsule: object, prototype: Any) -> Any:
    """The C function in a type support's PyCapsule, callable through ``prototype``."""
    pointer = ctypes.pythonapi.PyCapsule_GetPointer
    pointer.restype, pointer.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    return prototype(pointer(capsule, None))


class MessageTaker:
    """Takes the messages of one rclpy subscription as (message, publisher GID hex) pairs.

    ``rcl_take`` into a C message made, converted to Python and destroyed by the message
    type's own functions (those rclpy's take calls), for one thread at a time.
    """

    def __init__(self, subscription: Subscription) -> None:
        self.subscription = subscription
        support: Any = type(subscription.msg_type)  # a generated message class
        support.__import_type_support__()
        self._create = _capsule_function(
            support._CREATE_ROS_MESSAGE, ctypes.CFUNCTYPE(ctypes.c_void_p)
        )
        self._destroy = _capsule_function(
            support._DESTROY_ROS_MESSAGE, ctypes.CFUNCTYPE(None, ctypes.c_void_p)
        )
        self._to_python = _capsule_function(
            support._CONVERT_TO_PY, ctypes.PYFUNCTYPE(ctypes.py_object, ctypes.c_void_p)
        )
        self._info = _MessageInfo()

    def take(self) -> tuple[Any, str] | None:
        """The next message and its publisher's GID, or None if there is none."""
        message = self._create()
        try:
            with self.subscription.handle:
                result = _library('rcl').rcl_take(
                    self.subscription.handle.pointer, message, self._info, None
                )
            if result == RCL_RET_SUBSCRIPTION_TAKE_FAILED:
                return None
            if result != RCL_RET_OK:
                raise RuntimeError(f'taking from {self.subscription.topic_name} failed ({result})')
            return self._to_python(message), gid_text(self._info.publisher_gid.data)
        finally:
            self._destroy(message)
