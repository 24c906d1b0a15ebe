"""``hsv_recorder``: record topics to an MCAP bag in the rosbag2 layout.

Subscriptions are raw (the CDR bytes are written untouched). Log times are simulation time
(see :mod:`hsv_bag.log_time`). Topics of the interface contract are subscribed at once
with the contract's type and QoS; other topics when a publisher appears, with the QoS its
publishers offer. SIGINT and SIGTERM drain everything that has arrived (until nothing new comes
for 0.3 s) and close the bag cleanly.

Parameters: ``topics`` (list; relative names are resolved in the recorder's namespace, so a
recorder started in a vehicle's namespace records that vehicle: ``/a/hsv/state``...),
``output`` (bag directory, must not exist; default ``bags/hsv_<date>-<time>``),
``chunk_size`` (bytes), ``max_bag_size`` (bytes per file, 0: no split), ``max_bag_duration``
(s of simulation time per file, 0: no split), ``flush_period`` (s of wall time between forced
chunk flushes), ``min_free_space`` (bytes needed to start), ``queue_depth`` (subscription
history), ``discovery_period`` (s), ``batch_period`` (s of wall time the recorder lets messages
gather between two turns of its executor, 0: none).

In the plant's process (:mod:`hsv_sim.ros.recording_plant`, what ``hsv up --record`` starts) the
plant hands over its streams itself (``sources``): the recorder does not subscribe to them and
writes them while the plant waits for its next command.

Its run status (:mod:`hsv_sim.contract.run_status`, on ``hsv/status``) carries the matched
publishers per topic (``publishers``), republished as soon as they change: a launcher starts the
run only once the recorder is matched with every publisher, or the first messages are not recorded.
The same counts, for people, are on ``/diagnostics`` (``publishers <topic>``).
"""

import collections
import datetime
import functools
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from hsv_bag.errors import BagError
from hsv_bag.log_time import LogClock
from hsv_bag.ros.messages import message_class
from hsv_bag.writer import BagWriter
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from hsv_bag import definitions, qos
from hsv_sim.contract import run_status as rs
from hsv_sim.contract.interface import CLOCK, DIAGNOSTICS, recorded_topics, topic_types
from hsv_sim.contract.interface import LATCHED as TRANSIENT_LOCAL
from hsv_sim.contract.params_file import exit_on_bad_params_file
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.bag_nodes import ERROR, OK, WARN, diagnostic_array, parameter, run_node

NAME = 'hsv_recorder'
# At a stop, the recorder takes what has arrived until nothing new came for _DRAIN_QUIET s
# (at most _DRAIN_LIMIT s): a backlog of a fast lockstep run is recorded whole.
_DRAIN_QUIET = 0.3
_DRAIN_LIMIT = 10.0
# Subscription history per topic: how far the recorder may fall behind while its thread waits
# for a core (at 1000, a third of a second of a fast lockstep run).
QUEUE_DEPTH = 20000
# The niceness of the thread that records (its DDS threads keep the process's): on a machine
# with no core to spare it gives way to the simulation it records and catches up from its
# queue (a lockstep step with the recorder: 0.84-0.89 of the time at niceness 0).
RECORDING_NICENESS = 10
# Messages recorded per topic and drain at most (the rest of a backlog waits for the next).
_DRAIN_BATCH = 500
# Wall time between two executor turns while messages keep coming, s.
TURN_PERIOD = 0.05
# Default wall time the recording thread lets messages gather between two drains, s.
BATCH_PERIOD = 0.005
# Wall time a setpoint waits for the next /clock tick before it is logged at the latest one.
HOLD_SECONDS = 0.5


def default_output() -> str:
    """``bags/hsv_<UTC date>-<time>``, relative to the working directory."""
    return datetime.datetime.now(datetime.UTC).strftime('bags/hsv_%Y_%m_%d-%H_%M_%S')


