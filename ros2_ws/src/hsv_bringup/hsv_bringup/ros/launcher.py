"""The project's own launcher: the nodes as separate processes, their health, a clean stop.

``launch``/``launch_ros`` are not installable from PyPI, so ``hsv up`` uses this module; users
of a full ROS install have ``launch/hsv.launch.py`` for the same graph. A :class:`Supervisor`
node in the launcher's process reads the nodes' run status (/hsv/status, the contract of
:mod:`hsv_sim.contract.run_status`), shows /diagnostics to the user, collects /hsv/state and
/hsv/actuators (for the step metrics and the trajectory file), calls the tune and pause
services, and ends the run when the plant's status says it finished or stopped, or when a node
process dies.

A run takes its data from the nodes it started only: the launcher gives its node processes a run id
(:data:`hsv_sim.contract.run_status.RUN_ID_VARIABLE`), and its Supervisor ignores run statuses and
/diagnostics without it, and states and commands whose publisher is not one of its own nodes' (their
GIDs are in their run status, :data:`hsv_sim.contract.run_status.WRITERS`); what it ignored is
counted and said (another run in the domain, a rogue publisher).
"""

import dataclasses
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any, Literal

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from hsv_sim.contract import run_status as rs
from hsv_sim.contract.interface import qualified
from hsv_sim.ros import endpoint_ids
from hsv_sim.ros import runtime as rc
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from hsv_bringup.ros import domains, stopping


class LaunchError(RuntimeError):
    """The run could not start or ended abnormally; the message says why."""


def executable(name: str) -> str:
    """Path of a console script of the project (the venv's bin, else PATH)."""
    beside = pathlib.Path(sys.executable).parent / name
    if beside.exists():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        raise LaunchError(f'executable {name!r} not found; is the venv installed (make venv)?')
    return found


def ros_arguments(
    parameters: Mapping[str, object] | None = None,
    params_files: Iterable[str | pathlib.Path] = (),
    namespace: str = '',
) -> list[str]:
    """``--ros-args [-r __ns:=NS -r /clock:=NS/clock] --params-file F ... -p name:=value ...``.

    The files come first: the last value given for a name wins, so the ``-p`` overrides of
    the command line take precedence over the shared parameter files. In a namespace the
    node's time source (which reads ``/clock``) follows the clock of its own vehicle.
    """
    args = ['--ros-args']
    if namespace:
        args += [
            '-r',
            f'__ns:={namespace}',
            '-r',
            f'/clock:={qualified(rc.TOPIC_CLOCK, namespace)}',
        ]
    for path in params_files:
        args += ['--params-file', str(path)]
    for name, value in (parameters or {}).items():
        if isinstance(value, bool):
            text = str(value).lower()
        elif isinstance(value, (list, tuple)):
            text = '[' + ','.join(f"'{item}'" for item in value) + ']'
        else:
            text = str(value)
        args += ['-p', f'{name}:={text}']
    return args


@dataclasses.dataclass
class NodeProcess:
    """One node in its own process, its output in a log file."""

    name: str
    command: list
    log_path: pathlib.Path
    process: subprocess.Popen | None = None

    def start(self, env: Mapping[str, str]) -> None:
        """Start the node in a session of its own (a Ctrl-C at the terminal reaches the
        launcher alone, which stops the nodes in order). Where util-linux's setpriv exists, the
        node also gets SIGTERM if the launcher dies without stopping it (killed, crashed)."""
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        log = self.log_path.open('w')
        setpriv = shutil.which('setpriv')
        guard = [setpriv, '--pdeathsig', 'TERM', '--'] if setpriv else []
        with stopping.deferred():  # a process started must be known, to be stopped
            self.process = subprocess.Popen(
                [*guard, *self.command],
                stdout=log,
                stderr=subprocess.STDOUT,
                env=env,
                start_new_session=True,
            )
        log.close()

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def tail(self, lines: int = 5) -> str:
        try:
            return '\n'.join(self.log_path.read_text().strip().splitlines()[-lines:])
        except OSError:
            return ''


