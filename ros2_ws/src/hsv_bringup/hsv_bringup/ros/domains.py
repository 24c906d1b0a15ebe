"""One run per vehicle and domain: the nodes of another run found before a launch starts.

Two runs of the same vehicle (same node names, same namespace) in one ROS domain read each
other's plant: the controllers answer both plants' states, each launcher collects both runs'
states. Before it starts a node, a launching command (``hsv up``, ``hsv demo`` and so
``make run``, ``hsv replay``) therefore watches the graph of its domain for
:data:`DISCOVERY_WINDOW` seconds for the project's nodes in its namespace (:data:`RUN_NODES`)
and refuses (:class:`DomainInUse`) if it sees any, before anything is started or written.
Another namespace is another vehicle, not a clash.

``--domain auto`` moves instead: the domain of ``ROS_DOMAIN_ID`` if it is free, else the first
free one of :data:`AUTO_DOMAINS`. A domain is free when none of the run's node names is seen
there and no other launch or test on this machine holds its lock file (``ID.lock`` in
:data:`LOCKS_VARIABLE`'s directory, by default ``$TMPDIR/hsv_domains``): a launch holds a
shared lock on its domain's file while it runs, ``--domain auto`` an exclusive one, so that two
``--domain auto`` launches never pick the same domain, and an ``auto`` launch never moves into a
domain where another launch of this machine is still starting its nodes (not yet in the graph).

Two launchers started within one discovery window of each other can still miss each other's
nodes; each run then still ignores the other's status and states (the run id and the
publisher check of :mod:`hsv_bringup.ros.launcher`).
"""

import contextlib
import dataclasses
import fcntl
import os
import pathlib
import tempfile
import time
import typing
from collections.abc import Iterable, Sequence

from hsv_bringup.ros import stopping

# Seconds the graph is watched before a launch. Localhost discovery takes well under a second
# (a new participant announces itself at once, the others answer); a loaded machine is slower.
DISCOVERY_WINDOW = 3.0
# Once a clash is seen: a little longer, to name every node of the other run.
COMPLETION_WINDOW = 0.5
# The nodes of a run of the project (the launcher's own Supervisor included).
RUN_NODES = (
    'hsv_plant',
    'hsv_controller',
    'gm_tuner',
    'hsv_recorder',
    'hsv_foxglove',
    'hsv_launcher',
)
AUTO = 'auto'
# The domains ``--domain auto`` tries: ids whose ports every DDS vendor maps without clashing
# with the ephemeral range (0 is everybody's default, so never picked).
AUTO_DOMAINS = range(1, 102)
LARGEST_DOMAIN = 232
LOCKS_VARIABLE = 'HSV_DOMAIN_LOCKS'
# The exit code of a launch refused because another run uses its domain.
EXIT_IN_USE = 4


class DomainInUse(RuntimeError):
    """Another run uses the domain (or no free one was found); the message says which."""


def locks_directory() -> pathlib.Path:
    """The directory of the domain lock files (created when missing)."""
    default = pathlib.Path(tempfile.gettempdir()) / 'hsv_domains'
    directory = pathlib.Path(os.environ.get(LOCKS_VARIABLE) or default)
    directory.mkdir(parents=True, exist_ok=True)
    return directory


def current_domain() -> int:
    """The domain of ``ROS_DOMAIN_ID`` (0 when unset, as in ROS)."""
    return int(os.environ.get('ROS_DOMAIN_ID') or 0)


def parse_domain(text: str) -> int | str:
    """A ``--domain`` value: ``auto`` or a domain id (0..232), as given."""
    if text == AUTO:
        return AUTO
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f'{text!r} is neither a domain id nor {AUTO!r}') from None
    if not 0 <= value <= LARGEST_DOMAIN:
        raise ValueError(f'a domain id is in [0, {LARGEST_DOMAIN}], not {text}')
    return value


def _lock(name: str, exclusive: bool) -> typing.IO | None:
    """The open lock file ``name`` (in :func:`locks_directory`) if its lock could be taken at
    once, else None."""
    handle = (locks_directory() / name).open('a')
    try:
        fcntl.flock(handle, (fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH) | fcntl.LOCK_NB)
    except BlockingIOError:
        handle.close()
        return None
    return handle


def _close(locks: Iterable[typing.IO]) -> None:
    for lock in locks:
        with contextlib.suppress(OSError):
            lock.close()


def _vehicle_lock_name(domain_id: int, namespace: str) -> str:
    """The lock file of one vehicle (namespace) of a domain: held by the launch running it."""
    vehicle = namespace.strip('/').replace('/', '.')
    return f'{domain_id}.run{"." + vehicle if vehicle else ""}.lock'


