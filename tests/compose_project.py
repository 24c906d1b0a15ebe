"""The container test's side of Docker: one compose project of docker/compose.yaml, the probe
containers that watch it (tests/container_probe.py), and the teardown that leaves nothing.

Everything goes through the docker command line and Compose v2 as a user has them; the
project has its own name (so its containers, network and volumes are its own) and the
compose file's DDS settings (its own domain, SUBNET discovery on the project's network).
"""

import json
import os
import pathlib
import re
import subprocess
import time

from conftest import REPO
from hsv_sim.contract.interface import qualified
from hsv_sim.ros import runtime as rc

COMPOSE_FILE = REPO / 'docker' / 'compose.yaml'
TESTS = pathlib.Path(__file__).resolve().parent
PROBE_SCRIPT = '/probe/container_probe.py'
FLAVOUR = os.environ.get('HSV_FLAVOUR', 'pypi')
IMAGE = f'hsv-sim:jazzy-{FLAVOUR}'
COMMAND_TIMEOUT = 180.0  # s: one docker or compose command on a loaded machine
# Variables of the host that would change what the compose file runs.
_HOST_ONLY = ('ROS_', 'RMW_', 'FASTRTPS_', 'FASTDDS_', 'HSV_')


ANSI_CONTROL = re.compile(r'\x1b\[[0-9;?]*[A-Za-z]')  # CSI sequences: colour, erase


class DockerError(AssertionError):
    """A docker command failed; the message holds the command and its output."""


def docker(*args, timeout=COMMAND_TIMEOUT, check=True, env=None):
    """Run ``docker ARGS``; (returncode, stdout, stderr). DockerError if ``check`` fails."""
    command = ['docker', *args]
    try:
        result = subprocess.run(
            command, capture_output=True, text=True, timeout=timeout, env=env, check=False
        )
    except subprocess.TimeoutExpired as exc:
        raise DockerError(f'{" ".join(command)}: no answer within {timeout:g} s') from exc
    if check and result.returncode != 0:
        raise DockerError(
            f'{" ".join(command)} exited {result.returncode}:\n{result.stdout}\n{result.stderr}'
        )
    return result.returncode, result.stdout, result.stderr


def image_user_ids(image=IMAGE):
    """(uid, gid) of the user the image runs its nodes as."""
    _, out, _ = docker('run', '--rm', '--entrypoint', 'id', image)
    fields = dict(part.split('=', 1) for part in out.split())
    return int(fields['uid'].split('(')[0]), int(fields['gid'].split('(')[0])