def stop_processes(
    processes: Sequence[NodeProcess], timeout: float = 10.0
) -> dict[str, int | None]:
    """SIGINT every process (nodes shut down cleanly, the recorder closes its bag), then
    SIGTERM and finally SIGKILL what is still running after ``timeout`` seconds. A stop signal
    to the launcher meanwhile does not cut it short (it would orphan the nodes)."""
    with stopping.deferred():
        return _stop_processes(processes, timeout)


def _stop_processes(processes, timeout):
    for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        running = [p for p in processes if p.alive()]
        for node in running:
            node.process.send_signal(sig)
        deadline = time.monotonic() + wait
        for node in running:
            try:
                node.process.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
    return {node.name: node.process.returncode for node in processes if node.process}


STREAM_TOPICS = (rc.TOPIC_STATE, rc.TOPIC_ACTUATORS)
# Wall seconds between two drains of the run's streams.
BATCH_PERIOD = 0.01
# The collector's history per topic: seconds of a fast lockstep run (thousands of messages per
# second) in which the launcher may be starved of CPU without losing one.
COLLECTOR_QOS = QoSProfile(
    depth=20000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
)


class StreamCollector:
    """Collects every /hsv/state and /hsv/actuators message of a run, off the executor.

    A lockstep run publishes thousands of messages per second; rclpy's executor spends far
    more per message than the plant spends per step, and on two cores that slows the run it
    watches. A hidden node of its own, outside the executor, is drained by one thread through
    a wait set built once; the messages are kept serialized and decoded only when read.
    Each is taken with its publisher's GID and kept only if that publisher is the run's.
    """

    def __init__(
        self,
        context_node: Node,
        topics: Iterable[str] = STREAM_TOPICS,
        owners: Callable[[str], set[str]] | None = None,
    ) -> None:
        """owners: callable(full topic name) -> the GIDs of the run's publishers of that topic
        (empty while they are not known: messages wait until they are), or None to keep
        every publisher's messages."""
        self.node = Node(
            '_hsv_launcher_streams',
            namespace=context_node.get_namespace(),
            context=context_node.context,
        )
        self.subscriptions = {
            topic: self.node.create_subscription(
                JointState, topic, lambda _msg: None, COLLECTOR_QOS, raw=True
            )
            for topic in topics
        }
        self._owners = owners
        self._takers = {
            topic: endpoint_ids.SerializedTaker(subscription)
            for topic, subscription in self.subscriptions.items()
        }
        self._raw: dict[str, list] = {topic: [] for topic in self.subscriptions}
        # (data, GID) taken before the run's publishers were known; sorted once they are.
        self._unsorted: dict[str, list] = {topic: [] for topic in self.subscriptions}
        self.ignored: dict[str, int] = {topic: 0 for topic in self.subscriptions}
        self._decoded: dict[str, list] = {topic: [] for topic in self.subscriptions}
        self._lock = threading.Lock()  # guards _raw: held only to append or to slice
        self._decode_lock = threading.Lock()  # guards _decoded
        self._stop = threading.Event()
        # Drain passes completed: a reader that must see everything a departed publisher
        # delivered waits for a pass that began after it left (no wall-time margin).
        self.passes = 0
        self._thread = threading.Thread(target=self._drain, daemon=True)
        if self.subscriptions:
            self._thread.start()

    def _drain(self) -> None:
        wait_set = _rclpy.WaitSet(len(self.subscriptions), 0, 0, 0, 0, 0, self.node.context.handle)
        while not self._stop.is_set():
            wait_set.clear_entities()
            for subscription in self.subscriptions.values():
                wait_set.add_subscription(subscription.handle)
            wait_set.wait(100_000_000)
            for topic, taker in self._takers.items():
                taken = []
                while (message := taker.take()) is not None:
                    taken.append(message)
                self._sort(topic, taken)
            self.passes += 1
            # Waking once per batch rather than per message: far less CPU taken from the
            # run; the subscriptions' depth holds many batches.
            self._stop.wait(BATCH_PERIOD)

    def _sort(self, topic: str, taken: Any) -> None:
        """Keep the messages of ``taken`` ((data, GID) pairs) whose publisher is the run's."""
        owners = None
        if self._owners is not None:
            owners = self._owners(self.subscriptions[topic].topic_name)
            if not owners:
                self._unsorted[topic].extend(taken)
                return
        taken, self._unsorted[topic] = self._unsorted[topic] + taken, []
        kept = [data for data, gid in taken if owners is None or gid in owners]
        with self._lock:
            self._raw[topic].extend(kept)
            self.ignored[topic] += len(taken) - len(kept)

    def messages(self, topic: str) -> list[Any]:
        """Every message of ``topic`` received so far, decoded, in arrival order (none if the
        topic is not collected)."""
        if topic not in self.subscriptions:
            return []
        # Decoding thousands of messages takes a while: never while the drain waits to append.
        with self._decode_lock:
            decoded = self._decoded[topic]
            with self._lock:
                fresh = self._raw[topic][len(decoded) :]
            decoded.extend(deserialize_message(data, JointState) for data in fresh)
            return list(decoded)

    def latest(self, topic: str) -> Any:
        """The newest message of ``topic``, decoded, or None."""
        with self._lock:
            raw = self._raw.get(topic)
            data = raw[-1] if raw else None
        return None if data is None else deserialize_message(data, JointState)

    def ignored_counts(self) -> dict[str, int]:
        """{topic: messages ignored as not from the run's publishers}."""
        with self._lock:
            return dict(self.ignored)

    def matched(self) -> bool:
        return all(sub.get_publisher_count() >= 1 for sub in self.subscriptions.values())

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)
        for taker in self._takers.values():
            taker.close()
        self.node.destroy_node()


