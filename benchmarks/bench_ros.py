"""Benchmark of the ROS graph; run on demand (`make bench`).

    .venv/bin/python benchmarks/bench_ros.py [--repeats 3] [--no-jitter] [--json]
    .venv/bin/python benchmarks/bench_ros.py --baseline DIR [--repeats 3]
    .venv/bin/python benchmarks/bench_ros.py --second-reader [--recorder-apart] [--repeats 3]

Each of ``--repeats`` rounds measures, in turn, each in a fresh process:

1. the bare DDS round trip of a JointState between two rclpy processes (benchmarks/dds_echo.py,
   through the plant's and the controller's poller and QoS): the floor of a lockstep step,
   measured again right before each of the two lockstep runs (each ratio is to its own);
2. one lockstep run of the 100 s altitude-velocity scenario, hsv_plant + hsv_controller in
   their own processes over DDS, the launcher watching /diagnostics only (``hsv up`` without
   a scenario's metrics): the step is the run's wall time over its 10 000 steps;
3. the same run recorded (``hsv up --record``: the hsv_recorder node, in the plant's process,
   writes a bag), as fast as it goes (``--record-max-rtf`` caps it, default 0: none), and the
   bag read back with the project's reader: /clock, /hsv/state and /hsv/actuators recorded
   against what the run published (the plant's counters, from its last /diagnostics in the
   bag), and the recorder's lost-message count;
4. the offline simulation of the same scenario (no ROS), its real-time factor, and the CPU
   that recording one stream message at the source costs, alone in a process (what the
   recorder in the plant's process adds to the plant for each message: log time, MCAP,
   compression);
5. with ``--second-reader``, between 2 and 3 (after a round trip of its own): the lockstep run
   beside benchmarks/bare_reader.py, a second DDS reader of the three streams that takes
   their messages as the recorder does and records nothing: what a second reader costs, apart
   from the recording;
6. with ``--recorder-apart``, after 3 (after a round trip of its own): the run recorded by
   hsv_recorder in a process of its own (as the launch file and the containers run it), its
   bag counted the same way.

Per round it prints the round trip, the step without and with the recorder, their ratios to
the round trip (at most 1.6), what recording costs (the recorded step over the bare step, less
one: at most 25 %; and the same with each step over the round trip measured before its run),
the CPU seconds of each node process over the run
(from the start of the run to the moment the launcher stops the nodes; /proc of the node
processes) and the recorder's CPU per recorded message (its own process's, or what the
plant's process took more than in the bare run); then the medians. The real-time jitter at RTF 1
follows (``--no-jitter`` skips it): median and p99 of the wall-clock interval between
consecutive /hsv/state messages, minus the 10 ms period.

With ``--baseline DIR`` (another checkout, see benchmarks/checkouts.py) every measurement of a
round runs in this checkout and in DIR in turn, each in a fresh process with that checkout's
packages first on PYTHONPATH; the node processes (console scripts of the venv) inherit it, and
each run prints where its nodes' code came from (the module files the nodes' own interpreters
imported, from their verbose import logs). The speed of a shared 2-core VM drifts by tens of
percent from minute to minute: only figures taken side by side compare.
"""

import argparse
import json
import os
import pathlib
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
from checkouts import HERE as CHECKOUT  # noqa: E402
from checkouts import run_in  # noqa: E402

SCENARIO = 'altitude-velocity'
REPEATS = 3
TARGET_RATIO = 1.6  # issue 15: a lockstep step at most 1.6 bare round trips
TARGET_RECORDING_COST = 0.25  # a recorded step at most 25 % longer than a bare one
STREAMS = ('/clock', '/hsv/state', '/hsv/actuators')
NODE_MODULES = {
    'hsv_plant': 'plant_node.py',
    'hsv_controller': 'controller_node.py',
    'hsv_recorder': 'recorder_node.py',
    'hsv_recording_plant': 'recording_plant.py',
}


