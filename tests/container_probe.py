"""A probe of the container test, run inside a container of the compose project (the image's
Python, the project's packages): what the graph publishes, as another container sees it.

    python3 container_probe.py listen OUT.jsonl [--no-clock]   every message of the project's
                                       topics (but /clock), one JSON object a line, until
                                       SIGINT/SIGTERM
    python3 container_probe.py params NODE NAME...   the node's parameters as one JSON object

Lines of ``listen``: ``{"topic": ..., "stamp": ns, ...}`` with ``names`` and ``position``
(JointState), ``data`` (Float64), ``clock`` (Clock, ns) or ``status`` (DiagnosticArray: name,
level, message, values); ``after`` is the stamp of the newest /hsv/state received before
(so that a setpoint without a stamp can be placed in simulation time), ``wall`` the wall
time of reception (ns). A ``{"ready": true}``
line says that the subscriptions exist; ``{"end": counts}`` closes the file.
"""

import json
import signal
import sys
import threading
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hsv_sim.contract.interface import qualified
from hsv_sim.ros import runtime as rc
from rcl_interfaces.srv import GetParameters
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

from hsv_controller import loops

TOPICS = {
    qualified(rc.TOPIC_CLOCK): (Clock, rc.STREAM_QOS),
    qualified(rc.TOPIC_STATE): (JointState, rc.STREAM_QOS),
    qualified(rc.TOPIC_ACTUATORS): (JointState, rc.STREAM_QOS),
    qualified(rc.TOPIC_TRIM): (JointState, rc.LATCHED_QOS),
    rc.TOPIC_DIAGNOSTICS: (DiagnosticArray, rc.STREAM_QOS),
    # The run-status contract (JSON text): every topic of the interface has its reader here,
    # so that a replay waiting for one subscriber per topic starts.
    qualified(rc.TOPIC_STATUS): (String, rc.STATUS_READER_QOS),
    **{topic: (Float64, rc.COMMAND_QOS) for topic in loops.LAW.setpoint_topics()},
}


def as_record(topic, msg, after):
    """The JSON-ready content of one message."""
    record = {'topic': topic, 'after': after, 'wall': time.time_ns()}
    if isinstance(msg, JointState):
        record.update(
            stamp=rc.stamp_nanoseconds(msg.header.stamp),
            names=list(msg.name),
            position=list(msg.position),
        )
    elif isinstance(msg, Float64):
        record['data'] = msg.data
    elif isinstance(msg, Clock):
        record['clock'] = rc.stamp_nanoseconds(msg.clock)
    elif isinstance(msg, String):
        record['run_status'] = json.loads(msg.data)
    else:
        record['stamp'] = rc.stamp_nanoseconds(msg.header.stamp)
        record['status'] = [
            {
                'name': status.name,
                'level': rc.level_number(status.level),
                'message': status.message,
                'values': {kv.key: kv.value for kv in status.values},
            }
            for status in msg.status
        ]
    return record


class Listener(Node):
    """Writes every message of TOPICS to ``stream``, flushed per executor turn."""

    def __init__(self, stream, topics):
        super().__init__('container_test_probe')
        self.stream = stream
        self.counts = dict.fromkeys(topics, 0)
        self.last_state = None
        for topic, (message_type, qos) in topics.items():
            self.create_subscription(
                message_type, topic, lambda msg, topic=topic: self.on_message(topic, msg), qos
            )
        self.write({'ready': True})

    def on_message(self, topic, msg):
        self.counts[topic] += 1
        self.write(as_record(topic, msg, self.last_state))
        if topic == qualified(rc.TOPIC_STATE):
            self.last_state = rc.stamp_nanoseconds(msg.header.stamp)

    def write(self, record):
        self.stream.write(json.dumps(record) + '\n')


def listen(path, clock=True):
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    with open(path, 'w', encoding='utf-8') as stream:
        topics = {t: v for t, v in TOPICS.items() if clock or t != qualified(rc.TOPIC_CLOCK)}
        node = Listener(stream, topics)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stop.is_set():
                executor.spin_once(timeout_sec=0.1)
                stream.flush()
        except ExternalShutdownException:
            pass
        node.write({'end': node.counts})
        executor.shutdown()
        node.destroy_node()
    rclpy.try_shutdown()
    return 0


def params(node_name, names, timeout=30.0):
    rclpy.init()
    node = Node('container_test_params')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        client = node.create_client(GetParameters, f'/{node_name}/get_parameters')
        if not client.wait_for_service(timeout_sec=timeout):
            print(f'probe: no /{node_name}/get_parameters within {timeout} s', file=sys.stderr)
            return 1
        future = client.call_async(GetParameters.Request(names=list(names)))
        executor.spin_until_future_complete(future, timeout_sec=timeout)
        if not future.done():
            print(f'probe: /{node_name}/get_parameters did not answer', file=sys.stderr)
            return 1
        values = [parameter_value_to_python(value) for value in future.result().values]
        print(json.dumps(dict(zip(names, values, strict=True))))
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv):
    if len(argv) in (3, 4) and argv[1] == 'listen' and argv[3:] in ([], ['--no-clock']):
        return listen(argv[2], clock=not argv[3:])
    if len(argv) >= 4 and argv[1] == 'params':
        return params(argv[2], argv[3:])
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main(sys.argv))
