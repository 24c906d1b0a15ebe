"""The run-status contract: the state of a run as machine-readable JSON (no ROS import).

Every node of a run (plant, controller) publishes its status on the status topic
(:data:`hsv_sim.contract.interface.STATUS`, ``/hsv/status``, ``std_msgs/msg/String``, reliable,
transient local, depth 1 per publisher: a late subscriber gets each node's newest status) with every
report it makes on /diagnostics, i.e. at each change and once a second: one JSON object per message,

    {"schema": "hsv_run_status/1", "node": "hsv_plant", "state": "running",
     "sim_time": 12.34, "reason": null, "rejected": {"hsv/actuators": 0, "parameters": 1},
     "last_rejection": {"input": "parameters", "reason": "...", "sim_time": 3.0}, ...}

Keys common to every node: :data:`SCHEMA`, :data:`NODE`, :data:`STATE`, :data:`SIM_TIME` (s),
:data:`REASON` (why the run stopped or finished; why the node waits; else null),
:data:`REJECTED` (rejected inputs, count by input name), :data:`LAST_REJECTION` (the newest one:
input, reason, sim_time; or null), :data:`RUN_ID` (the launch the node belongs to: the token
its launcher passed it in the :data:`RUN_ID_VARIABLE` environment variable, or null when
started otherwise; a launcher accepts the status of its own nodes only) and, for the plant and
the controller, :data:`WRITERS` (the GIDs of the node's publishers by topic, hex: a launcher
takes states and commands from its own nodes' publishers only). The plant adds :data:`TIME_MODE`,
:data:`CONTROLLER_LOST` and :data:`VEHICLE` (its state at ``sim_time``: name -> value, SI/rad, the
names of /hsv/state), and both :data:`SUBSCRIBERS` (the subscriptions matched by the
publishers of their streams, by topic: a launcher starts a run only once every reader is
matched, or the first messages miss it); the controller :data:`MODE`, :data:`REFERENCES`
(loop -> absolute setpoint, SI/rad), :data:`FOLLOWING` (the loops its mode tracks) and
:data:`GAINS`; the recorder :data:`PUBLISHERS` (the publishers matched by its subscriptions,
by topic: the other half of "nothing of the run is lost", see :func:`all_matched`),
:data:`MESSAGES` (recorded so far), :data:`LOST` (messages known lost) and :data:`OUTPUT`
(the bag directory). The plant and the controller add, for their inputs that one node only
should drive (:data:`hsv_sim.contract.interface.DRIVERS`), :data:`OTHER_PUBLISHERS` (topic -> the
other nodes that publish on it) and :data:`IGNORED` (topic -> messages of theirs ignored); the
plant :data:`CLAMPED` (actuator commands saturated to the actuators' ranges). Topics are full
names (``/hsv/state``, ``/a/hsv/state``).

States: the plant is :data:`READY` (trimmed at t = 0, waiting to be started), :data:`RUNNING`,
:data:`PAUSED`, :data:`FINISHED` (reached its duration) or :data:`STOPPED` (cannot go on: the
reason says why); the controller is :data:`WAITING` (no trim yet), :data:`READY` or
:data:`STALE` (no state for longer than its timeout); the recorder is :data:`RUNNING`
(recording) or :data:`STOPPED` (a write failed: the bag is closed, the reason says why).
/diagnostics carries the same events for people and monitoring tools; programs read this
contract.

Why JSON in a ``std_msgs/String`` rather than ``diagnostic_msgs/KeyValue`` lists: values keep
their types (numbers, booleans, null, nested maps) instead of strings each reader re-parses,
one ``json.loads`` reads a message in any language or tool (Foxglove shows it as a tree), and
the ``schema`` key versions the contract.
"""

import dataclasses
import json
import math
import os
from collections.abc import Iterable
from typing import Any, Protocol

SCHEMA = 'schema'
NODE = 'node'
STATE = 'state'
SIM_TIME = 'sim_time'
REASON = 'reason'
REJECTED = 'rejected'
LAST_REJECTION = 'last_rejection'
TIME_MODE = 'time_mode'
CONTROLLER_LOST = 'controller_lost'
SUBSCRIBERS = 'subscribers'
MODE = 'mode'
REFERENCES = 'references'
FOLLOWING = 'following'
GAINS = 'gains'
PUBLISHERS = 'publishers'
MESSAGES = 'messages'
LOST = 'lost'
OUTPUT = 'output'
RUN_ID = 'run_id'
WRITERS = 'writers'
VEHICLE = 'vehicle'

