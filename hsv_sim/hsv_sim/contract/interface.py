"""The simulator's topics: one table of names and message types for nodes, bags and tools.

No ROS import, so that the bag tools and the command line read the same table as the nodes
(:mod:`hsv_sim.ros.runtime` builds its publishers and subscriptions from it). Types are in
rosbag2's ``package/msg/Type`` form; values travel in SI units and radians.
"""

import re
from collections.abc import Iterable, Sequence

# Relative names: a node resolves them in its namespace, so that vehicles run side by side in
# one ROS domain under namespaces (``/a/hsv/state``, ``/b/hsv/state``; ``/hsv/state`` without
# one). Each run has its own simulation time: ``clock`` is relative too, and a node with
# use_sim_time (whose time source reads ``/clock``) in a namespace is started with the remap
# ``/clock:=/<namespace>/clock``. /diagnostics stays global, for monitoring tools.
CLOCK = 'clock'
STATE = 'hsv/state'
TRIM = 'hsv/trim'
ACTUATORS = 'hsv/actuators'
DIAGNOSTICS = '/diagnostics'
STATUS = 'hsv/status'  # the run-status contract, see hsv_sim.contract.run_status

# topic -> message type, in the order a recorder subscribes to them (the clock first, so that a
# message and the clock tick of its time, ready together, are taken clock first). The setpoint
# topics (one per loop of the control law, SETPOINT_TYPE) are the law's: they come from its
# definition (hsv_controller.loops.LawDefinition.setpoint_names), through :func:`topic_types`.
TOPIC_TYPES = {
    CLOCK: 'rosgraph_msgs/msg/Clock',
    STATE: 'sensor_msgs/msg/JointState',
    TRIM: 'sensor_msgs/msg/JointState',
    ACTUATORS: 'sensor_msgs/msg/JointState',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    STATUS: 'std_msgs/msg/String',
}
SETPOINT_TYPE = 'std_msgs/msg/Float64'  # absolute setpoints, SI
# Topics shared by every vehicle (absolute names): a replay into a namespace leaves them.
GLOBAL = frozenset(t for t in TOPIC_TYPES if t.startswith('/'))
# Topics whose publishers keep the last message for late subscribers (transient local).
LATCHED = frozenset((TRIM, STATUS))


def topic_types(setpoints: Sequence[str] = ()) -> dict[str, str]:
    """The table with the law's setpoint topics (relative names) after the actuators."""
    table = {}
    for name, type_name in TOPIC_TYPES.items():
        table[name] = type_name
        if name == ACTUATORS:
            table.update(dict.fromkeys(setpoints, SETPOINT_TYPE))
    return table


def recorded_topics(setpoints: Sequence[str] = ()) -> tuple[str, ...]:
    """What a recorder records when not told otherwise: every topic of the table."""
    return tuple(topic_types(setpoints))


# The topics that one node only should drive, and that node (its name, in the namespace of the
# reader): their readers take messages of another publisher only while the driver is absent
# and report every other publisher (hsv_sim.ros.input_sources).
DRIVERS = {STATE: 'hsv_plant', TRIM: 'hsv_plant', ACTUATORS: 'hsv_controller'}

# Joint names of the JointState topics (the state's are hsv_sim.dynamics.STATE_NAMES).
TRIM_NAMES = ('V', 'alpha', 'q', 'h', 'theta', 'beta', 'delta_e', 'beta_c')
ACTUATOR_NAMES = ('delta_e', 'beta_c')

# The longest name made from a namespace (rq/NS/hsv_controller/set_parameters_atomicallyRequest,
# the launch's lock file NN.run.NS.lock) stays well within the 255 characters DDS and the file
# system allow.
MAX_NAMESPACE_LENGTH = 100
_NAME = re.compile(r'^[A-Za-z][A-Za-z0-9_]*(/[A-Za-z][A-Za-z0-9_]*)*$')


def check_namespace(namespace: str) -> str:
    """``namespace`` as ROS writes it (``/a``, ``/fleet/b``; ``''`` for none); ValueError if it
    is not a valid ROS namespace (letters, digits, underscores; tokens start with a letter)."""
    stripped = namespace.strip('/')
    if len(stripped) > MAX_NAMESPACE_LENGTH:
        raise ValueError(
            f'namespace {namespace[:20]!r}... has {len(stripped)} characters, more than '
            f'{MAX_NAMESPACE_LENGTH} (its topic, service and lock file names must stay within '
            "DDS's and the file system's 255)"
        )
    if stripped and not _NAME.match(stripped):
        raise ValueError(
            f'namespace {namespace!r} is not a valid ROS namespace '
            '(tokens of letters, digits and _, each starting with a letter, joined by /)'
        )
    return f'/{stripped}' if stripped else ''


def qualified(name: str, namespace: str = '') -> str:
    """The full name of topic ``name`` for a node in ``namespace`` (absolute names stay)."""
    if name.startswith('/'):
        return name
    namespace = check_namespace(namespace)
    return f'{namespace}/{name}'


def namespace_of(topics: Iterable[str]) -> str:
    """The vehicle namespace of a set of full topic names (a bag's): the prefix of its state
    topic; '' at the root or without a state topic; ValueError if there are several."""
    suffix = '/' + STATE
    found = sorted({t[: -len(suffix)] for t in topics if t.endswith(suffix)})
    if len(found) > 1:
        listed = ', '.join(f or '/' for f in found)
        raise ValueError(f'{len(found)} vehicles ({listed}) in one bag; name the namespace')
    return found[0] if found else ''


def expected_type(full_name: str, setpoints: Sequence[str] = ()) -> str | None:
    """The message type the simulator's nodes use on topic ``full_name`` (of any vehicle
    namespace; ``setpoints`` the law's setpoint topics), or None for a topic that is not one of
    the simulator's."""
    for name, type_name in topic_types(setpoints).items():
        if full_name == name if name.startswith('/') else full_name.endswith('/' + name):
            return type_name
    return None


def type_mismatch(full_name: str, type_name: str, setpoints: Sequence[str] = ()) -> str | None:
    """Why topic ``full_name`` of type ``type_name`` cannot be the simulator's topic of that
    name (one line), or None when it can (the right type, or not a topic of the simulator)."""
    expected = expected_type(full_name, setpoints)
    if expected is None or type_name == expected:
        return None
    return f"{full_name} has type {type_name}, the simulator's topic of that name {expected}"