# ----------------------------------------------------------------- measurements (one process)
def dds_round_trip(count=5000):
    """Wall time (s) of one /hsv/state-like JointState sent to another rclpy process and back,
    through the same poller and QoS as the lockstep loop: the floor of one lockstep step,
    which takes three messages (state, /clock, actuators) and the numerics."""
    import rclpy
    from dds_echo import PING, PONG, endpoints
    from hsv_sim.ros import runtime as rc
    from rclpy.node import Node

    echo = subprocess.Popen([sys.executable, str(HERE.with_name('dds_echo.py'))])
    rclpy.init()
    node = Node('bench_ping')
    try:
        ping, pong, poller = endpoints(node, PING, PONG)
        deadline = time.monotonic() + 30.0
        while ping.get_subscription_count() < 1 or pong.subscription.get_publisher_count() < 1:
            assert time.monotonic() < deadline, 'the echo process did not connect'
            time.sleep(0.05)
        time.sleep(0.5)
        msg = rc.state_message(0.0, [0.0] * 7, [0.0] * 7)
        started = time.perf_counter()
        for _ in range(count):
            ping.publish(msg)
            assert poller.take(5.0) is not None, 'no echo'
        return {'round_trip': (time.perf_counter() - started) / count}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        echo.wait(timeout=30.0)


def _cpu_seconds(pid):
    """User + system CPU seconds of process ``pid`` so far (None once it is gone)."""
    try:
        fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def _node_cpu():
    """{node name: CPU seconds} of this process's node children (console scripts)."""
    cpu = {}
    for entry in pathlib.Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            if int(stat.rsplit(')', 1)[1].split()[1]) != os.getpid():
                continue
            argv = (entry / 'cmdline').read_bytes().split(b'\0')
        except (OSError, ValueError, IndexError):
            continue
        name = pathlib.Path(argv[1].decode()).name if len(argv) > 1 else ''
        seconds = _cpu_seconds(entry.name)
        if name in NODE_MODULES and seconds is not None:
            cpu[name] = seconds
    return cpu


class _RunMarks:
    """The nodes' CPU at the start of the run (the plant unpaused) and when the launcher
    stops them, taken by wrapping hsv_bringup.ros.session's two calls of those moments."""

    def __init__(self, session):
        self.start, self.end = {}, {}
        call, stop = session._call, session.stop_processes

        def marked_call(client, request, timeout, what):
            if what == 'starting':
                self.start = _node_cpu()
            return call(client, request, timeout, what)

        def marked_stop(processes, *args, **kwargs):
            self.end = _node_cpu()
            return stop(processes, *args, **kwargs)

        session._call, session.stop_processes = marked_call, marked_stop

    def used(self):
        return {name: self.end[name] - self.start[name] for name in self.end if name in self.start}


def _node_code(log_dir):
    """{node: the file its interpreter imported the node's module from} (verbose import log)."""
    found = {}
    for name, module in NODE_MODULES.items():
        path = pathlib.Path(log_dir) / f'{name}.log'
        if path.exists():
            match = re.search(rf'(/\S+/{re.escape(module)})\b', path.read_text(errors='replace'))
            found[name] = match.group(1) if match else 'unknown'
    return found


def _expected_counts(reader):
    """What the run published on STREAMS, from the plant's last /diagnostics in the bag: its
    /clock counter less the tick of its start-up (published before any reader existed); the
    controller answers every state with one command."""
    from hsv_bag.ros.messages import decode

    published = {}
    for message in reader.messages(['/diagnostics']):
        for status in decode(message.type, message.data).status:
            for value in status.values:
                if value.key.startswith('published '):
                    topic = value.key.split(' ', 1)[1]
                    published[topic] = max(published.get(topic, 0), int(value.value))
    if '/clock' not in published or '/hsv/state' not in published:
        return None
    state = published['/hsv/state']
    return {'/clock': published['/clock'] - 1, '/hsv/state': state, '/hsv/actuators': state}


def _bag_counts(bag):
    from hsv_bag.reader import BagReader

    reader = BagReader(bag)
    info = reader.info()
    custom = (reader.metadata or {}).get('custom_data') or {}
    return {
        'recorded': {t: info.topics.get(t, {}).get('count', 0) for t in STREAMS},
        'expected': _expected_counts(reader),
        'messages': info.message_count,
        'recorder_lost': custom.get('lost_messages'),
        'recorder_lost_by_topic': {
            key.split(' ', 1)[1]: int(value)
            for key, value in custom.items()
            if key.startswith('lost_messages ')
        },
        'problems': info.problems,
    }


