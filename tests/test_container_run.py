"""The images for real: the nodes in containers of docker/compose.yaml, driven and watched
from other containers of the same compose project over DDS (the compose network, UDP).

Run by ``make test-container`` (which makes the engine, Compose v2, the base image and the
image first: docker/provision.sh) and by CI; marked ``container``, so that ``make check``
leaves it out. The flavour is HSV_FLAVOUR (default pypi, the one that builds without a
registry). Every project is taken down, and checked to leave no container, network or
volume, also when a step fails.

- a recorded lockstep run: tune through /gm_tuner/tune from the cli service, altitude and
  velocity steps tracked, the controller killed and started again, ``down`` with the
  recorder running; the bag on the host against what the probe received; its replay;
- a real-time run: the same steps tracked at 1x;
- bad input: an unwritable bags directory, a missing bag, a bad parameter file.
"""

import contextlib
import json
import math
import os
import re
import shutil
import subprocess
import sys

import pytest
from bag_helpers import read_independently
from compose_project import (
    COMPOSE_FILE,
    FLAVOUR,
    IMAGE,
    PROBE_SCRIPT,
    TESTS,
    ComposeProject,
    Probe,
    docker,
    image_user_ids,
)
from conftest import VENV_BIN
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LAW
from hsv_sim.contract.interface import qualified
from hsv_sim.ros import runtime as rc

pytestmark = pytest.mark.container

NS = 1_000_000_000
CONTROL_PERIOD = 10_000_000  # ns (plant.yaml)
SETTLE = 30 * NS  # simulation time after a step at which it is checked
ALTITUDE_STEP, ALTITUDE_TOLERANCE = 50.0, 1.0  # m
VELOCITY_STEP, VELOCITY_TOLERANCE = 30.0, 0.5  # m/s
# A recorded lockstep run held to 2x real time: on a two-core machine loaded by other work the
# recorder then keeps every message (checked), and the probe nearly every one.
LOCKSTEP_MAX_RTF = 2
RECORDER = ('hsv_recorder',)  # the node a step waits for besides the controller
REPLAY_RATE = 5


# -- set-up --------------------------------------------------------------------------------


@pytest.fixture(scope='module')
def image_ids():
    """(uid, gid) of the image's user; fails with what to do if the image is not there."""
    if shutil.which('docker') is None or docker('info', check=False)[0] != 0:
        pytest.fail('no Docker engine answers: run `make test-container` (docker/provision.sh)')
    if docker('compose', 'version', check=False)[0] != 0:
        pytest.fail('no Compose v2 (`docker compose`): run docker/provision.sh compose')
    if docker('image', 'inspect', IMAGE, check=False)[0] != 0:
        pytest.fail(f'no image {IMAGE}: run docker/provision.sh (HSV_FLAVOUR={FLAVOUR})')
    return image_user_ids()


def host_dir(path, ids, mode=0o755):
    """A directory that belongs to the image's user (the host user who built the image)."""
    path.mkdir(parents=True, exist_ok=True)
    if os.getuid() == 0:
        os.chown(path, *ids)
    elif os.getuid() != ids[0]:
        pytest.fail(f'{IMAGE} runs as uid {ids[0]}, not yours: rebuild it (docker/provision.sh)')
    path.chmod(mode)
    return path


@contextlib.contextmanager
def compose_project(suffix, **variables):
    """A ComposeProject named after this run, taken down on the way out however it is left;
    the way out fails if anything of the project remains."""
    project = ComposeProject(f'hsvct{os.getpid()}{suffix}', variables)
    try:
        yield project
    finally:
        project.down()
        assert project.leftovers() == {}, f'{project.name} left {project.leftovers()}'


def probe_volumes(out_dir):
    return [f'{TESTS}:/probe:ro', f'{out_dir}:/out']


# -- what the probe saw --------------------------------------------------------------------


def reference_change(probe, name, value):
    """Stamp of the controller's first status that follows ``value`` for loop ``name`` (the
    controller reports each change stamped at the sample where it takes effect), or None."""
    for stamp, _, _, values in probe.statuses('hsv_controller'):
        reference = values.get(f'reference {name}')
        if reference is not None and float(reference) == value:
            return stamp
    return None


def state_at(probe, stamp):
    """The first state received at or after ``stamp``."""
    return next(values for t, values in probe.states() if t >= stamp)


def wait_until_sim_time(probe, stamp, timeout, what):
    probe.wait_for(lambda _: probe.states() and probe.states()[-1][0] >= stamp, timeout, what)


