"""Who drives an input topic: each message with its publisher, and the watch of the topics that
one node only should drive (``/hsv/state``, ``/hsv/trim``, ``/hsv/actuators``).

ROS glue (docs/ros_interface.md, "Inputs"). DDS has no authentication: any participant in the
domain may publish on any topic. A node therefore takes each message of a single-driver topic
with the GID of the publisher that wrote it and compares it with the GIDs of the endpoints of
the node that should drive the topic (its *driver*: the plant for the state and the trim, the
controller for the commands), read from the ROS graph:

- a message of the driver is taken;
- a message of another publisher is ignored while the driver publishes on the topic (a
  rogue, a second run, a stray replay), and taken when the driver is absent and it is the
  topic's only publisher (a user's own controller, a replay of a bag: the topic then has
  another driver, which is reported); of several publishers none of which is the driver,
  none is taken (which of them would be the driver cannot be told);
- every publisher of the topic that is not the driver is reported, WARN, naming its node.

rclpy 7.1 (Jazzy) leaves the publisher's GID out of the MessageInfo it gives callbacks,
although ``rcl_take`` fills it in; so :class:`IdentifiedSubscription` takes its messages with
:class:`hsv_sim.ros.endpoint_ids.MessageTaker` (``rcl_take`` through ctypes), for the executor and
for :class:`hsv_sim.ros.runtime.SubscriptionPoller` alike. The hot path costs one comparison of
a GID per message; the graph is read only when an unknown GID appears and when the number of
publishers changes (polled by a timer of the node).
"""

import math
import time
from collections.abc import Callable
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.waitable import NumberOfEntities, Waitable

from hsv_sim.contract import interface
from hsv_sim.ros import endpoint_ids

# Wall seconds between two reports of the messages a node ignored (a rogue publishing at 1 kHz
# must not flood /diagnostics and the log).
SUMMARY_INTERVAL = 5.0
# What the graph gives as the node name of an endpoint it knows only from DDS (rmw_dds_common).
UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'


class Tally:
    """Occurrences of one kind of bad input, reported through ``report(text)``: the first at
    once, then at most one report every ``interval`` wall seconds, with the count in all (a
    rogue publishing at 1 kHz must not flood /diagnostics and the log)."""

    def __init__(self, report: Callable[[str], object], interval: float = SUMMARY_INTERVAL) -> None:
        self._report = report
        self._interval = interval
        self.count = 0
        self._reported = 0
        self._last = ''
        self._wall = -math.inf

    def add(self, text: str) -> None:
        self.count += 1
        self._last = text
        self.flush()

    def flush(self) -> None:
        """Report the occurrences not yet reported, unless the last report is younger than
        the interval (call it from a timer too, so that the count of a burst is told)."""
        now = time.monotonic()
        if self.count == self._reported or now - self._wall < self._interval:
            return
        self._reported, self._wall = self.count, now
        self._report(f'{self._last} ({self.count} in all)' if self.count > 1 else self._last)


class _NeverByTheExecutor(CallbackGroup):
    """The group of a subscription the executor must not take from (its waitable does)."""

    def can_execute(self, entity: object) -> bool:
        return False

    def beginning_execution(self, entity: object) -> bool:
        return False

    def ending_execution(self, entity: object) -> None:
        pass


class IdentifiedSubscription(Waitable):
    """A subscription whose callback gets ``(message, publisher_gid)``.

    A normal rclpy subscription (in the graph, destroyed with its node), left to this waitable
    instead of the executor, which takes from it with
    :class:`hsv_sim.ros.endpoint_ids.MessageTaker`; with ``raw`` the message is its CDR bytes
    (:class:`hsv_sim.ros.endpoint_ids.SerializedTaker`), for a hot path that decodes them itself.
    """

    def __init__(
        self,
        node: Node,
        msg_type: Any,
        topic: str,
        callback: Callable[[Any, str], object],
        qos: QoSProfile,
        raw: bool = False,
    ) -> None:
        super().__init__(node.default_callback_group)
        self.subscription = node.create_subscription(
            msg_type, topic, lambda msg: None, qos, callback_group=_NeverByTheExecutor(), raw=raw
        )
        self.topic_name = self.subscription.topic_name
        taker = endpoint_ids.SerializedTaker if raw else endpoint_ids.MessageTaker
        self._taker = taker(self.subscription)
        self._callback = callback
        self._index = None
        # copy_to(topic, message): given every message taken, before anyone handles it (a
        # recorder in the node's process records what the node receives).
        self.copy_to: Callable[[str, bytes], None] | None = None
        node.add_waitable(self)

    @property
    def handle(self) -> Any:
        return self.subscription.handle

    def take_message(self) -> tuple[Any, str] | None:
        """The next (message, publisher GID hex), or None."""
        taken = self._taker.take()
        if taken is not None and self.copy_to is not None:
            self.copy_to(self.topic_name, taken[0])
        return taken

    # -- Waitable ------------------------------------------------------------------------

    def __enter__(self) -> None:
        self.subscription.handle.__enter__()

    def __exit__(self, *exc: object) -> None:
        self.subscription.handle.__exit__(*exc)

    def get_num_entities(self) -> NumberOfEntities:
        return NumberOfEntities(num_subs=1)

    def add_to_wait_set(self, wait_set: Any) -> None:
        self._index = wait_set.add_subscription(self.subscription.handle)

    def is_ready(self, wait_set: Any) -> bool:
        return self._index is not None and wait_set.is_ready('subscription', self._index)

    def take_data(self) -> tuple[Any, str] | None:
        return self.take_message()

    async def execute(self, taken: tuple[Any, str] | None) -> None:
        if taken is not None:
            self._callback(*taken)