def nodes_seen(
    domain_id: int,
    namespace: str,
    names: Sequence[str] = RUN_NODES,
    window: float = DISCOVERY_WINDOW,
) -> list[str]:
    """Full names of the nodes ``names`` in ``namespace`` ('' or '/a') that the graph of
    ``domain_id`` shows within ``window`` seconds (sorted; empty if none)."""
    import rclpy

    wanted = '/' + namespace.strip('/')
    context = rclpy.Context()
    with stopping.deferred():  # a signal now would leave the context half set up
        stopping.rclpy_init(context=context, domain_id=domain_id)
    try:
        probe = rclpy.create_node(
            '_hsv_domain_probe',
            context=context,
            enable_rosout=False,
            start_parameter_services=False,
        )
        deadline = time.monotonic() + window
        seen = []
        while True:
            seen = sorted(
                f'{space.rstrip("/")}/{name}'
                for name, space in probe.get_node_names_and_namespaces()
                if space == wanted and name in names
            )
            if seen:
                deadline = min(deadline, time.monotonic() + COMPLETION_WINDOW)
            if time.monotonic() >= deadline:
                break
            time.sleep(0.05)
        probe.destroy_node()
        return seen
    finally:
        with stopping.deferred():
            context.try_shutdown()


@dataclasses.dataclass
class DomainClaim:
    """The domain a launch runs in; its lock files are held until :meth:`release`."""

    domain_id: int
    moved_from: int | None  # the domain of ROS_DOMAIN_ID, when --domain auto moved away
    reason: str  # why it moved (empty if it did not)
    locks: list = dataclasses.field(default_factory=list)

    def release(self) -> None:
        _close(self.locks)
        self.locks = []

    def line(self, command: str) -> str | None:
        """What the launch says first when it moved, else None."""
        if self.moved_from is None:
            return None
        return f'{command}: running in ROS_DOMAIN_ID {self.domain_id} ({self.reason})'


def _in_use(domain_id: int, namespace: str, seen: Iterable[str]) -> str:
    where = f' in namespace {namespace}' if namespace.strip('/') else ''
    return f'another run is using ROS_DOMAIN_ID {domain_id}{where} (nodes {", ".join(seen)} seen)'


def _starting(domain_id: int, namespace: str) -> str:
    where = f' in namespace {namespace}' if namespace.strip('/') else ''
    return (
        f'another launch on this machine is starting or running a run in ROS_DOMAIN_ID '
        f'{domain_id}{where}'
    )


def _try(domain_id, namespace, names, window, exclusive, vehicle):
    """(locks, why not): the locks of ``domain_id`` taken and its graph free, or ([], the
    reason it is not free). The graph first (its answer names the other run's nodes), then
    the vehicle's lock (a launch whose nodes are not in the graph yet)."""
    locks = []
    domain_lock = _lock(f'{domain_id}.lock', exclusive)
    if domain_lock is not None:
        locks.append(domain_lock)
    elif exclusive:
        return [], f'ROS_DOMAIN_ID {domain_id} is held by another launch or test here'
    seen = nodes_seen(domain_id, namespace, names, window)
    if seen:
        _close(locks)
        return [], _in_use(domain_id, namespace, seen)
    if vehicle:
        lock = _lock(_vehicle_lock_name(domain_id, namespace), exclusive=True)
        if lock is None:
            _close(locks)
            return [], _starting(domain_id, namespace)
        locks.append(lock)
    return locks, ''


def claim(
    request: int | str | None,
    namespace: str = '',
    names: Sequence[str] = RUN_NODES,
    window: float = DISCOVERY_WINDOW,
    vehicle: bool = True,
) -> DomainClaim:
    """Check the domain of a launch and hold it; sets ``ROS_DOMAIN_ID`` for this process and
    the nodes it starts.

    request: None or '' (the domain of ROS_DOMAIN_ID), a domain id, or :data:`AUTO`.
    vehicle: the launch runs the vehicle of ``namespace`` (``hsv up``, ``demo``): it holds
    the vehicle's lock file, so that a second launch of it on this machine is refused at once,
    even while the first one's nodes are not yet in the graph.
    Raises :class:`DomainInUse` if the nodes ``names`` of another run are seen in
    ``namespace`` of the requested domain (with AUTO: if no domain is free).
    """
    current = current_domain()
    if request != AUTO:
        domain_id = current if request in (None, '') else int(request)
        # A shared lock on the domain's file marks it as used for --domain auto launches; a
        # held exclusive lock (an auto launch, a test) does not stop this one: the graph and
        # the vehicle's lock decide.
        locks, why_not = _try(domain_id, namespace, names, window, False, vehicle)
        if why_not:
            raise DomainInUse(f'{why_not}; stop it, or use --namespace NS, or --domain {AUTO}')
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        return DomainClaim(domain_id, None, '', locks)
    reason = ''
    for domain_id in (current, *(d for d in AUTO_DOMAINS if d != current)):
        locks, why_not = _try(domain_id, namespace, names, window, True, vehicle)
        if not why_not:
            os.environ['ROS_DOMAIN_ID'] = str(domain_id)
            moved = None if domain_id == current else current
            return DomainClaim(domain_id, moved, reason, locks)
        reason = reason or why_not
    raise DomainInUse(
        f'no free ROS domain: each of {current} and {AUTO_DOMAINS.start}..'
        f'{AUTO_DOMAINS.stop - 1} has nodes of another run or is held by another launch'
    )
