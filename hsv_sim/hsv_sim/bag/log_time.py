"""The log time of a recorded message: its simulation time, in nanoseconds.

A message whose type starts with a time (a ``std_msgs/Header`` or a ``builtin_interfaces/Time``,
as ``rosgraph_msgs/Clock`` does) is logged at that time; any other message at the latest
``/clock`` time received. A stamped message whose stamp cannot be read, or is negative, falls
back to the latest clock and is counted, so that nothing is dropped.
"""

from hsv_sim.bag.cdr import leading_stamp
from hsv_sim.bag.topics import CLOCK


class LogClock:
    """Assigns log times; ``now`` is the latest ``/clock`` time (ns), ``fallbacks`` counts
    stamped messages that had to be logged at ``now`` instead of their own stamp."""

    def __init__(self):
        self.now = 0
        self.fallbacks = 0

    def log_time(self, topic, stamped, data):
        """(log time ns, problem or None) of serialized ``data`` received on ``topic``."""
        if not stamped:
            return self.now, None
        stamp = leading_stamp(data)
        if stamp is None or stamp < 0:
            self.fallbacks += 1
            what = 'unreadable' if stamp is None else f'negative ({stamp} ns)'
            return self.now, f'{topic}: {what} stamp, logged at the latest /clock'
        if topic == CLOCK:
            self.now = stamp
        return stamp, None
