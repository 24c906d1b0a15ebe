"""``hsv_replay``: republish a recorded bag onto the same topics, with its original timing.

Messages go out in log-time order as their recorded CDR bytes (each checked to decode
first), ``1 / rate`` wall seconds per second of recorded simulation time, each topic with the
QoS its recorded publishers offered (transient-local stays transient-local). ``/clock`` comes
from the bag: the recorded ticks, or, for a bag without ``/clock``, one tick per new log
time, published before the messages of that time. With ``setpoints_only`` only the setpoint
topics are replayed, each one when the *live* ``/clock`` reaches its recorded time, to re-fly
a command sequence on a live plant.

Parameters: ``bag`` (directory or .mcap), ``rate`` (> 0), ``start`` (s of simulation time to
skip from the start of the bag), ``loop``, ``topics`` (empty: all), ``setpoints_only``,
``setpoints`` (the control law's setpoint topics, relative: what ``setpoints_only`` replays),
``wait_for_subscribers`` (matched subscriptions per topic to wait for before starting),
``wait_timeout`` (s).

A replay node started in a namespace replays the vehicle of the bag onto that namespace: a
topic recorded under the bag's vehicle namespace (``/hsv/state``, or ``/b/hsv/state`` for a
bag of vehicle ``/b``) goes out under the node's (``/a/hsv/state``); other topics
(``/diagnostics``) keep their names.
"""

import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from hsv_bag.errors import BagError
from hsv_bag.reader import BagReader
from hsv_bag.ros.messages import decode, message_class
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from hsv_bag import qos
from hsv_sim import ranges
from hsv_sim.contract.interface import (
    CLOCK,
    DIAGNOSTICS,
    GLOBAL,
    namespace_of,
    qualified,
    type_mismatch,
)
from hsv_sim.contract.params_file import exit_on_bad_params_file
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.bag_nodes import ERROR, OK, WARN, diagnostic_array, parameter, run_node

NAME = 'hsv_replay'
NS = 1_000_000_000
_LATE_NS = 100_000_000  # behind schedule by more than this: WARN


def replay_qos(offered: str) -> QoSProfile:
    """A publisher profile matching the recorded offers (reliable, durable if all were)."""
    profiles = qos.parse_profiles(offered) if offered else []
    reliable = all(p['reliability'] != 'best_effort' for p in profiles)
    durable = bool(profiles) and all(p['durability'] == 'transient_local' for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=1000,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
    )


def clock_message(time_ns: int) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(int(time_ns), NS)
    return msg