def lockstep(record, max_rtf, apart=False):
    """One lockstep run of SCENARIO (recorded into a temporary bag if ``record``; by
    hsv_recorder in its own process if ``apart``)."""
    from hsv_bringup.ros import session
    from hsv_bringup.ros.session import RunConfig, run_graph
    from hsv_controller.scenarios import scenario
    from hsv_sim.ros.plant_node import PlantConfig

    plan = scenario(SCENARIO)
    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_ros_'))
    os.environ['PYTHONVERBOSE'] = '1'  # the nodes log the files of their imports
    marks = _RunMarks(session)
    try:
        config = RunConfig(
            scenario=plan.name,
            quiet=True,
            collect=False,
            log_dir=str(work / 'logs'),
            record=str(work / 'bag') if record else '',
            recorder_apart=apart,
            max_real_time_factor=max_rtf if record else None,
        )
        outcome = run_graph(config)
        assert outcome.completed, outcome.reason
        steps = round(plan.duration / PlantConfig().control_period)
        result = {
            'run_seconds': outcome.run_seconds,
            'step': outcome.run_seconds / steps,
            'cpu': marks.used(),
            'code': _node_code(work / 'logs'),
        }
        if record:
            result['bag'] = _bag_counts(work / 'bag')
        return result
    finally:
        shutil.rmtree(work, ignore_errors=True)


def lockstep_beside_a_bare_reader(max_rtf):
    """The lockstep run of SCENARIO with benchmarks/bare_reader.py subscribed to its streams
    (a second DDS reader that records nothing); what that reader took, per topic."""
    reader = subprocess.Popen(
        [sys.executable, str(HERE.with_name('bare_reader.py'))], stdout=subprocess.PIPE, text=True
    )
    try:
        time.sleep(2.0)  # its subscriptions exist before the nodes start: matched as they come
        result = lockstep(False, max_rtf)
    finally:
        reader.send_signal(signal.SIGINT)
        out, _ = reader.communicate(timeout=30.0)
    result['taken'] = json.loads(out.strip().splitlines()[-1])
    return result


def source_recording(steps=10000):
    """CPU seconds per message of what the recorder in the plant's process does for each
    stream message the plant hands it (hsv_sim.ros.recorder_node.Recorder.take_from_source, then
    record_pending: log time, MCAP, compression), alone in this process: 10 000 steps of
    /hsv/state, /clock and /hsv/actuators in the plant's byte layouts, into a temporary bag."""
    import rclpy
    from hsv_sim.ros import recorder_node
    from hsv_sim.ros import runtime as rc

    work = pathlib.Path(tempfile.mkdtemp(prefix='bench_ros_'))
    rclpy.init(args=['bench', '--ros-args', '-p', f'output:={work / "bag"}'])
    try:
        topics = ('/hsv/state', '/clock', '/hsv/actuators')
        recorder = recorder_node.Recorder(sources=dict.fromkeys(topics, lambda: 1))
        x = [4500.0, 0.03, 0.0, 33500.0, 0.03, 0.2, 0.0]
        messages = []
        for k in range(steps):
            stamp = k * 10_000_000
            messages += [
                ('/hsv/state', rc.state_bytes(stamp, x, x)),
                ('/clock', rc.clock_bytes(stamp)),
                ('/hsv/actuators', rc.actuator_bytes(stamp, [0.1, 0.2])),
            ]
        started = time.process_time()
        for topic, data in messages:
            recorder.take_from_source(topic, data)
            recorder.record_pending()
        cpu = time.process_time() - started
        recorder.close()
        assert recorder.writer.message_count == len(messages)
        recorder.destroy_node()
        return {'source_recording': cpu / len(messages)}
    finally:
        rclpy.try_shutdown()
        shutil.rmtree(work, ignore_errors=True)


def offline():
    from hsv_controller.gains import PAPER_GAINS
    from hsv_controller.scenarios import scenario
    from hsv_controller.simulation import simulate

    plan = scenario(SCENARIO)
    started = time.perf_counter()
    simulate(plan, PAPER_GAINS)
    return {'offline_rtf': plan.duration / (time.perf_counter() - started)}


