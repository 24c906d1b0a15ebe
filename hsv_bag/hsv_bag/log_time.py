"""The log time of a recorded message: its simulation time, in nanoseconds.

A message whose type starts with a time (a ``std_msgs/Header`` or a ``builtin_interfaces/Time``,
as ``rosgraph_msgs/Clock`` does) is logged at that time. Any other message (a setpoint) is
logged at the ``/clock`` time that was current when it was *published*: the last ``/clock``
tick whose DDS source timestamp is not later than the message's. A subscriber takes messages
of different topics in no defined order (a backlog is served round robin), so such a message
is held until a later tick arrives (or until ``release`` is called, e.g. after a wall-clock
timeout or at close); then its tick is known. A stamped message whose stamp cannot be read,
or is negative, is logged at the latest ``/clock`` time and counted: nothing is dropped.
"""

import bisect
from typing import Any

from hsv_bag.cdr import leading_stamp

CLOCK = '/clock'  # the ROS 2 clock topic (rosgraph_msgs/Clock)
# A message ready to write: (topic, serialized data, log time ns).
Ready = tuple[str, Any, int]


class LogClock:
    """Assigns log times. ``now`` is the latest ``/clock`` time (ns); ``fallbacks`` counts
    stamped messages logged at ``now`` instead of their own (unreadable) stamp."""

    def __init__(self, clock_topic: str = CLOCK) -> None:
        """clock_topic: the full name of the clock being recorded (``/a/clock`` in a namespace)."""
        self.clock_topic = clock_topic
        self.now = 0
        self.fallbacks = 0
        self._tick_sources: list[int] = []  # DDS source timestamps (ns) of /clock ticks, ascending
        self._tick_times: list[int] = []  # their simulation times (ns)
        # (source ns, topic, data) of unstamped messages awaiting a tick
        self._held: list[tuple[int, str, Any]] = []

    def receive(
        self, topic: str, stamped: bool, data: Any, source_ns: int
    ) -> tuple[list[Ready], str | None]:
        """Messages ready to write, [(topic, data, log time ns)], and a problem or None."""
        if not stamped:
            self._held.append((source_ns, topic, data))
            return self._release_before(self._tick_sources[-1] if self._tick_sources else 0), None
        stamp = leading_stamp(data)
        if stamp is None or stamp < 0:
            self.fallbacks += 1
            what = 'unreadable' if stamp is None else f'negative ({stamp} ns)'
            return [(topic, data, self.now)], f'{topic}: {what} stamp, logged at the latest /clock'
        ready = [(topic, data, stamp)]
        if topic == self.clock_topic:
            self.now = stamp
            if self._tick_sources and source_ns < self._tick_sources[-1]:
                source_ns = self._tick_sources[-1]  # a second clock publisher out of step
            self._tick_sources.append(source_ns)
            self._tick_times.append(stamp)
            ready += self._release_before(source_ns)
        return ready, None

    def release(self, older_than_ns: int | None = None) -> list[Ready]:
        """Log held messages (published before ``older_than_ns``, or all) at their tick."""
        limit = float('inf') if older_than_ns is None else older_than_ns
        return self._release_before(limit, inclusive=True)

    @property
    def held(self) -> int:
        return len(self._held)

    def _tick_at(self, source_ns: int) -> int:
        index = bisect.bisect_right(self._tick_sources, source_ns) - 1
        return self._tick_times[index] if index >= 0 else 0

    def _release_before(self, limit: float, inclusive: bool = False) -> list[Ready]:
        if not self._held:  # the usual case: every stream message is stamped
            self._forget_old_ticks()
            return []
        ready: list[Ready] = []
        kept = []
        for source_ns, topic, data in self._held:
            if source_ns < limit or (inclusive and source_ns <= limit):
                ready.append((topic, data, self._tick_at(source_ns)))
            else:
                kept.append((source_ns, topic, data))
        self._held = kept
        self._forget_old_ticks()
        return ready

    def _forget_old_ticks(self) -> None:
        """Keep only the ticks still needed: from the last one before the oldest held message."""
        oldest = min((s for s, _, _ in self._held), default=None)
        if oldest is None:
            keep_from = len(self._tick_sources) - 1
        else:
            keep_from = max(bisect.bisect_right(self._tick_sources, oldest) - 1, 0)
        if keep_from > 1000:
            del self._tick_sources[:keep_from]
            del self._tick_times[:keep_from]