class Recorder(Node):
    """Subscribes to the configured topics and writes every message to one bag."""

    def __init__(self, sources: Mapping[str, Callable[[], int]] | None = None) -> None:
        """sources: {full topic name: callable giving its matched publishers} of topics that a
        node in this process hands over itself (:meth:`take_from_source`): the recorder does
        not subscribe to them. None: every topic is subscribed."""
        super().__init__(NAME)
        self.sources = dict(sources or {})
        # (topic, data, source time ns) handed over and not yet recorded, oldest first.
        self.pending: collections.deque[tuple[str, bytes, int]] = collections.deque()
        # The control law's setpoint topics (relative; hsv_bringup passes the law's).
        setpoints = [t for t in parameter(self, 'setpoints', [''], 'str list') if t]
        names = parameter(self, 'topics', list(recorded_topics(setpoints)), 'str list')
        if not names:
            raise BagError('topics must be a non-empty list of topic names')
        try:
            # Full names, as rosbag2 records them; the contract's, resolved here.
            self.topics = list(dict.fromkeys(self.resolve_topic_name(t) for t in names))
            contract = topic_types(setpoints)
            self.contract = {self.resolve_topic_name(t): t for t in contract}
        except Exception as exc:  # rclpy raises several kinds for a bad name
            raise BagError(f'topics must be valid topic names, got {names}: {exc}') from None
        self.latched = {full for full, name in self.contract.items() if name in TRANSIENT_LOCAL}
        self.output = parameter(self, 'output', '', 'str') or default_output()
        self.queue_depth = parameter(self, 'queue_depth', QUEUE_DEPTH, 'int')
        periods = {
            name: parameter(self, name, default, 'float')
            for name, default in (('flush_period', 0.5), ('discovery_period', 0.5))
        }
        if self.queue_depth <= 0 or min(periods.values()) <= 0:
            raise BagError('queue_depth, flush_period and discovery_period must be positive')
        # A lockstep run delivers one message at a time, and one executor turn costs far more
        # than recording a message: letting them gather makes each turn record many.
        self.batch_period = parameter(self, 'batch_period', BATCH_PERIOD, 'float')
        if not 0.0 <= self.batch_period <= 0.1:
            raise BagError(f'batch_period must be in [0, 0.1] s, not {self.batch_period}')
        self.writer = BagWriter(
            self.output,
            chunk_size=parameter(self, 'chunk_size', 768 * 1024, 'int'),
            max_file_size=parameter(self, 'max_bag_size', 0, 'int'),
            max_file_duration=int(parameter(self, 'max_bag_duration', 0.0, 'float') * 1e9),
            min_free_bytes=parameter(self, 'min_free_space', 16 * 1024 * 1024, 'int'),
            custom_data={'recorder': NAME},
        )
        self.clock = LogClock(self.resolve_topic_name(CLOCK))
        self.subscriptions_by_topic: dict[str, Any] = {}
        self.stamped: dict[str, bool] = {}
        self.types: dict[str, str | None] = {}
        self.problems: list[tuple[bytes, str]] = []
        self.gaps: dict[
            str, int
        ] = {}  # topic -> messages missing from the publisher's sequence numbers
        self.middleware_lost: dict[str, int] = {}  # topic -> messages the middleware reports lost
        self.failed: str | None = None
        self.last_matched: dict[str, int] = {}
        self.sequences: dict[str, int] = {}
        self.diagnostics = self.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.status = self.create_publisher(String, rc.TOPIC_STATUS, rc.STATUS_QOS)
        for topic in self.topics:
            if topic in self.sources and topic in self.contract:
                self._hand_over(topic, contract[self.contract[topic]])
            elif topic in self.contract:
                self._subscribe(topic, contract[self.contract[topic]], self._contract_qos(topic))
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(periods['flush_period'], self._flush, clock=steady)
        self.create_timer(periods['discovery_period'], self._discover, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.get_logger().info(f'recording {len(self.topics)} topics to {self.output}')

    # ----------------------------------------------------------------- subscriptions
    def _contract_qos(self, topic: str) -> QoSProfile:
        durable = topic in self.latched
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
        )

    def _offered_qos(self, topic: str) -> QoSProfile:
        """A request compatible with every publisher of ``topic`` (as rosbag2 adapts it)."""
        offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        reliable = all(o.reliability == ReliabilityPolicy.RELIABLE for o in offers)
        durable = bool(offers) and all(
            o.durability == DurabilityPolicy.TRANSIENT_LOCAL for o in offers
        )
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=self.queue_depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if durable else DurabilityPolicy.VOLATILE,
        )

    def _hand_over(self, topic: str, type_name: str) -> None:
        """Record ``topic`` from its source in this process, not from a subscription."""
        self.types[topic] = type_name
        self.stamped[topic] = definitions.first_field_is_time(type_name)

    def _subscribe(self, topic: str, type_name: str, profile: QoSProfile) -> None:
        try:
            msg_type = message_class(type_name)
            self.stamped[topic] = definitions.first_field_is_time(type_name)
        except BagError as exc:
            self._problem(ERROR, f'cannot record {topic}: {exc}')
            return
        events = SubscriptionEventCallbacks(
            incompatible_qos=functools.partial(self._on_incompatible, topic),
            message_lost=functools.partial(self._on_lost, topic),
        )
        self.types[topic] = type_name
        self.subscriptions_by_topic[topic] = self.create_subscription(
            msg_type,
            topic,
            functools.partial(self._on_message, topic),  # called with (message, info)
            profile,
            event_callbacks=events,
            raw=True,
        )

    def matched(self) -> dict[str, int]:
        """Matched publishers per subscribed or handed-over topic."""
        counts = {t: s.get_publisher_count() for t, s in self.subscriptions_by_topic.items()}
        counts.update({t: count() for t, count in self.sources.items() if t in self.stamped})
        return counts

    def _discover(self) -> None:
        """Subscribe to configured topics that have appeared; adapt to incompatible offers;
        report at once when the matched publishers change (a launcher waits for them)."""
        matched = self.matched()
        if matched != self.last_matched:
            self.last_matched = matched
            self._publish_diagnostics()
        graph = dict(self.get_topic_names_and_types())
        for topic in self.topics:
            types = graph.get(topic)
            if not types:
                continue
            if topic not in self.subscriptions_by_topic and topic not in self.types:
                if len(types) > 1:
                    self._problem(ERROR, f'{topic} has several types {types}; not recorded')
                    self.types[topic] = None
                    continue
                self._subscribe(topic, types[0], self._offered_qos(topic))
            elif self.types.get(topic) and types != [self.types[topic]]:
                self._problem(
                    WARN, f'{topic} is published as {types}, recorded as {self.types[topic]}'
                )

    def _on_incompatible(self, topic: str, event: object = None) -> None:
        self._problem(WARN, f'{topic}: a publisher offers incompatible QoS; re-subscribing')
        subscription = self.subscriptions_by_topic.pop(topic, None)
        if subscription is not None:
            self.destroy_subscription(subscription)
            type_name = self.types[topic]
            assert type_name is not None  # a topic of several types is never subscribed
            self._subscribe(topic, type_name, self._offered_qos(topic))

    def _on_lost(self, topic: str, event: Any) -> None:
        self.middleware_lost[topic] = event.total_count
        self._problem(
            WARN, f'{topic}: {event.total_count_change} messages lost by the middleware', True
        )

    # ----------------------------------------------------------------- recording
    def _on_message(self, topic: str, data: bytes, info: Any) -> None:
        """Record one message the executor took; :meth:`drain` takes the rest of the backlog."""
        if not self.failed:
            self._record(topic, data, info)

    def drain(self) -> int:
        """Record every message handed over (:meth:`take_from_source`), then every message
        waiting, topic by topic in subscription order (the clock first), at most _DRAIN_BATCH
        per topic; returns how many were recorded.

        The executor takes one message per subscription per wait, and a wait costs far more
        than recording a message: taking the queues here (in order, through the subscriptions'
        handles as the executor does) once per turn is what keeps fast topics from backing up.
        """
        count = 0
        while self.record_pending():
            count += 1
        for topic, subscription in list(self.subscriptions_by_topic.items()):
            if self.failed:
                return count
            taken = take_waiting(subscription)
            count += len(taken)
            for data, info in taken:
                if self.failed:
                    return count
                self._record(topic, data, info)
        return count

    def take_from_source(self, topic: str, data: bytes) -> None:
        """Record ``data`` (CDR bytes) of ``topic`` (full name, one of :attr:`sources`), which a
        node in this process published or received just now; it is written by
        :meth:`record_pending` (the node's idle work) or the next :meth:`drain`."""
        if topic in self.types:  # not a topic left out of ``topics``
            self.pending.append((topic, data, time.time_ns()))

    def record_pending(self) -> bool:
        """Write the oldest message handed over and not yet recorded; False if there was none:
        the idle work of the node that hands them over, while it waits for its next message
        (:class:`hsv_sim.ros.runtime.SubscriptionPoller`)."""
        if not self.pending or self.failed:
            return False
        topic, data, source_ns = self.pending.popleft()
        self._record(topic, data, {'source_timestamp': source_ns})
        return True

    def _record(self, topic: str, data: bytes, info: Any) -> None:
        ready, problem = self.clock.receive(
            topic, self.stamped[topic], data, info['source_timestamp']
        )
        if problem:
            self._problem(WARN, problem)
        self._count_gap(topic, info.get('publication_sequence_number'))
        self._write(ready)

    def _count_gap(self, topic: str, sequence: int) -> None:
        """Count messages skipped in the publisher's sequence numbers (one publisher only:
        the numbers of several publishers interleave)."""
        last = self.sequences.get(topic)
        self.sequences[topic] = sequence
        if sequence is None or last is None or sequence <= last + 1:
            return
        subscription = self.subscriptions_by_topic.get(topic)
        if subscription is not None and subscription.get_publisher_count() == 1:
            missing = sequence - last - 1
            self.gaps[topic] = self.gaps.get(topic, 0) + missing
            self._problem(
                WARN, f'{topic}: {missing} messages lost (publisher sequence gap)', throttle=True
            )

    @property
    def lost_by_topic(self) -> dict[str, int]:
        """Messages known lost per topic (topics with none left out): the larger of the two
        lower bounds. On a latched topic of depth 1 (``/hsv/status``) a message superseded
        before the recorder took it is counted: its writer no longer holds it."""
        topics = sorted(set(self.gaps) | set(self.middleware_lost))
        counts = {t: max(self.gaps.get(t, 0), self.middleware_lost.get(t, 0)) for t in topics}
        return {t: n for t, n in counts.items() if n}

    @property
    def lost(self) -> int:
        """Messages known lost, all topics."""
        return sum(self.lost_by_topic.values())

    def _write(self, ready: Iterable[tuple[str, bytes, int]]) -> None:
        try:
            for topic, data, log_time in ready:
                if topic not in self.writer.topics:
                    type_name = self.types[topic]
                    assert type_name is not None  # a topic of several types is never subscribed
                    self.writer.add_topic(topic, type_name, self._offers(topic))
                self.writer.write(topic, data, log_time)
        except BagError as exc:
            self._fail(exc)

    def _offers(self, topic: str) -> list[Any]:  # rclpy QoSProfiles, or hsv_bag.qos's default
        offers = [info.qos_profile for info in self.get_publishers_info_by_topic(topic)]
        if offers:
            return offers
        durable = topic in self.latched
        return [qos.default_offer(durability='transient_local' if durable else 'volatile')]

    def _flush(self) -> None:
        """Log setpoints still waiting for a /clock tick after HOLD_SECONDS; close the chunk.

        The ticks that have arrived are taken first: a recording thread starved by load can
        leave /clock ticks waiting in the reader for longer than HOLD_SECONDS, and a setpoint
        released without them would be logged at an older tick than the one it was sent at.
        """
        if self.failed:
            return
        clock = self.subscriptions_by_topic.get(self.clock.clock_topic)
        if self.clock.held and clock is not None:
            for data, info in take_waiting(clock):
                self._record(self.clock.clock_topic, data, info)
        self._write(self.clock.release(time.time_ns() - int(HOLD_SECONDS * 1e9)))
        try:
            self.writer.flush()
        except BagError as exc:
            self._fail(exc)

    def _fail(self, exc: Exception) -> None:
        """Stop recording after a write error (disk full...): loud, never silent."""
        self.failed = str(exc)
        self.get_logger().error(f'recording stopped: {exc}')
        self._publish_diagnostics()

    def _problem(self, level: bytes, text: str, throttle: bool = False) -> None:
        self.problems.append((level, text))
        log = self.get_logger().error if level == ERROR else self.get_logger().warning
        if throttle:
            log(text, throttle_duration_sec=1.0)
        else:
            log(text)

    def _publish_diagnostics(self) -> None:
        level = OK
        message = f'recording to {self.output}'
        if self.problems:
            level, message = max(self.problems, key=lambda p: p[0])
        if self.failed:
            level, message = ERROR, f'recording stopped: {self.failed}'
        values = {'output': self.output, 'messages': self.writer.message_count}
        values.update({f'publishers {t}': n for t, n in self.matched().items()})
        values.update({f'count {t}': i.message_count for t, i in self.writer.topics.items()})
        lost = self.lost_by_topic
        values.update({'stamp fallbacks': self.clock.fallbacks, 'lost': sum(lost.values())})
        values.update({f'lost {t}': n for t, n in lost.items()})
        self.diagnostics.publish(
            diagnostic_array(self.clock.now, rc.status_prefix(self), level, message, values)
        )
        self.status.publish(String(data=self._run_status()))
        self.problems.clear()

    def _run_status(self) -> str:
        """The recorder's status in the run-status contract (hsv_sim.contract.run_status)."""
        return rs.encode(
            NAME,
            rs.STOPPED if self.failed else rs.RUNNING,
            self.clock.now / 1e9,
            **{
                rs.REASON: f'recording stopped: {self.failed}' if self.failed else None,
                rs.PUBLISHERS: self.matched(),
                rs.MESSAGES: self.writer.message_count,
                rs.LOST: self.lost,
                rs.OUTPUT: self.output,
            },
        )

    def close(self) -> None:
        """Log what is still held, then close the bag: summary, footer, ``metadata.yaml``."""
        while self.record_pending():
            pass
        if not self.failed:
            self._write(self.clock.release())
        lost = self.lost_by_topic
        self.writer.custom_data['lost_messages'] = str(sum(lost.values()))
        for topic, count in lost.items():
            self.writer.custom_data[f'lost_messages {topic}'] = str(count)
        self.writer.close()
        self.get_logger().info(f'closed {self.output}: {self.writer.message_count} messages')