def realtime_jitter(seconds=10.0):
    from hsv_bringup.ros.launcher import (
        NodeProcess,
        RosSession,
        executable,
        ros_arguments,
        stop_processes,
    )
    from hsv_sim.ros import runtime as rc
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    log_dir = tempfile.mkdtemp(prefix='bench_ros_')
    nodes = [
        NodeProcess(
            name,
            [executable(name), *ros_arguments(parameters)],
            pathlib.Path(log_dir) / f'{name}.log',
        )
        for name, parameters in (
            ('hsv_plant', {'time_mode': 'realtime', 'real_time_factor': 1.0, 'start_paused': True}),
            ('hsv_controller', {'use_sim_time': True}),
        )
    ]
    arrivals = []
    session = RosSession()
    try:
        session.node.create_subscription(
            JointState,
            rc.TOPIC_STATE,
            lambda _msg: arrivals.append(time.monotonic()),
            rc.STREAM_QOS,
        )
        for node in nodes:
            node.start(dict(os.environ))
        client = session.node.pause_client
        assert client.wait_for_service(timeout_sec=30.0)
        time.sleep(2.0)
        future = client.call_async(SetBool.Request(data=False))
        while not future.done():
            time.sleep(0.01)
        time.sleep(seconds)
    finally:
        session.close()
        stop_processes(nodes)
        shutil.rmtree(log_dir, ignore_errors=True)
    intervals = np.diff(np.array(arrivals[10:])) - 0.01
    return {
        'median': float(np.median(intervals)),
        'p99': float(np.percentile(np.abs(intervals), 99)),
        'count': len(arrivals),
    }


MEASUREMENTS = {
    'round-trip': lambda args: dds_round_trip(),
    'lockstep': lambda args: lockstep(False, args.record_max_rtf),
    'record': lambda args: lockstep(True, args.record_max_rtf),
    'record-apart': lambda args: lockstep(True, args.record_max_rtf, apart=True),
    'second-reader': lambda args: lockstep_beside_a_bare_reader(args.record_max_rtf),
    'offline': lambda args: offline(),
    'source-recording': lambda args: source_recording(),
    'jitter': lambda args: realtime_jitter(),
}


# ----------------------------------------------------------------- rounds and report
def measure_in(root, kind, args):
    """One measurement in a fresh process with the packages of checkout ``root``."""
    command = [str(HERE), '--measure', kind, '--record-max-rtf', str(args.record_max_rtf)]
    return run_in(root, command)


def one_round(root, args):
    """Each lockstep run right after a round trip of its own, its ratio to that one (the VM's
    speed drifts within a minute)."""
    figures = {}
    runs = ('lockstep', 'second-reader', 'record') if args.second_reader else ('lockstep', 'record')
    if args.recorder_apart:
        runs += ('record-apart',)
    for run in runs:
        figures[f'{run}_round_trip'] = measure_in(root, 'round-trip', args)['round_trip']
        figures[run] = measure_in(root, run, args)
    figures.update(measure_in(root, 'offline', args))
    figures.update(measure_in(root, 'source-recording', args))
    figures['ratio'] = figures['lockstep']['step'] / figures['lockstep_round_trip']
    figures['ratio_record'] = figures['record']['step'] / figures['record_round_trip']
    if args.recorder_apart:
        figures['ratio_record_apart'] = (
            figures['record-apart']['step'] / figures['record-apart_round_trip']
        )
        figures['recording_cost_apart'] = figures['ratio_record_apart'] / figures['ratio'] - 1.0
        figures['step_cost_apart'] = (
            figures['record-apart']['step'] / figures['lockstep']['step'] - 1.0
        )
    if args.second_reader:
        figures['ratio_second_reader'] = (
            figures['second-reader']['step'] / figures['second-reader_round_trip']
        )
    figures['recording_cost'] = figures['ratio_record'] / figures['ratio'] - 1.0
    # Step against step: the round trips measured before each run move by up to a third from
    # one minute to the next on a quiet machine, and a ratio over them carries that noise.
    figures['step_cost'] = figures['record']['step'] / figures['lockstep']['step'] - 1.0
    cpu = _recorder_cpu(figures['lockstep']['cpu'], figures['record']['cpu'])
    messages = figures['record']['bag']['messages']
    figures['recorder_cpu_per_message'] = cpu / messages if cpu is not None and messages else None
    return figures


def _recorder_cpu(bare, recorded):
    """The recorder's CPU seconds over the recorded run: its own process's, or what the plant's
    process (hsv_recording_plant) took more than the plant in the bare run; None if unknown."""
    if 'hsv_recorder' in recorded:
        return recorded['hsv_recorder']
    if 'hsv_recording_plant' in recorded and 'hsv_plant' in bare:
        return recorded['hsv_recording_plant'] - bare['hsv_plant']
    return None