def send_step(project, probe, loop, step, name, wait_for=()):
    """``hsv step`` from the cli service, once the nodes ``wait_for`` (besides the
    controller) are matched; (setpoint sent, stamp where the controller took it)."""
    waits = [arg for node in wait_for for arg in ('--wait-for', node)]
    _, out, _ = project.run('cli', 'hsv', 'step', loop, f'{step:+g}', '--timeout', '60', *waits)
    sent = float(out.split('data=')[1].split()[0])
    probe.wait_for(
        lambda _: reference_change(probe, name, sent) is not None,
        60.0,
        f'the controller following the {loop} setpoint {sent}',
    )
    return sent, reference_change(probe, name, sent)


def step_and_track(project, probe, loop, step, name, tolerance, wait_for=(), timeout=240.0):
    """Step ``loop`` by ``step`` from the cli service; its state 30 simulated seconds later
    must be within ``tolerance`` of the setpoint. Returns (setpoint, error, step stamp)."""
    value, stamp = send_step(project, probe, loop, step, name, wait_for)
    wait_until_sim_time(probe, stamp + SETTLE, timeout, f'{loop} step + 30 s simulated')
    error = state_at(probe, stamp + SETTLE)[name] - value
    assert abs(error) < tolerance, f'{loop} 30 s after the step: {error:+.3f} off {value}'
    return value, error, stamp


def tune_live(project, out_dir):
    """/gm_tuner/tune from the cli service; (gains in its answer, the controller's gains)."""
    _, out, _ = project.run('cli', 'hsv', 'tune', '--live', '--json')
    tuned = json.loads(out)['gains']
    _, out, _ = project.run(
        'cli', 'python3', PROBE_SCRIPT, 'params', 'hsv_controller', *LAW.gain_names,
        volumes=probe_volumes(out_dir),
    )  # fmt: skip
    return tuned, json.loads(out)


def assert_finite_states(probe):
    for stamp, values in probe.states():
        assert all(math.isfinite(v) for v in values.values()), (stamp, values)


def graph_running(probe):
    return lambda _: probe.of(qualified(rc.TOPIC_STATE)) and probe.of(qualified(rc.TOPIC_ACTUATORS))


# -- the recorded lockstep run -------------------------------------------------------------


