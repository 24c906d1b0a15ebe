"""ROS glue shared by the nodes: topic names, QoS, message conversion, diagnostics.

This and :mod:`hsv_sim.ros.endpoint_ids` are the only modules of hsv_sim besides the node modules
that import ROS; the numerics (model, trim, linearization, integration) never do. Names follow
docs/ros_interface.md.
"""

import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from hsv_bag.errors import BagError
from hsv_bag.ros import messages
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from hsv_bag import cdr
from hsv_sim import ranges
from hsv_sim.contract import interface, run_status
from hsv_sim.contract.params_file import exit_on_bad_params_file
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.ros import endpoint_ids
from hsv_sim.ros.input_sources import IdentifiedSubscription

if TYPE_CHECKING:
    from hsv_sim.trim import TrimPoint

# The names come from the one table of hsv_sim.contract.interface (shared with the bags and the
# tools).
TOPIC_CLOCK = interface.CLOCK
TOPIC_STATE = interface.STATE
TOPIC_TRIM = interface.TRIM
TOPIC_ACTUATORS = interface.ACTUATORS
TOPIC_DIAGNOSTICS = interface.DIAGNOSTICS
TOPIC_STATUS = interface.STATUS
TRIM_NAMES = interface.TRIM_NAMES
ACTUATOR_NAMES = interface.ACTUATOR_NAMES