def _gid(info: Any) -> str:
    return endpoint_ids.gid_text(info.endpoint_gid)


def _node_name(info: Any) -> str:
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


class SingleDriver:
    """The watch of one input topic that only ``driver`` (a node's full name) should drive.

    ``accepts(gid)`` decides each message (module docstring); ``watch()``, called from a timer,
    reports each publisher that is not the driver once, WARN, through ``report(text)``, and
    counts every message it ignores. A publisher is reported again when what is said of it
    changes (taken while it was the topic's only publisher, ignored once the driver is there).
    """

    def __init__(
        self, node: Node, topic: str, driver: str, report: Callable[[str], object]
    ) -> None:
        self._node = node
        self.topic = topic
        self.driver = driver
        self._report = report
        self._driver_gids: frozenset[str] = frozenset()
        self._others: dict[
            str, str
        ] = {}  # gid -> node name of the publishers that are not the driver
        self._reported: dict[
            str, str
        ] = {}  # gid -> what was said of it (said again when that changes)
        self._count = -1
        self._sole: str | None = None  # the GID of the topic's only publisher, if it has one only
        self.ignored = Tally(report)

    def accepts(self, gid: str) -> bool:
        """True if a message of publisher ``gid`` is to be taken (counted when it is not)."""
        if gid in self._driver_gids:
            return True
        if gid not in self._others:
            self.refresh()  # a publisher the graph did not know at the last read
        if gid in self._driver_gids or (not self._driver_gids and gid == self._sole):
            return True
        sender = self._others.get(gid, 'a publisher not yet in the graph')
        self.ignored.add(f'ignored a message on {self.topic} from {sender} (not {self.driver})')
        return False

    def refresh(self) -> None:
        """Read the topic's publishers from the graph; report the new ones that are not the
        driver."""
        publishers = self._node.get_publishers_info_by_topic(self.topic)
        # An endpoint whose node the graph does not know yet (DDS discovered the writer before
        # ROS's node information arrived) is neither the driver nor another: read again later.
        named = [p for p in publishers if UNKNOWN_NODE not in p.node_name]
        self._count = len(publishers) if len(named) == len(publishers) else -1
        self._sole = _gid(publishers[0]) if len(publishers) == 1 else None
        drivers = frozenset(_gid(p) for p in named if _node_name(p) == self.driver)
        others = {_gid(p): _node_name(p) for p in named if _gid(p) not in drivers}
        self._driver_gids, self._others = drivers, others
        for gid, name in self._others.items():
            text = self._describe(name)
            if self._reported.get(gid) != text:  # new, or now ignored where it was taken
                self._reported[gid] = text
                self._report(text)

    def _describe(self, name: str) -> str:
        if self._driver_gids:
            return (
                f'a second publisher on {self.topic}: {name} (only {self.driver} should drive '
                'it); its messages are ignored'
            )
        if self._sole is not None:
            return f'{self.topic} is driven by {name}, not {self.driver}; its messages are taken'
        return (
            f'a publisher on {self.topic}: {name}, one of several and none is {self.driver}; '
            'their messages are ignored'
        )

    def watch(self) -> None:
        """Poll the publisher count (cheap) and read the graph when it changed; report the
        messages ignored since the last report."""
        if self._node.count_publishers(self.topic) != self._count:
            self.refresh()
        self.ignored.flush()

    @property
    def others(self) -> list[str]:
        """The node names of the publishers that are not the driver, as last read."""
        return sorted(set(self._others.values()))


def driver_of(node: Node, topic: str) -> str:
    """The full name of the node that should drive ``topic``
    (:data:`hsv_sim.contract.interface.DRIVERS`) for a reader ``node``: the driver's name in the
    reader's namespace."""
    return f'{node.get_namespace().rstrip("/")}/{interface.DRIVERS[topic]}'


class DrivenInput:
    """A node's subscription to a single-driver topic: ``handle(message)`` for the messages
    :class:`SingleDriver` accepts.

    ``entry(message, gid)``, if given, is the subscription's callback instead of :meth:`take`
    (a hot-path poller that calls :meth:`take` for each message it takes). With ``raw`` the
    message is its CDR bytes, decoded by ``handle`` after the driver check.
    """

    def __init__(
        self,
        node: Node,
        msg_type: Any,
        topic: str,
        qos: QoSProfile,
        handle: Callable[[Any], object],
        report: Callable[[str], object],
        entry: Callable[[Any, str], object] | None = None,
        raw: bool = False,
    ) -> None:
        self._handle = handle
        self.subscription = IdentifiedSubscription(
            node, msg_type, topic, entry or self.take, qos, raw=raw
        )
        self.topic_name = self.subscription.topic_name
        self.watch = SingleDriver(node, self.topic_name, driver_of(node, topic), report)

    def take(self, msg: Any, gid: str) -> None:
        if self.watch.accepts(gid):
            self._handle(msg)