def take_waiting(subscription: Any, limit: int = _DRAIN_BATCH) -> list[tuple[bytes, Any]]:
    """The messages waiting on the raw ``subscription``, ``(data, info)`` each, oldest first,
    at most ``limit``: taken through its handle as the executor takes them."""
    taken = []
    with subscription.handle:
        take, msg_type = subscription.handle.take_message, subscription.msg_type
        for _ in range(limit):
            message = take(msg_type, True)
            if message is None:
                break
            taken.append(message)
    return taken


def record(recorder: Recorder, stop: threading.Event) -> int:
    """Spin until ``stop`` (or a write error), drain what has arrived, close the bag."""
    os.nice(RECORDING_NICENESS)  # this thread only (Linux): the DDS threads still receive
    executor = SingleThreadedExecutor()
    executor.add_node(recorder)
    last_turn, recorded = 0.0, 0
    while not stop.is_set() and not recorder.failed:
        now = time.monotonic()
        # An executor turn (a wait set built over every entity) costs more than a batch of
        # messages: while they keep coming, turn it every TURN_PERIOD only, for the timers,
        # services and discovery, and drain the subscriptions between turns.
        if not (recorder.batch_period and recorded and now - last_turn < TURN_PERIOD):
            executor.spin_once(timeout_sec=0.1)  # idle: sleeps until a message or a timer
            last_turn = now
        recorded = recorder.drain()
        if recorder.batch_period:
            stop.wait(recorder.batch_period)
    return finish(recorder, executor)


def finish(recorder: Recorder, executor: SingleThreadedExecutor) -> int:
    """Drain what has arrived (until nothing new for _DRAIN_QUIET s, at most _DRAIN_LIMIT s),
    shut ``executor`` down and close the bag; the exit code (1 after a write error)."""
    started = last_progress = time.monotonic()
    progress = None
    while not recorder.failed:
        now = time.monotonic()
        taken = recorder.writer.message_count + recorder.clock.held + len(recorder.pending)
        if taken != progress:
            progress, last_progress = taken, now
        if now - last_progress >= _DRAIN_QUIET or now - started >= _DRAIN_LIMIT:
            break
        executor.spin_once(timeout_sec=0.02)
        recorder.drain()
    executor.shutdown()
    recorder.close()  # BagError: reported by run_node
    return 1 if recorder.failed else 0


def main(args: list[str] | None = None) -> int:
    exit_on_bad_params_file(NAME, args)
    return run_node(NAME, Recorder, record, args)


if __name__ == '__main__':
    sys.exit(main())