# Reliable with a deep history: in lockstep nothing may be dropped, and a recorder that falls
# behind for a moment must still receive every sample.
STREAM_QOS = QoSProfile(
    depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
# Setpoints: deep enough that a burst of 1000 commands is absorbed without loss.
COMMAND_QOS = QoSProfile(
    depth=2000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)
# The trim is latched: late joiners (controller, tuner, recorder) get it on subscription.
LATCHED_QOS = QoSProfile(
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# The run status: each node's newest status kept for late subscribers; a reader keeps a few
# (one per node of the run).
STATUS_QOS = LATCHED_QOS
STATUS_READER_QOS = QoSProfile(
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    history=HistoryPolicy.KEEP_LAST,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# The project's services keep up to this many requests waiting (rclpy's default, 10, drops
# the rest of a burst unanswered); each is answered, done or refused as busy.
SERVICE_QOS = QoSProfile(
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
)

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR
STALE = DiagnosticStatus.STALE


def level_number(level: bytes | int) -> int:
    """DiagnosticStatus.level as an int (rclpy gives the byte field as a bytes object)."""
    return int.from_bytes(level, 'little') if isinstance(level, bytes) else int(level)


def level_name(level: bytes | int) -> str:
    return {0: 'OK', 1: 'WARN', 2: 'ERROR', 3: 'STALE'}.get(level_number(level), str(level))


def nanoseconds(seconds: float) -> int:
    """Simulation time in integer nanoseconds (the stamps' exact representation)."""
    return int(round(seconds * 1e9))


def stamp(seconds: float) -> Time:
    """builtin_interfaces/Time for a simulation time in seconds."""
    return stamp_from_nanoseconds(nanoseconds(seconds))


def stamp_from_nanoseconds(total: int) -> Time:
    """builtin_interfaces/Time for a simulation time in nanoseconds (>= 0)."""
    return Time(sec=total // 1_000_000_000, nanosec=total % 1_000_000_000)


def stamp_seconds(time_msg: Any) -> float:
    return time_msg.sec + time_msg.nanosec * 1e-9


def stamp_nanoseconds(time_msg: Any) -> int:
    return time_msg.sec * 1_000_000_000 + time_msg.nanosec


def state_message(
    seconds: float, x: Sequence[float] | np.ndarray, x_dot: Sequence[float] | np.ndarray
) -> JointState:
    """/hsv/state: name = V, alpha, q, h, theta, beta, beta_dot; position x; velocity x'."""
    msg = JointState()
    msg.header.stamp = stamp(seconds)
    msg.name = list(STATE_NAMES)
    msg.position = [float(v) for v in x]
    msg.velocity = [float(v) for v in x_dot]
    return msg


def named_values(msg: JointState, names: Sequence[str], field: str = 'position') -> list[float]:
    """The values of ``names`` in a JointState, in that order; ValueError naming what is wrong."""
    values = list(getattr(msg, field))
    if len(values) != len(msg.name):
        raise ValueError(f'{len(msg.name)} names but {len(values)} {field} values')
    lookup = dict(zip(msg.name, values, strict=True))
    missing = [name for name in names if name not in lookup]
    if missing:
        raise ValueError(f'missing {missing} in names {list(msg.name)}')
    result = [float(lookup[name]) for name in names]
    bad = [name for name, value in zip(names, result, strict=True) if not math.isfinite(value)]
    if bad:
        raise ValueError(f'non-finite {field} for {bad}')
    return result


def trim_values(msg: JointState) -> dict[str, float]:
    """{name: value} of a /hsv/trim message (TRIM_NAMES); ValueError naming what is wrong."""
    return dict(zip(TRIM_NAMES, named_values(msg, TRIM_NAMES), strict=True))


def checked_trim(msg: JointState) -> dict[str, float]:
    """:func:`trim_values` of a message that must also be a plausible level trim inside the
    envelope (:func:`hsv_sim.ranges.trim_violation`); ValueError naming what is wrong."""
    values = trim_values(msg)
    implausible = ranges.trim_violation(values)
    if implausible:
        raise ValueError(implausible)
    return values


def trim_message(seconds: float, trim_point: 'TrimPoint') -> JointState:
    """/hsv/trim: the trim point (V, alpha, q, h, theta, beta, delta_e, beta_c)."""
    msg = JointState()
    msg.header.stamp = stamp(seconds)
    msg.name = list(TRIM_NAMES)
    x, u = trim_point.x, trim_point.u
    msg.position = [float(v) for v in (*x[:6], u[0], u[1])]
    return msg


# The lockstep hot path writes and reads its three messages (/hsv/state, /hsv/actuators,
# /clock) as CDR bytes: building a message object and converting it to C and back cost more
# than the simulation step (docs/ros_interface.md, "Modes of time"). What arrives in another layout
# (another publisher's names or order, padding bytes left as they were) is decoded in full.
STATE_LAYOUT = cdr.JointStateLayout(STATE_NAMES, ('position', 'velocity'))
ACTUATOR_LAYOUT = cdr.JointStateLayout(ACTUATOR_NAMES, ('position',))


def state_bytes(stamp_ns: int, x: Sequence[float], x_dot: Sequence[float]) -> bytes:
    """The CDR bytes of :func:`state_message` at ``stamp_ns`` (ns)."""
    return STATE_LAYOUT.encode(stamp_ns, x, x_dot)


def actuator_bytes(stamp_ns: int, u: Sequence[float] | np.ndarray) -> bytes:
    """The CDR bytes of /hsv/actuators at ``stamp_ns`` (ns): name = delta_e, beta_c; position u."""
    return ACTUATOR_LAYOUT.encode(stamp_ns, u)


clock_bytes = cdr.clock_bytes


def received_stamp(data: bytes) -> int:
    """The stamp (ns) of the CDR bytes of a received stamped message; ValueError if none."""
    total = cdr.leading_stamp(data)
    if total is None or total < 0:
        raise ValueError('the message has no readable stamp')
    return total


def received_values(data: bytes, layout: cdr.JointStateLayout) -> list[list[float]]:
    """The values of ``layout.names`` in each of ``layout.filled`` of the CDR bytes of a
    received JointState, as :func:`named_values` gives them (ValueError naming what is
    wrong)."""
    values = layout.decode(data)
    if values is not None:
        return values[1]
    try:
        msg = messages.decode('sensor_msgs/msg/JointState', data)
    except BagError as exc:
        raise ValueError(str(exc)) from None
    return [named_values(msg, layout.names, field) for field in layout.filled]


def status_prefix(node: Node) -> str:
    """How a node names itself on /diagnostics: its full name without the leading slash
    (``hsv_plant``; ``a/hsv_plant`` in namespace ``/a``), so that vehicles are told apart."""
    return node.get_fully_qualified_name().lstrip('/')


# Publishers every rclpy node has; not part of the run's data.
_INFRASTRUCTURE_TOPICS = ('/rosout', '/parameter_events')


def writer_gids(node: Node) -> dict[str, str]:
    """{topic: GID hex} of ``node``'s publishers (the WRITERS of its run status)."""
    return {
        publisher.topic_name: endpoint_ids.publisher_gid(publisher)
        for publisher in node.publishers
        if publisher.topic_name not in _INFRASTRUCTURE_TOPICS
    }


class MatchedSubscriptions:
    """The subscriptions matched by some publishers of a node, by topic, as the publishers see
    them (a subscriber that sees a publisher is not yet one that the publisher sends to)."""

    def __init__(self, *publishers: Publisher) -> None:
        self._publishers = publishers
        self.counts: dict[str, int] = {}

    def changed(self) -> bool:
        """Poll the counts; True if they changed since the last poll."""
        counts = {p.topic_name: p.get_subscription_count() for p in self._publishers}
        changed, self.counts = counts != self.counts, counts
        return changed


class DiagnosticsReporter:
    """Publishes one named DiagnosticStatus on /diagnostics (diagnostic_msgs/DiagnosticArray),
    and with each report the node's run status (:mod:`hsv_sim.contract.run_status`) on
    /hsv/status."""

    def __init__(
        self,
        node: Node,
        status_name: str,
        stamp_source: Callable[[], Time] | None = None,
        values_source: Callable[[], Mapping[str, object]] | None = None,
        run_status: Callable[[], str] | None = None,
    ) -> None:
        """stamp_source: callable returning the stamp (default: the node's clock, sim time
        in nodes with use_sim_time; the plant passes its own simulation time).
        values_source: callable returning key-values attached to every report.
        run_status: callable returning the node's run-status text, published with every
        report (the same events, for programs)."""
        self._node = node
        self._stamp_source = stamp_source or (lambda: node.get_clock().now().to_msg())
        self._values_source = values_source or dict
        self._run_status = run_status
        self._name = f'{status_prefix(node)}: {status_name}'
        self._publisher = node.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 100)
        self._status_publisher = (
            node.create_publisher(String, TOPIC_STATUS, STATUS_QOS) if run_status else None
        )
        self.level = OK
        self.message = 'starting'

    def report(self, level: bytes | int, message: str, **values: object) -> None:
        """Publish a status now; WARN and ERROR are also logged (both shortened)."""
        message = shorten(message)
        self.level, self.message = level, message
        status = DiagnosticStatus(
            level=level, name=self._name, message=message, hardware_id=status_prefix(self._node)
        )
        values = run_status.with_run_id({**self._values_source(), **values})
        status.values = [KeyValue(key=str(k), value=shorten(str(v))) for k, v in values.items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self._stamp_source()
        self._publisher.publish(array)
        if self._status_publisher is not None and self._run_status is not None:
            self._status_publisher.publish(String(data=self._run_status()))
        if level == WARN:
            self._node.get_logger().warning(message)
        elif level == ERROR:
            self._node.get_logger().error(message)


# What /diagnostics, the logs and a parameter set's answer may quote of a text the user gave.
ECHO_LIMIT = 300  # characters


def shorten(text: str, limit: int = ECHO_LIMIT) -> str:
    """``text`` cut to ``limit`` characters, saying how long it was (a 100 000-character
    parameter must not be echoed whole into every log and status)."""
    if len(text) <= limit:
        return text
    return f'{text[:limit]}... ({len(text)} characters)'


def declare(node: Node, name: str, default: object, description: str) -> Parameter:
    """Declare a parameter with a description (shown by ``ros2 param describe``)."""
    # Dynamic typing so that every set reaches the node's validator, which rejects a wrong type
    # with a reason and reports it on /diagnostics (the built-in check would only log it).
    descriptor = ParameterDescriptor(description=description, dynamic_typing=True)
    return node.declare_parameter(name, default, descriptor)


def parameter_result(reason: str | None = None) -> SetParametersResult:
    """SetParametersResult: accepted when reason is None, else rejected with the reason."""
    return SetParametersResult(successful=reason is None, reason=shorten(reason or ''))


def typed_value(parameter: Parameter, expected: str) -> Any:
    """The parameter's value if of the expected kind ('float', 'str', 'bool'), else ValueError.

    Integers are accepted where floats are expected (``ros2 param set ... 1`` sends an int).
    """
    value = parameter.value
    kind = parameter.type_
    if expected == 'float' and kind in (Parameter.Type.DOUBLE, Parameter.Type.INTEGER):
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f'parameter {parameter.name} must be finite, not {value}')
        return value
    if expected == 'str' and kind == Parameter.Type.STRING:
        return value
    if expected == 'bool' and kind == Parameter.Type.BOOL:
        return value
    raise ValueError(f'parameter {parameter.name} must be a {expected}, not {kind.name.lower()}')


# Lockstep hot path: how long a callback may keep serving its own subscription before it
# returns to the executor (services, parameters, timers and other topics wait at most this).
HOT_PATH_BUDGET = 0.05  # s
# ... and how long it polls for the answer before it sleeps in a wait: in lockstep the answer
# usually comes within this, and a process that keeps running (yielding the CPU to any other
# that needs it) takes it far sooner than one woken from a sleep, above all on a VM, where an
# idle vCPU must first be rescheduled by the host. Measured: lockstep runs 25-35 % faster.
HOT_PATH_SPIN = 0.0003  # s


class SubscriptionPoller:
    """Takes the next message of one subscription without going through the executor.

    rclpy's executor rebuilds its wait set over every entity of the node (parameter services,
    timers, ...) for each message, which costs more than the simulation step itself. In
    lockstep the plant and the controller answer each other one message at a time, so after
    each answer they wait on just that subscription with a wait set built once. The
    subscription is an :class:`hsv_sim.ros.input_sources.IdentifiedSubscription` (each message
    comes with its publisher's GID); its callback must run in a single-threaded executor
    (nothing else takes from the subscription).
    """

    def __init__(
        self,
        node: Node,
        subscription: IdentifiedSubscription,
        idle: Callable[[], bool] | None = None,
    ) -> None:
        """idle: a callable doing a small piece of other work (a few microseconds) while the
        answer has not come, True if it did some (it is called again), False once it has
        none; None: none (set :attr:`idle` later to give some)."""
        self._subscription = subscription
        self._wait_set = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        self.idle = idle

    def take(self, timeout: float) -> tuple[Any, str] | None:
        """The next (message, publisher GID), waiting at most ``timeout`` s; None if none came."""
        taken = self._subscription.take_message()
        if taken is not None or timeout <= 0.0:
            return taken
        started = time.monotonic()
        # The idle work first, one piece between two looks at the subscription (an answer
        # waits at most one piece); the polling counts from when it runs out.
        while self.idle is not None and time.monotonic() - started < timeout and self.idle():
            taken = self._subscription.take_message()
            if taken is not None:
                return taken
        polling_until = time.monotonic() + min(timeout, HOT_PATH_SPIN)
        while time.monotonic() < polling_until:
            os.sched_yield()
            taken = self._subscription.take_message()
            if taken is not None:
                return taken
        handle = self._subscription.handle
        self._wait_set.clear_entities()
        self._wait_set.add_subscription(handle)
        self._wait_set.wait(max(int((timeout - (time.monotonic() - started)) * 1e9), 0))
        if handle.pointer in self._wait_set.get_ready_entities('subscription'):
            return self._subscription.take_message()
        return None

    def serve(
        self,
        first: tuple[Any, str],
        handle: Callable[[Any, str], object],
        keep_going: Callable[[], bool],
    ) -> None:
        """handle(message, gid) for ``first``, then for each further message while
        keep_going() and the budget last; returns to the executor when either ends or no
        message comes in time."""
        deadline = time.monotonic() + HOT_PATH_BUDGET
        taken: tuple[Any, str] | None = first
        while taken is not None:
            handle(*taken)
            remaining = deadline - time.monotonic()
            if remaining <= 0.0 or not keep_going():
                return
            taken = self.take(remaining)


def run_node(
    node_class: Callable[[], Node],
    args: list[str] | None = None,
    user_errors: tuple[type[BaseException], ...] = (ValueError,),
    executor_class: Callable[[], Executor] | None = None,
    turn_period: float = 0.0,
) -> None:
    """The body of a node's ``main()``: init, spin until Ctrl-C or shutdown, clean up.

    A ``user_errors`` exception while the node starts (a bad parameter given on the command
    line) is printed as one line and exits with code 2. The executor is shut down before the
    node is destroyed and rclpy is shut down, or the process aborts at exit.

    turn_period (s): if > 0, the executor waits at least this long between two turns. For a
    node that answers services but need not see every message at once: with ``use_sim_time``,
    every /clock tick of a lockstep run (thousands per second) would otherwise cost a turn of
    the executor, CPU taken from the plant and the controller; the clock's subscription keeps
    only the newest tick, so a slower executor loses nothing it needs.
    """
    exit_on_bad_params_file(os.path.basename(sys.argv[0]), args)
    rclpy.init(args=args)
    executor = (executor_class or SingleThreadedExecutor)()
    node = None
    try:
        node = node_class()
        executor.add_node(node)
        if turn_period > 0.0:
            while rclpy.ok():
                executor.spin_once(timeout_sec=0.1)
                time.sleep(turn_period)
        else:
            executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except user_errors as exc:
        name = node.get_name() if node is not None else node_class.__name__
        print(f'{name}: error: {exc}', flush=True)
        raise SystemExit(2) from None
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