class Replay(Node):
    """Publishes the messages of one bag on schedule; ``finished`` once all are out."""

    def __init__(self, reader: BagReader | None = None, **node_options: Any) -> None:
        """``reader``: an already opened BagReader of the ``bag`` parameter (optional)."""
        super().__init__(NAME, **node_options)
        self._reader = reader
        bag = parameter(self, 'bag', '', 'str')
        self.rate = parameter(self, 'rate', 1.0, 'float')
        start = parameter(self, 'start', 0.0, 'float')
        self.loop = parameter(self, 'loop', False, 'bool')
        topics = parameter(self, 'topics', [''], 'str list')
        self.setpoints_only = parameter(self, 'setpoints_only', False, 'bool')
        # The control law's setpoint topics (relative; hsv_bringup passes the law's).
        self.setpoints = [t for t in parameter(self, 'setpoints', [''], 'str list') if t]
        self.wait_for_subscribers = parameter(self, 'wait_for_subscribers', 0, 'int')
        self.wait_timeout = parameter(self, 'wait_timeout', 30.0, 'float')
        if not bag:
            raise BagError('parameter bag is required (a bag directory or .mcap file)')
        try:
            ranges.check('replay_rate', self.rate, 'rate')
            ranges.check('replay_start', start, 'start')
            ranges.check('subscriber_count', self.wait_for_subscribers, 'wait_for_subscribers')
        except ValueError as exc:
            raise BagError(str(exc)) from None
        self.messages = self._load(bag, topics, start)
        self.publishers_by_topic = {}
        for topic, (type_name, offered) in self.topics.items():
            self.publishers_by_topic[topic] = self.create_publisher(
                message_class(type_name), self._live_name(topic), replay_qos(offered)
            )
        self.diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.live_clock: int | None = None
        if self.setpoints_only:
            self.create_subscription(Clock, CLOCK, self._on_live_clock, 10)
        self.index = 0
        self.started: float | None = None
        self.sim_now = 0
        self.late_ns = 0
        self.finished = not self.messages
        self.create_timer(
            1.0, self._publish_diagnostics, clock=RosClock(clock_type=ClockType.STEADY_TIME)
        )

    def _load(
        self, bag: str, topics: Sequence[str], start_s: float
    ) -> list[tuple[str, int, bytes]]:
        reader = self._reader or BagReader(bag)
        info = reader.info()
        bag_namespace: str | None
        try:
            bag_namespace = namespace_of(info.topics)
        except ValueError:
            bag_namespace = None  # no single vehicle: every topic keeps its name
        self.bag_namespace = bag_namespace

        def recorded(topic: str) -> str:
            """The full name ``topic`` of the interface has in the bag."""
            return '/' + topic if bag_namespace is None else qualified(topic, bag_namespace)

        wanted = list(topics)
        if self.setpoints_only:
            setpoints = [recorded(t) for t in self.setpoints]
            wanted = [t for t in (wanted or setpoints) if t in info.topics]
            if not wanted:
                raise BagError(f'{bag}: no setpoint topics ({", ".join(setpoints)}) in the bag')
        missing = sorted(set(wanted) - set(info.topics))
        if missing:
            raise BagError(f'topics not in the bag: {", ".join(missing)}')
        selected = wanted or list(info.topics)
        start_ns = info.start + int(round(float(start_s) * NS))
        if not 0 <= start_ns - info.start <= info.duration:
            raise BagError(f'start {start_s} s is outside the bag (0 to {info.duration / NS} s)')
        self.topics = {t: (info.topics[t]['type'], reader.offered_qos(t)) for t in selected}
        self.clock_topic = recorded(CLOCK)
        self.synthesize_clock = not self.setpoints_only and self.clock_topic not in selected
        if self.synthesize_clock:
            self.topics[self.clock_topic] = ('rosgraph_msgs/msg/Clock', '')
        self.start_ns = start_ns
        self.warnings = [
            f'{mismatch}: its subscribers in the simulator will not receive it'
            for mismatch in (
                type_mismatch(topic, type_name, self.setpoints)
                for topic, (type_name, _) in self.topics.items()
            )
            if mismatch is not None
        ]
        if info.damaged:
            self.warnings.append(f'the bag is damaged: {info.lost} messages lost')
        elif info.truncated:
            self.warnings.append('the bag is truncated')
        for line in self.warnings:
            self.get_logger().warning(line)
        messages = [m for m in reader.messages(selected) if m.log_time >= start_ns]
        # Every message is decoded once here, so that one that does not decode is an error
        # before anything is published; the recorded bytes themselves go out (as rosbag2
        # plays them; the middleware may add alignment padding, the content is the same).
        for message in messages:
            decode(message.type, message.data)
        return [(m.topic, m.log_time, m.data) for m in messages]

    def _live_name(self, topic: str) -> str:
        """The name ``topic`` of the bag goes out under (see the module docstring)."""
        if self.bag_namespace is None or self.get_namespace() == '/' or topic in GLOBAL:
            return topic
        prefix = f'{self.bag_namespace}/'
        if not topic.startswith(prefix):
            return topic
        return topic[len(prefix) :]  # relative: resolved in this node's namespace

    # ----------------------------------------------------------------- schedule
    def ready(self) -> bool:
        """All publishers have their subscribers (or the wait is off)."""
        return all(
            p.get_subscription_count() >= self.wait_for_subscribers
            for p in self.publishers_by_topic.values()
        )

    def _on_live_clock(self, msg: Clock) -> None:
        self.live_clock = msg.clock.sec * NS + msg.clock.nanosec

    def publish_due(self) -> float | None:
        """Publish every message that is due; returns wall seconds until the next one."""
        if self.started is None:
            self.started = time.monotonic()
        while self.index < len(self.messages):
            topic, log_time, message = self.messages[self.index]
            wait = self._wait(log_time)
            if wait > 0:
                return wait
            self.late_ns = max(self.late_ns, int(-wait * NS))
            if self.synthesize_clock and log_time != self.sim_now:
                self.publishers_by_topic[self.clock_topic].publish(clock_message(log_time))
            self.sim_now = log_time
            self.publishers_by_topic[topic].publish(message)
            self.index += 1
        if self.loop:
            self.index, self.started = 0, time.monotonic()
            return 0.0
        self.finished = True
        return None

    def _wait(self, log_time: int) -> float:
        if self.setpoints_only:
            if self.live_clock is None or self.live_clock < log_time:
                return 0.05
            return 0.0
        due = self.started + (log_time - self.start_ns) / NS / self.rate
        return due - time.monotonic()

    def wait_acked(self, timeout: float = 5.0) -> None:
        for publisher in self.publishers_by_topic.values():
            publisher.wait_for_all_acked(Duration(seconds=timeout))

    def _publish_diagnostics(self) -> None:
        level, message = OK, f'replaying {self.index}/{len(self.messages)} at rate {self.rate}'
        if self.late_ns > _LATE_NS:
            level, message = WARN, f'{message}; behind schedule by {self.late_ns / NS:.3f} s'
        if self.warnings:
            level, message = max(level, WARN), '; '.join([message, *self.warnings])
        stamp = self.sim_now if not self.setpoints_only else (self.live_clock or 0)
        values = {'published': self.index, 'total': len(self.messages), 'rate': self.rate}
        self.diagnostics.publish(
            diagnostic_array(stamp, rc.status_prefix(self), level, message, values)
        )
        self.late_ns = 0

    def report_error(self, text: str) -> None:
        self.get_logger().error(text)
        self.diagnostics.publish(
            diagnostic_array(self.sim_now, rc.status_prefix(self), ERROR, text, {})
        )


