"""Short-lived ROS clients of the command line: send a setpoint, call the tune service."""

import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from hsv_bringup import stopping
from hsv_controller import loops
from hsv_sim import ros_common as rc

CONTROLLER = 'hsv_controller'  # the node that takes the setpoints
SETTLE = 1.0  # s of unchanged, complete matches before a setpoint is sent


class LiveError(RuntimeError):
    """The graph is not there or refused the request; the message says why."""


def _with_node(name, work):
    with stopping.deferred():
        stopping.rclpy_init()
        node = Node(name)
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


def _wait_for_subscribers(node, publisher, topic, timeout, required=(CONTROLLER,)):
    """Wait until every node named in ``required`` subscribes to ``topic``, every subscription
    of it in the graph is matched (a recorder's, a probe's: the one message is sent once,
    volatile, so a subscription matched later never gets it), and that has held for SETTLE
    seconds without a new subscription, the time for participants discovered a little later
    to add theirs. Returns the required nodes not yet subscribed and matched after
    ``timeout`` (empty when all are)."""

    def missing():
        subscriptions = node.get_subscriptions_info_by_topic(topic)
        absent = sorted(set(required) - {s.node_name for s in subscriptions})
        if not absent and publisher.get_subscription_count() < len(subscriptions):
            absent = ['(a subscription not matched yet)']
        return absent, len(subscriptions)

    deadline = time.monotonic() + timeout
    stable_since, seen = None, -1
    while True:
        absent, count = missing()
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


def publish_setpoint(loop, topic, value, relative, timeout, wait_for=()):
    """Publish a setpoint for ``loop`` ('theta', 'h', 'V'); returns (sent, base).

    The message is sent once the controller and the nodes named in ``wait_for`` (a recorder
    in another container, say, that discovery may find later than the controller) have
    subscribed to ``topic`` and every subscription in the graph is matched.

    A relative value is added to the controller's current setpoint (from its /diagnostics),
    or to the trim if the controller has not reported one. A rejection reported by the
    controller within a second raises LiveError with its reason.
    """

    def work(node):
        seen = {}

        def on_diagnostics(msg):
            for status in msg.status:
                if status.name.startswith('hsv_controller'):
                    seen['controller'] = status
                    if 'rejected setpoint' in status.message:
                        seen['rejection'] = status.message

        trim: dict[str, float] = {}
        node.create_subscription(DiagnosticArray, rc.TOPIC_DIAGNOSTICS, on_diagnostics, 100)
        node.create_subscription(
            JointState,
            rc.TOPIC_TRIM,
            lambda msg: trim.update(zip(msg.name, msg.position, strict=True)),
            rc.LATCHED_QOS,
        )
        publisher = node.create_publisher(Float64, topic, rc.COMMAND_QOS)
        required = (CONTROLLER, *wait_for)
        absent = _wait_for_subscribers(node, publisher, topic, timeout, required)
        if absent:
            hint = ' (is hsv up running?)' if CONTROLLER in absent else ''
            raise LiveError(
                f'no setpoint sent: {", ".join(absent)} not subscribed to {topic} after '
                f'{timeout:g} s{hint}'
            )
        base = 0.0
        tracked = loops.loop(loop)
        if relative:
            key = f'reference {loop}'

            def known():
                status = seen.get('controller')
                return status is not None and any(kv.key == key for kv in status.values)

            if _spin_until(node, known, min(timeout, 2.5)):
                base = float(next(kv.value for kv in seen['controller'].values if kv.key == key))
            elif _spin_until(node, lambda: set(tracked.measured) <= set(trim), 1.0):
                base = tracked.trim_value(trim)
            else:
                raise LiveError('cannot read the current setpoint (no controller status, no trim)')
        sent = base + value if relative else value
        seen.pop('rejection', None)
        publisher.publish(Float64(data=float(sent)))
        if _spin_until(node, lambda: 'rejection' in seen, 1.0):
            raise LiveError(seen['rejection'])
        return sent, base

    return _with_node('hsv_step', work)


def call_tune(timeout):
    """Call /gm_tuner/tune; returns (success, message)."""

    def work(node):
        client = node.create_client(Trigger, '/gm_tuner/tune')
        if not client.wait_for_service(timeout_sec=timeout):
            raise LiveError('service /gm_tuner/tune is not available (is gm_tuner running?)')
        future = client.call_async(Trigger.Request())
        # Short turns: a stop signal is acted on between two (one long wait would hold it).
        _spin_until(node, future.done, timeout)
        if not future.done():
            raise LiveError(f'no answer from /gm_tuner/tune in {timeout:g} s')
        answer = future.result()
        return answer.success, answer.message

    return _with_node('hsv_tune', work)