def _us(seconds):
    return f'{seconds * 1e6:.0f}'


def _cpu_text(cpu):
    return ', '.join(f'{name[4:]} {seconds:.2f}' for name, seconds in sorted(cpu.items()))


def _bag_text(bag):
    expected = bag['expected'] or {}
    parts = [f'{topic} {bag["recorded"][topic]}/{expected.get(topic, "?")}' for topic in STREAMS]
    lost = sum(max(expected[t] - bag['recorded'][t], 0) for t in STREAMS) if expected else '?'
    by_topic = ', '.join(f'{t} {n}' for t, n in bag.get('recorder_lost_by_topic', {}).items())
    return (
        f'bag: {", ".join(parts)} recorded/published, {lost} missing '
        f'(recorder says {bag["recorder_lost"]} lost{": " + by_topic if by_topic else ""})'
        + (f'; problems: {bag["problems"]}' if bag['problems'] else '')
    )


def print_round(label, figures):
    lockstep_run, recorded = figures['lockstep'], figures['record']
    per_message = figures['recorder_cpu_per_message']
    print(
        f'  {label}: round trip {_us(figures["lockstep_round_trip"])} us, step '
        f'{_us(lockstep_run["step"])} us (ratio {figures["ratio"]:.2f}); round trip '
        f'{_us(figures["record_round_trip"])} us, step with recorder '
        f'{_us(recorded["step"])} us (ratio {figures["ratio_record"]:.2f}); recording costs '
        f'{figures["step_cost"]:+.0%} of a step ({figures["recording_cost"]:+.0%} over the round '
        f'trips); offline RTF {figures["offline_rtf"]:.0f}',
        flush=True,
    )
    print(
        f'    CPU s over the run: {_cpu_text(lockstep_run["cpu"])}; recorded: '
        f'{_cpu_text(recorded["cpu"])}; recorder per message '
        + (f'{per_message * 1e6:.1f} us' if per_message is not None else '?'),
        flush=True,
    )
    print(f'    {_bag_text(recorded["bag"])}', flush=True)
    print(
        f'    recording a stream message at the source, alone: '
        f'{figures["source_recording"] * 1e6:.1f} us CPU ({figures["source_recording"] * 3e6:.0f} '
        f'us a step, {figures["source_recording"] * 3 / figures["lockstep"]["step"]:.0%} of the '
        'bare step)',
        flush=True,
    )
    if 'second-reader' in figures:
        beside = figures['second-reader']
        print(
            f'    beside a bare second reader: round trip '
            f'{_us(figures["second-reader_round_trip"])} us, step {_us(beside["step"])} us '
            f'(ratio {figures["ratio_second_reader"]:.2f}); it took '
            + ', '.join(f'{topic} {count}' for topic, count in beside['taken'].items()),
            flush=True,
        )
    if 'record-apart' in figures:
        apart = figures['record-apart']
        print(
            f'    recorder in its own process: round trip '
            f'{_us(figures["record-apart_round_trip"])} us, step {_us(apart["step"])} us '
            f'(ratio {figures["ratio_record_apart"]:.2f}); recording costs '
            f'{figures["step_cost_apart"]:+.0%} of a step ({figures["recording_cost_apart"]:+.0%} '
            f'over the round trips); CPU s {_cpu_text(apart["cpu"])}',
            flush=True,
        )
        print(f'      {_bag_text(apart["bag"])}', flush=True)
    code = {**lockstep_run['code'], **recorded['code']}
    folders = sorted({str(pathlib.Path(p).parents[1]) for p in code.values() if p != 'unknown'})
    unknown = sorted(name for name, p in code.items() if p == 'unknown')
    print(
        f'    nodes ran the code of {", ".join(folders) or "?"}'
        + (f' (not found for {", ".join(unknown)})' if unknown else ''),
        flush=True,
    )


