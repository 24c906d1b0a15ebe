"""Time histories of a recorded flight, from the contract topics of a bag (SI and radians).

States come from ``/hsv/state`` (by joint name), commands from ``/hsv/actuators``, setpoints
from ``/hsv/cmd/*`` (absolute values, held from their log time), and the controller's
references from its run status on ``/hsv/status`` (:mod:`hsv_sim.contract.run_status`: the loops it
follows, at the status times). Times are seconds of simulation time.
"""

import dataclasses
from collections.abc import Iterable
from typing import Any

import numpy as np
from hsv_bag.reader import BagMessage, BagReader
from hsv_bag.ros.messages import decode
from hsv_controller.loops import LawDefinition
from hsv_sim.contract import interface, run_status

from hsv_controller import loops

NS_PER_S = 1e9


@dataclasses.dataclass
class Series:
    """Samples of one signal: times (s) and values, both 1-D arrays of equal length."""

    t: np.ndarray
    values: np.ndarray

    @classmethod
    def from_pairs(cls, pairs: Iterable[tuple[float, float]]) -> 'Series':
        array = np.array(pairs, dtype=float).reshape(-1, 2)
        return cls(array[:, 0], array[:, 1])

    def __len__(self) -> int:
        return self.t.size


@dataclasses.dataclass
class Flight:
    """Signals by name (``h``, ``V``, ``alpha``, ``delta_e``...), setpoints and controller
    references by loop (``theta``, ``h``, ``V``), and the trim point (name -> value)."""

    signals: dict
    setpoints: dict
    references: dict
    trim: dict
    warnings: list = dataclasses.field(default_factory=list)


def _joint_pairs(
    messages: Iterable[BagMessage], into: dict[str, list[tuple[float, float]]]
) -> None:
    for message in messages:
        msg = decode(message.type, message.data)
        t = msg.header.stamp.sec + msg.header.stamp.nanosec / NS_PER_S
        for name, value in zip(msg.name, msg.position, strict=False):
            into.setdefault(name, []).append((t, value))


def typed_messages(
    reader: BagReader, topic: str, warnings: list[str] | None = None
) -> list[BagMessage]:
    """The messages of ``topic`` in the bag, if it has the simulator's type for that topic;
    else none, and the reason appended to ``warnings``."""
    recorded = reader.topic_type(topic)
    if recorded is None:
        return []
    mismatch = interface.type_mismatch(topic, recorded)
    if mismatch is not None:
        if warnings is not None:
            warnings.append(f'{mismatch}, left out')
        return []
    return reader.messages([topic])


def vehicle_namespace(reader: BagReader, namespace: str | None = None) -> str:
    """The namespace of the vehicle recorded in the bag ('' at the root): ``namespace`` if
    given, else found from its topics; ValueError if the bag holds several."""
    if namespace is not None:
        return interface.check_namespace(namespace)
    return interface.namespace_of(reader.info().topics)


def run_statuses(reader: BagReader, namespace: str | None = None) -> dict[str, dict[str, Any]]:
    """Node name -> its last run status (a dict, :mod:`hsv_sim.contract.run_status`) in the bag, for
    the vehicle in ``namespace`` (default: the bag's one vehicle; none: {})."""
    try:
        topic = interface.qualified(interface.STATUS, vehicle_namespace(reader, namespace))
    except ValueError:
        return {}
    last = {}
    for message in typed_messages(reader, topic):
        try:
            status = run_status.decode(decode(message.type, message.data).data)
        except run_status.StatusError:
            continue
        last[status[run_status.NODE]] = status
    return last


def _references(messages):
    """Loop -> [(t, value)] of the references the controller follows, from its run status."""
    found: dict[str, list] = {}
    for message in messages:
        try:
            status = run_status.decode(decode(message.type, message.data).data)
        except run_status.StatusError:
            continue
        if status[run_status.NODE] != 'hsv_controller':
            continue
        references = status.get(run_status.REFERENCES) or {}
        following = status.get(run_status.FOLLOWING, list(references))
        for loop, value in references.items():
            if loop in following and value is not None:
                found.setdefault(loop, []).append((status[run_status.SIM_TIME], float(value)))
    return found


def flight(
    reader: BagReader, namespace: str | None = None, law: LawDefinition = loops.LAW
) -> Flight:
    """The :class:`Flight` recorded in a :class:`hsv_bag.reader.BagReader`, of the vehicle in
    ``namespace`` (default: the bag's one vehicle); ValueError if that is ambiguous."""
    namespace = vehicle_namespace(reader, namespace)

    def topic(name: str) -> str:
        return interface.qualified(name, namespace)

    warnings: list[str] = []

    def messages(name: str) -> list[BagMessage]:
        return typed_messages(reader, topic(name), warnings)

    signals: dict[str, list] = {}
    _joint_pairs(messages(interface.STATE), signals)
    _joint_pairs(messages(interface.ACTUATORS), signals)
    setpoints = {}
    for each in law.loops:  # one setpoint topic per loop of the law
        pairs = [(m.log_time / NS_PER_S, decode(m.type, m.data).data) for m in messages(each.topic)]
        if pairs:
            setpoints[each.name] = Series.from_pairs(pairs)
    trim = {}
    for message in messages(interface.TRIM)[-1:]:
        msg = decode(message.type, message.data)
        trim = dict(zip(msg.name, msg.position, strict=False))
    references = _references(messages(interface.STATUS))
    series = {name: Series.from_pairs(pairs) for name, pairs in signals.items()}
    for each in law.loops:  # a loop that tracks a sum of states (theta - alpha): its c x
        if each.state is None and all(state in series for state in each.measured):
            first = series[next(iter(each.measured))]
            total = sum(weight * series[state].values for state, weight in each.measured.items())
            series[each.name] = Series(first.t, np.asarray(total, dtype=float))
            if all(state in trim for state in each.measured):
                trim[each.name] = each.trim_value(trim)
    return Flight(
        signals=series,
        setpoints=setpoints,
        references={loop: Series.from_pairs(pairs) for loop, pairs in references.items()},
        trim=trim,
        warnings=warnings,
    )
