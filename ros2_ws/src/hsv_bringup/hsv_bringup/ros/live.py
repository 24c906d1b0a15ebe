"""Short-lived ROS clients of the command line: send a setpoint, call the tune service.

They read the state of the run from the run-status contract (:mod:`hsv_sim.contract.run_status`).
"""

import time
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import rclpy
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

from hsv_bringup.ros import stopping
from hsv_controller import loops

CONTROLLER = 'hsv_controller'  # the node that takes the setpoints
SETTLE = 1.0  # s of unchanged, complete matches before a setpoint is sent


Result = TypeVar('Result')


class LiveError(RuntimeError):
    """The graph is not there or refused the request; the message says why."""


def _with_node(name: str, work: Callable[[Node], Result], namespace: str = '') -> Result:
    with stopping.deferred():
        stopping.rclpy_init()
        node = Node(name, namespace=namespace or None)
    try:
        return work(node)
    finally:
        with stopping.deferred():
            node.destroy_node()
            rclpy.try_shutdown()


def _spin_until(node, predicate, timeout):
    deadline = time.monotonic() + timeout
    while not predicate() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return predicate()


def unmatched(
    node: Node, publisher: Any, topic: str, required: Sequence[str] = (CONTROLLER,)
) -> tuple[list[str], int]:
    """(what ``publisher`` of ``topic`` does not reach yet, the subscriptions of ``topic`` in
    the graph): the nodes named in ``required`` that do not subscribe to it, or, once they
    all do, '(a subscription not matched yet)' while the publisher has matched fewer
    subscriptions than the graph shows (a reader that sees a publisher is not yet one the
    publisher sends to: a volatile message sent now never reaches it). Reads the graph only:
    callable from any thread, the node spun or not."""
    subscriptions = node.get_subscriptions_info_by_topic(topic)
    absent = sorted(set(required) - {s.node_name for s in subscriptions})
    if not absent and publisher.get_subscription_count() < len(subscriptions):
        absent = ['(a subscription not matched yet)']
    return absent, len(subscriptions)


def _wait_for_subscribers(node, publisher, topic, timeout, required=(CONTROLLER,)):
    """Wait until every node named in ``required`` subscribes to ``topic``, every subscription
    of it in the graph is matched (a recorder's, a probe's: the one message is sent once,
    volatile, so a subscription matched later never gets it), and that has held for SETTLE
    seconds without a new subscription, the time for participants discovered a little later
    to add theirs. Returns the required nodes not yet subscribed and matched after
    ``timeout`` (empty when all are)."""
    deadline = time.monotonic() + timeout
    stable_since, seen = None, -1
    while True:
        absent, count = unmatched(node, publisher, topic, required)
        now = time.monotonic()
        if absent:
            stable_since = None
        elif stable_since is None or count != seen:
            stable_since, seen = now, count
        elif now - stable_since >= SETTLE:
            return []
        if now >= deadline:
            return absent or ['(the subscriptions kept changing)']
        rclpy.spin_once(node, timeout_sec=0.05)


def _controller_status(node):
    """A dict holding, once it arrives, the controller's newest run status under 'status'."""
    seen = {}

    def on_status(msg: Any) -> None:
        try:
            status = rs.decode(msg.data)
        except rs.StatusError:
            return
        if status[rs.NODE] == CONTROLLER:
            seen['status'] = status

    node.create_subscription(String, rc.TOPIC_STATUS, on_status, rc.STATUS_READER_QOS)
    return seen


def publish_setpoint(
    loop: str,
    topic: str,
    value: float,
    relative: bool,
    timeout: float,
    wait_for: Sequence[str] = (),
    namespace: str = '',
) -> tuple[float, float]:
    """Publish a setpoint for ``loop`` ('theta', 'h', 'V') on ``topic`` (relative: in
    ``namespace``, the vehicle's); returns (sent, base).

    The message is sent once the controller and the nodes named in ``wait_for`` (a recorder
    in another container, say, that discovery may find later than the controller) have
    subscribed to ``topic`` and every subscription in the graph is matched.

    A relative value is added to the controller's current setpoint (from its run status), or
    to the trim if the controller has not reported one. A rejection the controller's status
    reports within a second raises LiveError with its reason.
    """

    def work(node: Node) -> tuple[float, float]:
        seen = _controller_status(node)
        trim: dict[str, float] = {}

        def on_trim(msg: JointState) -> None:
            trim.update(zip(msg.name, msg.position, strict=True))

        node.create_subscription(JointState, rc.TOPIC_TRIM, on_trim, rc.LATCHED_QOS)
        publisher = node.create_publisher(Float64, topic, rc.COMMAND_QOS)
        resolved = publisher.topic_name
        required = (CONTROLLER, *wait_for)
        absent = _wait_for_subscribers(node, publisher, resolved, timeout, required)
        if absent:
            hint = ' (is hsv up running?)' if CONTROLLER in absent else ''
            raise LiveError(
                f'no setpoint sent: {", ".join(absent)} not subscribed to {resolved} after '
                f'{timeout:g} s{hint}'
            )

        def references():
            return (seen.get('status') or {}).get(rs.REFERENCES) or {}

        def rejected():
            return (seen.get('status') or {}).get(rs.REJECTED, {}).get(resolved, 0)

        _spin_until(node, lambda: 'status' in seen, min(timeout, 2.5))
        base = 0.0
        tracked = loops.LAW.loop(loop)
        if relative:
            if loop in references():
                base = float(references()[loop])
            elif _spin_until(node, lambda: set(tracked.measured) <= set(trim), 1.0):
                base = tracked.trim_value(trim)
            else:
                raise LiveError('cannot read the current setpoint (no controller status, no trim)')
        sent = base + value if relative else value
        before = rejected()
        publisher.publish(Float64(data=float(sent)))
        if _spin_until(node, lambda: rejected() > before, 1.0):
            reason = seen['status'][rs.LAST_REJECTION]['reason']
            raise LiveError(f'{CONTROLLER} rejected setpoint: {reason}')
        return sent, base

    return _with_node('hsv_step', work, namespace)


def controller_gains(timeout: float, namespace: str = '') -> dict[str, float]:
    """The gains the controller flies (name -> value), from its run status."""

    def work(node: Node) -> dict[str, float]:
        seen = _controller_status(node)
        if not _spin_until(node, lambda: 'status' in seen, timeout):
            raise LiveError(f'no run status from {CONTROLLER} in {timeout:g} s')
        return dict(seen['status'][rs.GAINS])

    return _with_node('hsv_tune', work, namespace)


def call_tune(timeout: float, namespace: str = '') -> tuple[bool, str]:
    """Call the tune service of gm_tuner (in ``namespace``); returns (success, message)."""

    def work(node: Node) -> tuple[bool, str]:
        client = node.create_client(Trigger, 'gm_tuner/tune')
        name = node.resolve_service_name('gm_tuner/tune')
        if not client.wait_for_service(timeout_sec=timeout):
            raise LiveError(f'service {name} is not available (is gm_tuner running?)')
        future = client.call_async(Trigger.Request())
        # Short turns: a stop signal is acted on between two (one long wait would hold it).
        _spin_until(node, future.done, timeout)
        if not future.done():
            raise LiveError(f'no answer from {name} in {timeout:g} s')
        answer = future.result()
        return answer.success, answer.message

    return _with_node('hsv_tune', work, namespace)