SUMMARY = (
    ('round trip, us', lambda f: f['lockstep_round_trip'] * 1e6),
    ('round trip before the recorded run, us', lambda f: f['record_round_trip'] * 1e6),
    ('step, us', lambda f: f['lockstep']['step'] * 1e6),
    ('step with recorder, us', lambda f: f['record']['step'] * 1e6),
    ('step / round trip', lambda f: f['ratio']),
    ('step with recorder / round trip', lambda f: f['ratio_record']),
    ('recording cost, % of a bare step (step against step)', lambda f: f['step_cost'] * 100),
    ('recording cost over the round trips, %', lambda f: f['recording_cost'] * 100),
    (
        'recorder in its own process: recording cost, % (step against step)',
        lambda f: f['step_cost_apart'] * 100 if 'step_cost_apart' in f else None,
    ),
    (
        'recorder in its own process: recording cost over the round trips, %',
        lambda f: f['recording_cost_apart'] * 100 if 'recording_cost_apart' in f else None,
    ),
    ('step beside a bare second reader / round trip', lambda f: f.get('ratio_second_reader')),
    ('recorder CPU per message, us', lambda f: (f['recorder_cpu_per_message'] or np.nan) * 1e6),
    (
        'recording a stream message at the source, alone, CPU us',
        lambda f: f['source_recording'] * 1e6,
    ),
    ('offline real-time factor', lambda f: f['offline_rtf']),
)


def print_medians(label, rounds):
    print(f'medians of {len(rounds)} rounds{label}:', flush=True)
    for name, value in SUMMARY:
        values = [value(f) for f in rounds]
        if None in values:
            continue  # not measured (--second-reader)
        print(
            f'  {name}: {statistics.median(values):.2f} '
            f'(range {min(values):.2f} - {max(values):.2f})',
            flush=True,
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=REPEATS, help='rounds of measurements')
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument(
        '--record-max-rtf',
        type=float,
        default=0.0,
        help='lockstep pace cap of the recorded run, x real time (0: none; hsv up --record: 15)',
    )
    parser.add_argument('--no-jitter', action='store_true', help='skip the real-time jitter')
    parser.add_argument(
        '--second-reader',
        action='store_true',
        help='also a lockstep run beside a second DDS reader that records nothing',
    )
    parser.add_argument(
        '--recorder-apart',
        action='store_true',
        help='also the run recorded by hsv_recorder in a process of its own',
    )
    parser.add_argument('--json', action='store_true', help='print the figures as JSON too')
    parser.add_argument('--measure', choices=sorted(MEASUREMENTS), help=argparse.SUPPRESS)
    args = parser.parse_args()
    os.environ.setdefault('ROS_DOMAIN_ID', '97')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    if args.measure:
        print(json.dumps(MEASUREMENTS[args.measure](args)), flush=True)
        return
    checkouts = [('this', CHECKOUT)]
    if args.baseline:
        checkouts.append(('baseline', args.baseline.resolve()))
    print(
        f'cores: {os.cpu_count()}; python {sys.version.split()[0]}; scenario {SCENARIO}; '
        f'recorded run capped at {args.record_max_rtf:g} x real time (0: none); '
        f'target step / round trip <= {TARGET_RATIO}, recording cost <= '
        f'{TARGET_RECORDING_COST:.0%}',
        flush=True,
    )
    rounds = {label: [] for label, _ in checkouts}
    for index in range(max(1, args.repeats)):
        print(f'round {index + 1}:', flush=True)
        for label, root in checkouts:
            rounds[label].append(one_round(root, args))
            print_round(label if args.baseline else 'this checkout', rounds[label][-1])
    for label, _ in checkouts:
        print_medians(f' ({label})' if args.baseline else '', rounds[label])
    if args.baseline:
        for name, value in SUMMARY:
            pairs = list(zip(rounds['this'], rounds['baseline'], strict=True))
            if any(value(t) is None or value(b) is None for t, b in pairs):
                continue
            ratios = [value(b) / value(t) for t, b in pairs]
            print(
                f'  baseline / this, {name}: ' + ', '.join(f'{r:.2f}' for r in ratios),
                flush=True,
            )
    jitter = None
    if not args.no_jitter:
        jitter = measure_in(CHECKOUT, 'jitter', args)
        print(
            f'real-time mode, RTF 1, {jitter["count"]} states: period jitter median '
            f'{jitter["median"] * 1e3:+.3f} ms, p99 |jitter| {jitter["p99"] * 1e3:.3f} ms',
            flush=True,
        )
    if args.json:
        print(json.dumps({'rounds': rounds, 'jitter': jitter}, indent=1))


if __name__ == '__main__':
    main()