def _spinner(node: Node) -> SingleThreadedExecutor:
    """A persistent executor for ``node`` (rclpy.spin_once would add and remove it each time)."""
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    return executor


def wait_ready(node: Replay, stop: threading.Event) -> bool:
    """Spin until every publisher has its subscribers; False after ``wait_timeout``."""
    executor = _spinner(node)
    deadline = time.monotonic() + node.wait_timeout
    try:
        while not node.ready() and not stop.is_set():
            if time.monotonic() > deadline:
                node.report_error(f'no subscribers within {node.wait_timeout} s')
                return False
            executor.spin_once(timeout_sec=0.05)
        return True
    finally:
        executor.remove_node(node)


def play(node: Replay, stop: threading.Event) -> None:
    """Publish on schedule until finished or ``stop`` is set; wait for acknowledgements."""
    executor = _spinner(node)
    try:
        while not node.finished and not stop.is_set():
            wait = node.publish_due()
            executor.spin_once(timeout_sec=min(wait or 0.0, 0.05))
    finally:
        executor.remove_node(node)
    node.wait_acked()


def replay(node: Replay, stop: threading.Event) -> int:
    """Wait for subscribers, then play; exit code 1 if nobody subscribed in time."""
    if not wait_ready(node, stop):
        return 1
    play(node, stop)
    return 0


def main(args: list[str] | None = None) -> int:
    exit_on_bad_params_file(NAME, args)
    return run_node(NAME, Replay, replay, args)


if __name__ == '__main__':
    sys.exit(main())
