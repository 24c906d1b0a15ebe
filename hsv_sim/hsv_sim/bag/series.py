"""Time histories of a recorded flight, from the contract topics of a bag (SI and radians).

States come from ``/hsv/state`` (by joint name), commands from ``/hsv/actuators``, setpoints
from ``/hsv/cmd/*`` (absolute values, held from their log time), and the controller's
references from its status on ``/diagnostics`` (``reference <loop>`` values, at the status
stamps). Times are seconds of simulation time.
"""

import dataclasses

import numpy as np

from hsv_sim.bag import topics
from hsv_sim.bag.cdr import decode

NS_PER_S = 1e9
SETPOINT_LOOPS = {topics.CMD_PITCH: 'theta', topics.CMD_ALTITUDE: 'h', topics.CMD_VELOCITY: 'V'}


@dataclasses.dataclass
class Series:
    """Samples of one signal: times (s) and values, both 1-D arrays of equal length."""

    t: np.ndarray
    values: np.ndarray

    @classmethod
    def from_pairs(cls, pairs):
        array = np.array(pairs, dtype=float).reshape(-1, 2)
        return cls(array[:, 0], array[:, 1])

    def __len__(self):
        return self.t.size


@dataclasses.dataclass
class Flight:
    """Signals by name (``h``, ``V``, ``alpha``, ``delta_e``...), setpoints and controller
    references by loop (``theta``, ``h``, ``V``), and the trim point (name -> value)."""

    signals: dict
    setpoints: dict
    references: dict
    trim: dict


def _joint_pairs(messages, into):
    for message in messages:
        msg = decode(message.type, message.data)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec / NS_PER_S
        for name, value in zip(msg.name, msg.position, strict=False):
            into.setdefault(name, []).append((t, value))


def _references(messages):
    found = {}
    for message in messages:
        msg = decode(message.type, message.data)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec / NS_PER_S
        for status in msg.status:
            if not status.name.startswith('hsv_controller'):
                continue
            values = {kv.key: kv.value for kv in status.values}
            # The references the controller's mode follows (all, from a status without it).
            following = values.get('following')
            for key, text in values.items():
                loop = key.split(' ', 1)[1] if key.startswith('reference ') else None
                if loop and (following is None or loop in following.split()):
                    try:
                        value = float(text)
                    except ValueError:
                        continue
                    found.setdefault(loop, []).append((t, value))
    return found


def flight(reader):
    """The :class:`Flight` recorded in a :class:`~hsv_sim.bag.BagReader`."""
    present = set(reader.info().topics)
    signals = {}
    _joint_pairs(reader.messages([topics.STATE]), signals)
    _joint_pairs(reader.messages([topics.ACTUATORS]), signals)
    setpoints = {}
    for topic, loop in SETPOINT_LOOPS.items():
        if topic in present:
            pairs = [
                (m.log_time / NS_PER_S, decode(m.type, m.data).data)
                for m in reader.messages([topic])
            ]
            setpoints[loop] = Series.from_pairs(pairs)
    trim = {}
    for message in reader.messages([topics.TRIM])[-1:]:
        msg = decode(message.type, message.data)
        trim = dict(zip(msg.name, msg.position, strict=False))
    references = _references(reader.messages([topics.DIAGNOSTICS]))
    return Flight(
        signals={name: Series.from_pairs(pairs) for name, pairs in signals.items()},
        setpoints=setpoints,
        references={loop: Series.from_pairs(pairs) for loop, pairs in references.items()},
        trim=trim,
    )
