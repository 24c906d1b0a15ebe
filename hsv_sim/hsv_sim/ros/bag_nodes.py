"""Support of the bag nodes (``hsv_recorder``, ``hsv_replay``): typed parameters, the process
around the node, their /diagnostics messages.

Parameters are declared with dynamic typing (:func:`hsv_sim.ros.runtime.declare`), so that
``-p rate:=2`` (an integer) is accepted for a float and ``-p rate:=fast`` gets a clear message.
The process stops cleanly on SIGINT/SIGTERM and prints start-up errors as one line.
"""

import signal
import sys
import threading
from collections.abc import Callable
from typing import Any, Protocol, TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hsv_bag.errors import BagError
from rclpy.node import Node
from rclpy.parameter import Parameter

from hsv_sim.contract import run_status
from hsv_sim.ros import runtime as rc


class _Destroyable(Protocol):
    def destroy_node(self) -> None: ...


# A node, or nodes of one process destroyed together (hsv_sim.ros.recording_plant).
NodeType = TypeVar('NodeType', bound=_Destroyable)

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def diagnostic_array(
    stamp_ns: int, name: str, level: bytes, message: str, values: dict[str, object]
) -> DiagnosticArray:
    """One-status DiagnosticArray stamped ``stamp_ns`` (simulation time); ``values`` a dict
    (with the run id of the node's launch, :func:`hsv_sim.contract.run_status.with_run_id`)."""
    values = run_status.with_run_id(values)
    array = DiagnosticArray()
    array.header.stamp.sec, array.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    status = DiagnosticStatus(
        level=level,
        name=name,
        message=message,
        hardware_id=name,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )
    array.status = [status]
    return array


def parameter(node: Node, name: str, default: object, kind: str, description: str = '') -> Any:
    """Declare ``name`` and return its value as ``kind``: 'float', 'int', 'str', 'bool' or
    'str list' (an empty list and the default's blanks give [])."""
    value = rc.declare(node, name, default, description).value
    found = node.get_parameter(name).type_
    if kind == 'int':
        if found != Parameter.Type.INTEGER:
            raise BagError(f'parameter {name} must be an integer, not {found.name.lower()}')
        return int(value)
    if kind == 'str list':
        if found == Parameter.Type.STRING_ARRAY:
            return [str(v) for v in value if str(v)]
        if found in (Parameter.Type.NOT_SET,) or (hasattr(value, '__len__') and not len(value)):
            return []
        raise BagError(f'parameter {name} must be a list of strings, not {found.name.lower()}')
    try:
        return rc.typed_value(node.get_parameter(name), kind)
    except ValueError as exc:
        raise BagError(str(exc)) from None


def run_node(
    name: str,
    create: Callable[[], NodeType],
    body: Callable[[NodeType, threading.Event], int],
    args: list[str] | None = None,
) -> int:
    """Run one node in this process and return its exit code.

    rclpy's own signal handlers are off: SIGINT and SIGTERM set the ``stop`` event instead, so
    that ``body(node, stop)`` can finish its work (drain, close the bag) before returning its
    exit code. ``create()`` builds the node; a BagError from it is printed as one line
    (``name: error: ...``) and gives exit code 1.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    try:
        try:
            node = create()
        except BagError as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            return 1
        try:
            return body(node, stop)
        except BagError as exc:
            print(f'{name}: error: {exc}', file=sys.stderr)
            return 1
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()