class Supervisor(Node):
    """Watches the run from inside the ROS graph."""

    failure: str | None = None  # why the thread spinning this node stopped, if it did

    def __init__(
        self, collect: bool = True, namespace: str = '', run_id: str | None = None
    ) -> None:
        """collect: keep every /hsv/state and /hsv/actuators message (for the trajectory and
        the step metrics); without it the Supervisor adds no reader to those topics, and so no
        work to the lockstep loop. namespace: the vehicle's ('' for none); the Supervisor
        lives in it, so that it sees that vehicle's topics, services and diagnostics only.
        run_id: the run id given to the run's nodes: statuses, diagnostics, states and
        commands of other nodes are ignored (and counted); None takes every node's."""
        super().__init__('hsv_launcher', namespace=namespace or None)
        self.run_id = run_id
        # own node name -> {full topic: publisher GID}
        self._writers: dict[str, dict[str, str]] = {}
        self.ignored_statuses = 0  # run statuses of nodes this run did not start
        self.ignored_diagnostics = 0  # /diagnostics statuses of such nodes
        # Diagnostics of this vehicle's nodes start with this (see runtime.status_prefix).
        self._own = namespace.strip('/') + '/' if namespace.strip('/') else ''
        # /diagnostics status name -> (level, message, values)
        self.statuses: dict[str, tuple[Any, str, Any]] = {}
        # node name -> its newest run status (hsv_sim.contract.run_status)
        self.run_statuses: dict[str, dict[str, Any]] = {}
        # (status name, level, message) in arrival order, not yet printed
        self.changes: list[tuple[str, Any, str]] = []
        # every change of status ever seen, for tests and post-mortems
        self.history: list[tuple[str, Any, str]] = []
        self.trim: dict[str, float] | None = None
        # monotonic time the plant reported the end of the run
        self.finished_at: float | None = None
        self._lock = threading.Lock()
        self.create_subscription(DiagnosticArray, rc.TOPIC_DIAGNOSTICS, self._on_diagnostics, 200)
        self.create_subscription(String, rc.TOPIC_STATUS, self._on_status, rc.STATUS_READER_QOS)
        self.streams = StreamCollector(
            self,
            STREAM_TOPICS if collect else (),
            owners=None if run_id is None else self.own_writers,
        )
        self.create_subscription(JointState, rc.TOPIC_TRIM, self._on_trim, rc.LATCHED_QOS)
        self.pause_client = self.create_client(SetBool, 'hsv_plant/pause')
        self.tune_client = self.create_client(Trigger, 'gm_tuner/tune')

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        with self._lock:
            for status in msg.status:
                name = status.name
                if self._own:
                    if not name.startswith(self._own):
                        continue  # another vehicle's
                    name = name[len(self._own) :]
                elif '/' in name.partition(':')[0]:
                    continue  # a namespaced vehicle's
                if (
                    self.run_id is not None
                    and name.partition(':')[0] in domains.RUN_NODES
                    and not _has_value(status, rs.RUN_ID, self.run_id)
                ):
                    self.ignored_diagnostics += 1  # in the name of a node of the run, not by it
                    continue
                level = rc.level_number(status.level)
                values = {kv.key: kv.value for kv in status.values}
                previous = self.statuses.get(name)
                self.statuses[name] = (level, status.message, values)
                if previous is None or previous[:2] != (level, status.message):
                    self.changes.append((name, level, status.message))
                    self.history.append((name, level, status.message))

    def _on_status(self, msg: String) -> None:
        try:
            status = rs.decode(msg.data)
        except rs.StatusError as exc:
            self.get_logger().warning(f'ignored a run status: {exc}')
            return
        with self._lock:
            if self.run_id is not None and status.get(rs.RUN_ID) != self.run_id:
                self.ignored_statuses += 1
                return
            if isinstance(status.get(rs.WRITERS), dict):
                self._writers[status[rs.NODE]] = status[rs.WRITERS]
            self.run_statuses[status[rs.NODE]] = status
            if status[rs.STATE] == rs.FINISHED and self.finished_at is None:
                self.finished_at = time.monotonic()

    def own_writers(self, topic: str) -> set[str]:
        """The GIDs of the run's own publishers of ``topic`` (a full name), as its nodes'
        run statuses report them."""
        with self._lock:
            return {writers[topic] for writers in self._writers.values() if topic in writers}

    def owners_known(self) -> bool:
        """True once the run's publisher of every collected stream is known (always without
        a run id)."""
        return self.run_id is None or all(
            self.own_writers(subscription.topic_name)
            for subscription in self.streams.subscriptions.values()
        )

    def ignored(self) -> dict[str, int]:
        """What was ignored as not from this run's nodes: {what: count}, counts above 0."""
        streams = self.streams.ignored_counts()
        counts = {
            'states': streams.get(rc.TOPIC_STATE, 0),
            'commands': streams.get(rc.TOPIC_ACTUATORS, 0),
            'run statuses': self.ignored_statuses,
            'diagnostics': self.ignored_diagnostics,
        }
        return {what: count for what, count in counts.items() if count}

    def run_status(self, node: str) -> dict[str, Any] | None:
        """The newest run status of ``node`` (a dict, see hsv_sim.contract.run_status), or None."""
        with self._lock:
            return self.run_statuses.get(node)

    @property
    def states(self) -> list[tuple[int, list[float], list[float]]]:
        """[(t_ns, position, velocity)] of every /hsv/state received, in arrival order."""
        return [
            (rc.stamp_nanoseconds(m.header.stamp), list(m.position), list(m.velocity))
            for m in self.streams.messages(rc.TOPIC_STATE)
        ]

    @property
    def commands(self) -> dict[int, list[float]]:
        """{t_ns: [delta_e, beta_c]} of every /hsv/actuators received."""
        return {
            rc.stamp_nanoseconds(m.header.stamp): list(m.position)
            for m in self.streams.messages(rc.TOPIC_ACTUATORS)
        }

    def destroy_node(self) -> None:
        self.streams.close()
        return super().destroy_node()

    def _on_trim(self, msg: JointState) -> None:
        with self._lock:
            self.trim = dict(zip(msg.name, msg.position, strict=True))

    def streams_matched(self) -> bool:
        """True once the /hsv/state and /hsv/actuators subscriptions have matched their
        publishers (graph discovery alone does not mean that samples will arrive)."""
        return self.streams.matched()

    def status_values(self, prefix: str) -> Any:
        """The key-values of the latest /diagnostics status whose name starts with ``prefix``."""
        status = self.diagnostic_status(prefix)
        return None if status is None else status[2]

    def take_changes(self) -> list[Any]:
        with self._lock:
            changes, self.changes = self.changes, []
        return changes

    def plant_status(self) -> dict[str, Any] | None:
        """The plant's newest run status, or None."""
        return self.run_status('hsv_plant')

    def diagnostic_status(self, prefix: str) -> tuple[Any, str, Any] | None:
        """(level, message, values) of the newest /diagnostics status whose name starts with
        ``prefix`` (what people see), or None."""
        with self._lock:
            for name, status in self.statuses.items():
                if name.startswith(prefix):
                    return status
        return None

    def messages(self, prefix: str = '') -> list[str]:
        """Every status message seen so far from status names starting with ``prefix``."""
        with self._lock:
            return [message for name, _, message in self.history if name.startswith(prefix)]

    def latest_state(self) -> tuple[int, list[float], list[float]] | None:
        last = self.streams.latest(rc.TOPIC_STATE)
        if last is None:
            return None
        return rc.stamp_nanoseconds(last.header.stamp), list(last.position), list(last.velocity)

    def trajectory(
        self,
    ) -> tuple[list[float], list[list[float]], list[list[float] | None]]:
        """(t s, x, u) lists of the states received, each with the command answering it."""
        unique = {}
        for stamp_ns, position, _velocity in self.states:
            unique[stamp_ns] = position  # a republished state replaces its copy
        rows = sorted(unique.items())
        commands = self.commands
        return (
            [stamp_ns * 1e-9 for stamp_ns, _ in rows],
            [position for _, position in rows],
            [commands.get(stamp_ns) for stamp_ns, _ in rows],
        )