# The environment variable in which a launcher passes its run id to the nodes it starts.
RUN_ID_VARIABLE = 'HSV_RUN_ID'
OTHER_PUBLISHERS = 'other_publishers'
IGNORED = 'ignored'
CLAMPED = 'clamped'

VERSION = 'hsv_run_status/1'

READY = 'ready'
RUNNING = 'running'
PAUSED = 'paused'
FINISHED = 'finished'
STOPPED = 'stopped'
WAITING = 'waiting'
STALE = 'stale'
STATES = (READY, RUNNING, PAUSED, FINISHED, STOPPED, WAITING, STALE)
ENDED = frozenset((FINISHED, STOPPED))

# The input names of REJECTED besides topics (which are named by their topic).
PARAMETERS = 'parameters'


class StatusError(ValueError):
    """A message is not a run status of this contract; the message says why."""


def _plain(value: Any) -> Any:
    """JSON-safe copy: non-finite floats become null (JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def encode(node: str, state: str, sim_time: float, **fields: object) -> str:
    """The status text of ``node`` in ``state`` at ``sim_time`` (s); ``fields`` add keys. The
    run id is this process's (:func:`run_id`)."""
    if state not in STATES:
        raise ValueError(f'unknown run state {state!r}; one of {list(STATES)}')
    document = {
        SCHEMA: VERSION,
        NODE: node,
        STATE: state,
        SIM_TIME: float(sim_time),
        REASON: None,
        RUN_ID: run_id(),
    }
    document.update(fields)
    return json.dumps(_plain(document), allow_nan=False)


def decode(text: str) -> dict:
    """The status object of a status message's text; StatusError if it is not one."""
    try:
        document = json.loads(text)
    except ValueError as exc:
        raise StatusError(f'run status is not JSON: {exc}') from None
    if not isinstance(document, dict) or document.get(SCHEMA) != VERSION:
        raise StatusError(f'not a {VERSION} run status: {text[:80]!r}')
    missing = [key for key in (NODE, STATE, SIM_TIME) if key not in document]
    if missing or document[STATE] not in STATES:
        raise StatusError(f'run status lacks {missing or [STATE]}: {text[:80]!r}')
    return document


def run_id() -> str | None:
    """The run id a launcher gave this process (:data:`RUN_ID_VARIABLE`), or None."""
    return os.environ.get(RUN_ID_VARIABLE) or None


def with_run_id(values: dict) -> dict:
    """``values`` (the key-values of a /diagnostics status) with :data:`RUN_ID` added when this
    process belongs to a launch: a launcher shows the diagnostics of its own nodes only."""
    launch = run_id()
    return values if launch is None else {**values, RUN_ID: launch}


class _Count(Protocol):
    @property
    def count(self) -> int: ...


class Watch(Protocol):
    """What a status reads of a node's watch of one single-driver input (the glue's
    :class:`hsv_sim.ros.input_sources.SingleDriver`; the contract does not import the glue)."""

    @property
    def topic(self) -> str: ...

    @property
    def ignored(self) -> _Count: ...

    @property
    def others(self) -> list[str]: ...


def input_fields(watches: Iterable[Watch]) -> dict:
    """The OTHER_PUBLISHERS and IGNORED keys of a status, from a node's watches of its
    single-driver inputs (:class:`hsv_sim.ros.input_sources.SingleDriver`)."""
    return {
        OTHER_PUBLISHERS: {w.topic: w.others for w in watches},
        IGNORED: {w.topic: w.ignored.count for w in watches},
    }


def all_matched(status: dict | None, key: str, topics: Iterable[str], minimum: int = 1) -> bool:
    """True if ``status`` (a decoded run status, or None) counts at least ``minimum`` matched
    endpoints under ``key`` (:data:`SUBSCRIBERS` or :data:`PUBLISHERS`) on every one of
    ``topics`` (full names)."""
    counts = (status or {}).get(key) or {}
    return all(isinstance(counts.get(topic), int) and counts[topic] >= minimum for topic in topics)


@dataclasses.dataclass
class Rejections:
    """Rejected inputs of one node: a count per input name and the newest rejection."""

    counts: dict = dataclasses.field(default_factory=dict)
    last: dict | None = None

    def add(self, source: str, reason: str, sim_time: float) -> None:
        self.counts[source] = self.counts.get(source, 0) + 1
        self.last = {'input': source, 'reason': reason, SIM_TIME: float(sim_time)}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def fields(self) -> dict:
        """The REJECTED and LAST_REJECTION keys of a status."""
        return {REJECTED: dict(self.counts), LAST_REJECTION: self.last}