class ComposeProject:
    """docker/compose.yaml as project ``name`` with the variables ``variables``."""

    def __init__(self, name, variables):
        self.name = name
        self.env = {k: v for k, v in os.environ.items() if not k.startswith(_HOST_ONLY)}
        self.env.update(
            HSV_FLAVOUR=FLAVOUR,
            # The compose file's defaults, stated: a shell's LOCALHOST would cut the containers
            # apart, and the host's domain is no business of the containers.
            ROS_DOMAIN_ID='42',
            ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET',
        )
        self.env.update({key: str(value) for key, value in variables.items()})
        self.detached = []

    def compose(self, *args, profiles=('*',), timeout=COMMAND_TIMEOUT, check=True):
        profile_args = [arg for profile in profiles for arg in ('--profile', profile)]
        return docker(
            'compose', '-p', self.name, '-f', str(COMPOSE_FILE), *profile_args, *args,
            timeout=timeout, check=check, env=self.env,
        )  # fmt: skip

    def up(self, *services):
        """Start ``services`` (detached; never builds: the image is made beforehand)."""
        self.compose('up', '--detach', '--no-build', '--pull', 'never', *services)

    # `run` gets no `--pull never` (Compose 2.26, Debian's, has no such flag): the image is
    # there (checked before any project starts), so `run` neither pulls nor builds it.
    def run(self, service, *command, volumes=(), timeout=COMMAND_TIMEOUT, check=True):
        """``compose run --rm`` of ``command`` in a new container of ``service``."""
        mounts = [arg for volume in volumes for arg in ('--volume', volume)]
        return self.compose(
            'run', '--rm', '--no-TTY', *mounts, service, *command,
            timeout=timeout, check=check,
        )  # fmt: skip

    def run_detached(self, container, service, *command, volumes=()):
        """Start ``command`` in a container named ``container`` of ``service``."""
        mounts = [arg for volume in volumes for arg in ('--volume', volume)]
        self.compose(
            'run', '--detach', '--rm', '--no-TTY', '--name', container,
            *mounts, service, *command,
        )  # fmt: skip
        self.detached.append(container)

    def container(self, service):
        """The id of the (one) container of ``service``, '' if there is none."""
        _, out, _ = self.compose('ps', '--all', '--quiet', service)
        return out.strip()

    def state(self, service):
        """(status, exit code) of the container of ``service``: ('running', 0), ..."""
        container = self.container(service)
        if not container:
            return ('absent', None)
        _, out, _ = docker(
            'inspect', '--format', '{{.State.Status}} {{.State.ExitCode}}', container
        )
        status, code = out.split()
        return status, int(code)

    def wait_exited(self, service, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            status, code = self.state(service)
            if status in ('exited', 'dead'):
                return code
            time.sleep(0.5)
        raise AssertionError(f'{service} still {self.state(service)} after {timeout:g} s')

    def logs(self, service):
        """The service's container log (stdout and stderr), without compose's prefixes and
        terminal control sequences (Compose 2.26 writes an erase-line before each line, even
        with --no-color and no terminal)."""
        _, out, err = self.compose('logs', '--no-color', '--no-log-prefix', service)
        return ANSI_CONTROL.sub('', out + err)

    def down(self):
        """Stop every service of every profile (SIGINT through tini) and remove the
        containers, the network and the volumes; also the probes'."""
        for container in self.detached:
            docker('rm', '--force', container, check=False)
        self.compose('down', '--volumes', '--remove-orphans', '--timeout', '20')

    def leftovers(self):
        """{'containers'|'networks'|'volumes': [names]} that still carry the project's label."""
        label = f'label=com.docker.compose.project={self.name}'
        found = {}
        for kind, listing in (
            ('containers', ('ps', '--all', '--filter', label, '--format', '{{.Names}}')),
            ('networks', ('network', 'ls', '--filter', label, '--format', '{{.Name}}')),
            ('volumes', ('volume', 'ls', '--filter', label, '--format', '{{.Name}}')),
        ):
            _, out, _ = docker(*listing)
            found[kind] = out.split()
        return {kind: names for kind, names in found.items() if names}


class Probe:
    """A container of the ``cli`` service running ``container_probe.py listen``: every
    message of the project's topics (/clock only with ``clock``), as another container
    receives it, in a JSON-lines file in ``out_dir`` (a host directory the image's user can
    write)."""

    def __init__(self, project, out_dir, name, clock=False):
        self.project = project
        self.container = f'{project.name}-probe-{name}'
        self.path = pathlib.Path(out_dir) / f'{name}.jsonl'
        self.records = []
        self.ended = None
        self._stream = None
        self._partial = ''
        project.run_detached(
            self.container, 'cli', 'python3', PROBE_SCRIPT, 'listen', f'/out/{name}.jsonl',
            *([] if clock else ['--no-clock']),
            volumes=[f'{TESTS}:/probe:ro', f'{out_dir}:/out'],
        )  # fmt: skip
        self.wait_for(lambda records: True, 60.0, 'the probe subscribed')

    def _read(self):
        if self._stream is None:
            if not self.path.exists():
                return
            self._stream = self.path.open(encoding='utf-8')
        text = self._partial + self._stream.read()
        lines = text.split('\n')
        self._partial = lines.pop()
        for line in lines:
            record = json.loads(line)
            if 'ready' in record:
                self.ready = True
            elif 'end' in record:
                self.ended = record['end']
            else:
                self.records.append(record)

    def _alive(self):
        code, out, _ = docker(
            'inspect', '--format', '{{.State.Running}}', self.container, check=False
        )
        return code == 0 and out.strip() == 'true'

    def wait_for(self, predicate, timeout, what):
        """Poll until ``predicate(records)`` holds; AssertionError after ``timeout`` s."""
        deadline = time.monotonic() + timeout
        while True:
            self._read()
            if getattr(self, 'ready', False) and predicate(self.records):
                return self.records
            if time.monotonic() > deadline:
                raise AssertionError(f'probe {self.container}: not {what} within {timeout:g} s')
            if not self._alive() and self.ended is None:
                self._read()
                raise AssertionError(f'probe {self.container} ended before {what}')
            time.sleep(0.25)

    def stop(self, timeout=60.0):
        """SIGINT (through tini), wait for its last line; the records received."""
        docker('kill', '--signal', 'INT', self.container, check=False)
        deadline = time.monotonic() + timeout
        while self.ended is None:
            self._read()
            if time.monotonic() > deadline:
                raise AssertionError(f'probe {self.container} did not finish within {timeout:g} s')
            time.sleep(0.25)
        if self._stream is not None:
            self._stream.close()
        return self.records

    # -- what it received ------------------------------------------------------------------

    def of(self, topic):
        return [record for record in self.records if record['topic'] == topic]

    def states(self):
        """[(stamp ns, {name: value})] of /hsv/state in order of arrival."""
        return [
            (record['stamp'], dict(zip(record['names'], record['position'], strict=True)))
            for record in self.of(qualified(rc.TOPIC_STATE))
        ]

    def statuses(self, node):
        """[(stamp ns, level, message, values)] of ``node``'s /diagnostics statuses."""
        return [
            (record['stamp'], status['level'], status['message'], status['values'])
            for record in self.of(rc.TOPIC_DIAGNOSTICS)
            for status in record['status']
            if status['name'].startswith(node)
        ]