@pytest.fixture(scope='module')
def recorded_run(image_ids, tmp_path_factory):
    """Plant, controller, tuner and recorder up in lockstep; tune, steps, kill and restart
    of the controller, ``down``. What happened, for the tests below to judge."""
    root = tmp_path_factory.mktemp('recorded')
    bags = host_dir(root / 'bags', image_ids)
    out = host_dir(root / 'probe', image_ids)
    run = {'bags': bags, 'out': out}
    with compose_project(
        'rec', HSV_BAGS=bags, HSV_TIME_MODE='lockstep', HSV_MAX_RTF=LOCKSTEP_MAX_RTF
    ) as project:
        project.up('plant', 'controller', 'tuner', 'recorder')
        probe = Probe(project, out, 'live')
        probe.wait_for(graph_running(probe), 120.0, 'states and actuator commands')
        run['tuned'], run['controller_gains'] = tune_live(project, out)
        # The recorder, in its own container, may be discovered later than the controller:
        # the step waits for it, so that the bag holds the one message.
        run['altitude'] = step_and_track(
            project, probe, 'altitude', ALTITUDE_STEP, 'h', ALTITUDE_TOLERANCE, RECORDER
        )
        run['velocity'] = step_and_track(
            project, probe, 'velocity', VELOCITY_STEP, 'V', VELOCITY_TOLERANCE, RECORDER
        )

        # The controller dies (SIGKILL): the plant holds the trim command and says so.
        docker('kill', project.container('controller'))
        run['killed_at'] = probe.states()[-1][0]
        probe.wait_for(
            lambda _: any('holding the trim command' in s[2] for s in probe.statuses('hsv_plant')),
            60.0,
            'the plant reporting the lost controller',
        )
        held_until = probe.states()[-1][0]
        wait_until_sim_time(probe, held_until + 2 * NS, 60.0, '2 s of held trim')
        # ... and it comes back: the plant takes its commands again.
        project.compose('start', 'controller')
        actuators = len(probe.of(qualified(rc.TOPIC_ACTUATORS)))
        probe.wait_for(
            lambda _: (
                any('actuator commands resumed' in s[2] for s in probe.statuses('hsv_plant'))
                and len(probe.of(qualified(rc.TOPIC_ACTUATORS))) > actuators + 100
            ),
            120.0,
            'the restarted controller commanding',
        )
        resumed = probe.states()[-1][0]
        run['resumed_at'] = resumed
        wait_until_sim_time(probe, resumed + SETTLE, 180.0, '30 s after the restart')
        run['plant_status'] = project.state('plant')
        probe.stop()
        run['probe'] = probe

        # `down` with the recorder running: the log says how the bag was closed.
        logs = subprocess.Popen(
            ['docker', 'compose', '-p', project.name, '-f', str(COMPOSE_FILE), '--profile',
             'record', 'logs', '--follow', '--no-color', '--no-log-prefix', 'recorder'],
            env=project.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        project.down()
        run['recorder_log'] = logs.communicate(timeout=60)[0]
        run['leftovers'] = project.leftovers()
    return run


def the_bag(run):
    bags = [path for path in run['bags'].iterdir() if path.is_dir()]
    assert len(bags) == 1, bags
    return bags[0]


def test_tuned_gains_reach_the_controller(recorded_run):
    tuned, controller = recorded_run['tuned'], recorded_run['controller_gains']
    assert set(tuned) == set(LAW.gain_names)
    assert controller == tuned
    # the push changed something: the controller started with the paper's gains
    assert any(tuned[name] != PAPER_GAINS[name] for name in LAW.gain_names)


def test_lockstep_steps_are_tracked(recorded_run):
    trim = {'h': 33500.0, 'V': 4500.0}
    h_d, h_error, _ = recorded_run['altitude']
    V_d, V_error, _ = recorded_run['velocity']
    assert h_d == trim['h'] + ALTITUDE_STEP and V_d == trim['V'] + VELOCITY_STEP
    assert abs(h_error) < ALTITUDE_TOLERANCE and abs(V_error) < VELOCITY_TOLERANCE


def test_controller_killed_and_restarted(recorded_run):
    probe = recorded_run['probe']
    killed = recorded_run['killed_at']
    plant = probe.statuses('hsv_plant')
    lost = next(s for s in plant if 'holding the trim command' in s[2] and s[0] >= killed)
    resumed = next(s for s in plant if 'actuator commands resumed' in s[2] and s[0] > lost[0])
    assert lost[1] == rc.level_number(rc.WARN) and resumed[1] == rc.level_number(rc.OK)
    # nothing diverged: finite states, the plant never stopped, still running at the end
    assert_finite_states(probe)
    ERROR = rc.level_number(rc.ERROR)
    assert all(s[1] != ERROR for s in plant), [s for s in plant if s[1] == ERROR]
    assert recorded_run['plant_status'] == ('running', 0)
    # lockstep again after the restart: commands answer the states (the probe, starved of
    # CPU on a loaded machine, may miss a few of either; the bag is checked to hold all).
    # Counted from the probe's first command of the new controller: the probe discovers the
    # new participant on its own, up to a few seconds after the plant does.
    stamps = [t for t, _ in probe.states()]
    answered = {r['stamp'] for r in probe.of(qualified(rc.TOPIC_ACTUATORS))}
    first_heard = min(t for t in answered if t > resumed[0])
    after_restart = [t for t in stamps if t > first_heard]
    assert len(after_restart) > 1000
    unanswered = [t for t in after_restart if t not in answered]
    assert len(unanswered) < 0.05 * len(after_restart), (len(unanswered), unanswered[:5])
    # and the altitude held near its setpoint through it all (h_d + 50 m, V_d + 30 m/s)
    h_d = recorded_run['altitude'][0]
    assert all(abs(values['h'] - h_d) < 100.0 for t, values in probe.states() if t > killed)


def test_down_closes_the_bag_on_the_host(recorded_run, image_ids):
    assert recorded_run['leftovers'] == {}
    bag = the_bag(recorded_run)
    log = recorded_run['recorder_log']
    assert 'closed' in log and 'Traceback' not in log, log
    for path in (bag, *bag.iterdir()):
        assert (path.stat().st_uid, path.stat().st_gid) == image_ids, path
    result = subprocess.run(
        [str(VENV_BIN / 'hsv'), 'bag', 'info', '--json', str(bag)],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    info = json.loads(result.stdout)
    assert info['complete'] and info['has_metadata'] and not info['problems'], info
    assert all(f['clean'] for f in info['files']), info['files']


def held_trim_at(probe):
    """Times (ns) at which the plant reported holding the trim command for want of an
    answer ("no actuator command for 1.2 s at t = 112.49 s: holding the trim command")."""
    return [
        round(float(m.group(1)) * NS)
        for _, _, message, _ in probe.statuses('hsv_plant')
        if (m := re.search(r'at t = ([0-9.]+) s: holding the trim command', message))
    ]


def contiguous(stamps, period=CONTROL_PERIOD):
    """The gaps of more than one control period in sorted ``stamps``: [(before, after)]."""
    return [(a, b) for a, b in zip(stamps, stamps[1:], strict=False) if b - a > period]


def test_bag_holds_every_message_the_probe_received(recorded_run):
    """Read by rosbags (a second reader): the recorder lost nothing (its states, and its
    commands while the controller ran, follow each other one control period apart), and
    every state, command and setpoint that the probe received is in it, with its values. (The
    recorder subscribes once it has discovered the publishers, a fraction of a simulated
    second after the lockstep plant starts: the probe may have a few states before the bag's
    first.) The one exception is the controller's last command before the kill and its first
    after the restart: a publisher that dies, or has just started, may reach one subscriber
    and not yet the other."""
    probe = recorded_run['probe']
    boundaries = (recorded_run['killed_at'], recorded_run['resumed_at'])
    recorded = {}
    for topic, _, msg in read_independently(the_bag(recorded_run)):
        recorded.setdefault(topic, []).append(msg)
    for topic in (qualified(rc.TOPIC_STATE), qualified(rc.TOPIC_ACTUATORS)):
        in_bag = {
            (rc.stamp_nanoseconds(m.header.stamp), tuple(m.position)) for m in recorded[topic]
        }
        stamps = sorted({stamp for stamp, _ in in_bag})
        gaps = contiguous(stamps)
        if topic == qualified(rc.TOPIC_ACTUATORS):
            # The controller was away in between, or, starved of CPU, did not answer a state
            # within the plant's command_timeout: the plant then held the trim command for
            # that state and said so (WARN at its time); no other gap is allowed.
            held = held_trim_at(probe)
            gaps = [
                g for g in gaps
                if not (g[0] <= boundaries[1] and g[1] >= boundaries[0])
                and not any(g[0] < t < g[1] for t in held)
            ]  # fmt: skip
        assert not gaps, (topic, gaps[:5], boundaries, held_trim_at(probe))
        received = [(r['stamp'], r['position']) for r in probe.of(topic) if r['stamp'] >= stamps[0]]
        missing = [s for s, p in received if (s, tuple(p)) not in in_bag]
        if topic == qualified(rc.TOPIC_ACTUATORS):
            missing = [s for s in missing if all(abs(s - b) > 5 * NS for b in boundaries)]
        assert not missing, (topic, len(missing), missing[:3], missing[-3:])
        first, last = received[0][0], received[-1][0]
        window = [s for s in stamps if first <= s <= last]
        print(
            f'{topic}: bag {len(stamps)}, in the probe window {len(window)}, probe {len(received)}'
        )
    for topic in (qualified(LAW.loop(name).topic) for name in ('h', 'V')):
        in_bag = [m.data for m in recorded[topic]]
        assert all(r['data'] in in_bag for r in probe.of(topic)), topic
        assert len(in_bag) == 1, (topic, in_bag)  # the one step sent


def test_replay_profile_plays_the_bag(recorded_run, image_ids, tmp_path):
    """The replay service plays the recorded bag; a probe receives the recorded states with
    their stamps and values, and the bag's /clock to its end."""
    bag = the_bag(recorded_run)
    out = host_dir(tmp_path / 'probe', image_ids)
    with compose_project(
        'play',
        HSV_BAGS=recorded_run['bags'],
        HSV_BAG=bag.name,
        HSV_REPLAY_RATE=REPLAY_RATE,
        HSV_REPLAY_WAIT=1,
    ) as project:
        probe = Probe(project, out, 'replay', clock=True)
        project.up('replay')
        assert project.wait_exited('replay', 600.0) == 0, project.logs('replay')
        probe.stop()
    recorded = [
        (rc.stamp_nanoseconds(m.header.stamp), list(m.position))
        for topic, _, m in read_independently(bag)
        if topic == qualified(rc.TOPIC_STATE)
    ]
    received = [(r['stamp'], r['position']) for r in probe.of(qualified(rc.TOPIC_STATE))]
    # each as recorded, in order; all of them on a quiet machine, where the probe keeps up
    at = dict(recorded)
    assert all(at.get(stamp) == values for stamp, values in received), 'not as recorded'
    assert [stamp for stamp, _ in received] == sorted(stamp for stamp, _ in received)
    print(f'replay: the probe received {len(received)} of {len(recorded)} recorded states')
    assert len(received) >= 0.8 * len(recorded), (len(received), len(recorded))
    clock = [r['clock'] for r in probe.of(qualified(rc.TOPIC_CLOCK))]
    assert clock == sorted(clock) and clock[-1] >= recorded[-1][0]


# -- real time -------------------------------------------------------------------------------


def test_realtime_steps_are_tracked(image_ids, tmp_path):
    out = host_dir(tmp_path / 'probe', image_ids)
    with compose_project('rt', HSV_TIME_MODE='realtime', HSV_RTF=1) as project:
        project.up('plant', 'controller', 'tuner')
        probe = Probe(project, out, 'realtime')
        probe.wait_for(graph_running(probe), 120.0, 'states and actuator commands')
        tuned, controller = tune_live(project, out)
        assert controller == tuned
        h_d, h_step = send_step(project, probe, 'altitude', ALTITUDE_STEP, 'h')
        V_d, V_step = send_step(project, probe, 'velocity', VELOCITY_STEP, 'V')
        wait_until_sim_time(probe, max(h_step, V_step) + SETTLE, 120.0, '30 s after the steps')
        probe.stop()
    assert abs(state_at(probe, h_step + SETTLE)['h'] - h_d) < ALTITUDE_TOLERANCE
    assert abs(state_at(probe, V_step + SETTLE)['V'] - V_d) < VELOCITY_TOLERANCE
    assert_finite_states(probe)
    # real time, not lockstep: simulated time kept to the wall clock's pace (1x; the bounds
    # only tell the modes apart on a loaded machine: lockstep unheld goes many times faster)
    first, last = probe.of(qualified(rc.TOPIC_STATE))[0], probe.of(qualified(rc.TOPIC_STATE))[-1]
    pace = (last['stamp'] - first['stamp']) / (last['wall'] - first['wall'])
    assert 0.3 < pace < 3.0, pace


# -- bad input -------------------------------------------------------------------------------


def one_error_line(log, prefix):
    """The log's one line that reports the error; there is no other, and no traceback."""
    lines = [line for line in log.splitlines() if 'error' in line.lower()]
    assert len(lines) == 1 and lines[0].startswith(f'{prefix}: error: '), log
    assert 'Traceback' not in log, log
    return lines[0]


def test_bad_input_stops_only_its_container(image_ids, tmp_path):
    """An unwritable bags directory, a missing bag to replay, a bad parameter file: one line
    each, a non-zero exit, and the plant and the controller run on undisturbed."""
    bags = host_dir(tmp_path / 'bags', image_ids, mode=0o555)
    out = host_dir(tmp_path / 'probe', image_ids)
    bad_file = tmp_path / 'plant.yaml'
    bad_file.write_text('hsv_plant:\n  ros__parameters:\n    velocity: [4500\n')
    bad_file.chmod(0o644)
    with compose_project(
        'bad', HSV_BAGS=bags, HSV_BAG='no_such_bag', HSV_TIME_MODE='realtime', HSV_RTF=1
    ) as project:
        project.up('plant', 'controller')
        probe = Probe(project, out, 'bad')
        probe.wait_for(graph_running(probe), 120.0, 'states and actuator commands')

        project.up('recorder')
        assert project.wait_exited('recorder', 120.0) != 0
        unwritable = one_error_line(project.logs('recorder'), 'hsv_recorder')
        assert 'bags' in unwritable, unwritable

        project.up('replay')
        assert project.wait_exited('replay', 120.0) != 0
        missing = one_error_line(project.logs('replay'), 'hsv_replay')
        assert 'no_such_bag' in missing, missing

        code, stdout, stderr = project.run(
            'plant', volumes=[f'{bad_file}:/ws/config/plant.yaml:ro'], check=False
        )
        assert code == 2
        bad = one_error_line(stdout + stderr, 'hsv_plant')
        assert '/ws/config/plant.yaml' in bad and 'line' in bad, bad

        # the others ran on: states kept coming, commands answered them, nothing failed
        before = probe.states()[-1][0]
        wait_until_sim_time(probe, before + 3 * NS, 60.0, '3 s more of the running plant')
        assert project.state('plant') == ('running', 0)
        assert project.state('controller') == ('running', 0)
        probe.stop()
    for node in ('hsv_plant', 'hsv_controller'):
        levels = {level for _, level, _, _ in probe.statuses(node)}
        assert levels and rc.level_number(rc.ERROR) not in levels, (node, levels)
    print(f'{unwritable}\n{missing}\n{bad}', file=sys.stderr)


def test_teardown_leaves_nothing_when_a_step_fails(image_ids):
    name = None
    with pytest.raises(RuntimeError, match='a failing step'):
        with compose_project('fail') as project:
            name = project.name
            project.up('plant')
            raise RuntimeError('a failing step')
    assert ComposeProject(name, {}).leftovers() == {}