def _has_value(status, key, value):
    """``status`` (diagnostic_msgs/DiagnosticStatus) has the key-value ``key: value``."""
    return any(kv.key == key and kv.value == value for kv in status.values)


def ignored_text(counts: Mapping[str, int]) -> str | None:
    """One line for the counts of :meth:`Supervisor.ignored`, or None if nothing was."""
    if not counts:
        return None
    parts = [f'{count} {what}' for what, count in counts.items()]
    listed = ', '.join(parts[:-1]) + (' and ' if len(parts) > 1 else '') + parts[-1]
    return f'ignored {listed} from publishers this run did not start'


class RosSession:
    """rclpy + a Supervisor spinning in a background thread; shut down in the safe order
    (executor, its thread, the node, then rclpy), or the process aborts at exit."""

    def __init__(
        self, collect: bool = True, namespace: str = '', run_id: str | None = None
    ) -> None:
        try:
            with stopping.deferred():  # a signal now would leave rclpy half set up
                stopping.rclpy_init()
                try:
                    self.node = Supervisor(collect, namespace, run_id)
                except Exception:
                    rclpy.try_shutdown()
                    raise
                self.executor = SingleThreadedExecutor()
                self.executor.add_node(self.node)
                self._thread = threading.Thread(target=self._spin, daemon=True)
                self._thread.start()
        except stopping.Stopped:
            # The signal that came meanwhile is raised as the block ends: no caller holds this
            # session yet to close it, so it is closed here (else the process aborts at exit).
            self.close()
            raise

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception as exc:
            if isinstance(exc, ExternalShutdownException) or not self.node.context.ok():
                return  # rclpy shut down under the executor: the session is closing
            # Nothing of the run reaches the launcher any more: say why, and end the run.
            self.node.failure = f'the launcher stopped watching the run: {exc!r}'
            self.node.get_logger().error(self.node.failure)

    def __enter__(self) -> 'RosSession':
        return self

    def __exit__(self, *exc: object) -> Literal[False]:
        self.close()
        return False

    def close(self) -> None:
        with stopping.deferred():
            self.executor.shutdown()
            self._thread.join(timeout=5.0)
            self.node.destroy_node()
            rclpy.try_shutdown()


def child_environment(run_id: str | None = None) -> dict[str, str]:
    """The environment for node processes: this one, unbuffered output, and the run id of
    the launch (:data:`hsv_sim.contract.run_status.RUN_ID_VARIABLE`) if given."""
    env = dict(os.environ)
    env['PYTHONUNBUFFERED'] = '1'
    env.pop(rs.RUN_ID_VARIABLE, None)
    if run_id is not None:
        env[rs.RUN_ID_VARIABLE] = run_id
    return env
