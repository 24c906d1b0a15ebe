"""Benchmark of what a process of the project costs to start; run on demand (`make bench`).

    .venv/bin/python benchmarks/bench_startup.py [--repeats 3] [--only imports|nodes|cli|up]
    .venv/bin/python benchmarks/bench_startup.py --baseline DIR [--repeats 3]

Every graph a test, a benchmark or a user starts costs three to five node processes, and many
tests run ``hsv ...`` commands in a subprocess: their start-up, mostly imports, is most of the
CPU the ROS part of the suite uses. Each of ``--repeats`` rounds measures, each in a fresh
process, the CPU (user + sys, from the kernel's accounting of the process) and the wall time:

1. ``imports``: ``python -c "import MODULE"`` for each node's module, and ``python -c pass``
   (the interpreter and the site hooks: the floor), both with the ROS wheels' bootstrap
   already done, as in every process the suite starts; and ``python -c pass`` without it,
   which re-executes the interpreter once (what the first process of a shell costs more);
   ``libraries``: the same for numpy, rclpy and the libraries a node must not import at
   start (scipy.optimize, numba, matplotlib, ...), each alone;
2. ``nodes``: each node's console script, from its start to ready, ready being the moment it
   answers its ``get_parameters`` service (constructed, its executor spinning): the CPU the
   process has used by then, from /proc;
3. ``cli``: the ``hsv`` commands the tests run most, parsing only (``hsv --help``, ``hsv CMD
   --help``: the command's imports and parser), to their exit;
4. ``up``: ``hsv up --realtime`` from its start to the first /hsv/state the plant publishes (the
   CPU of the launcher and the node processes it started, summed over the process tree), then
   ``hsv step altitude +50`` into that run, to its exit.

With ``--baseline DIR`` (another checkout, see benchmarks/checkouts.py) every round runs in
this checkout and in DIR in turn, each in a fresh process with that checkout's packages first on
PYTHONPATH (the node processes inherit it); the medians of each and their ratios follow. The
speed of a shared 2-core VM drifts by tens of percent from minute to minute: only figures
taken side by side compare, and the CPU figures move less than the wall times.
"""

import argparse
import json
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve()
sys.path.insert(0, str(HERE.parent))
from checkouts import compare, run_in  # noqa: E402

VENV_BIN = pathlib.Path(sys.executable).parent
TICK = os.sysconf('SC_CLK_TCK')
READY_TIMEOUT = 120.0  # s; a loaded machine takes long, the figure is what it took
MODULES = {
    'plant': 'hsv_sim.ros.plant_node',
    'controller': 'hsv_controller.ros.controller_node',
    'tuner': 'gm_tuner.ros.tuner_node',
    'recorder': 'hsv_sim.ros.recorder_node',
    'replay': 'hsv_sim.ros.replay_node',
    'recording_plant': 'hsv_sim.ros.recording_plant',
    'foxglove': 'hsv_bringup.ros.foxglove_bridge',
    'cli': 'hsv_bringup.cli',
}
# What a library alone costs a process to import (the floor of a node, and what it keeps out).
LIBRARIES = (
    'numpy',
    'rclpy.node',
    'rosidl_generator_py',
    'scipy.optimize',
    'scipy.linalg',
    'scipy.integrate',
    'numba',
    'matplotlib.pyplot',
    'hsv_bag.writer',
)
# (key, console script, node name, extra ROS arguments); output:= is filled in per run.
NODES = (
    ('plant', 'hsv_plant', 'hsv_plant', ()),
    ('controller', 'hsv_controller', 'hsv_controller', ()),
    ('tuner', 'gm_tuner', 'gm_tuner', ()),
    ('recorder', 'hsv_recorder', 'hsv_recorder', ('-p', 'output:={bag}')),
)
# The subcommands the tests run most (tests/cli.py's run_hsv calls), most used first.
COMMANDS = ('bag', 'step', 'simulate', 'tune', 'up', 'maneuver', 'plot', 'trim')
BOOTSTRAP_GUARD = '_ROS_WHEELS_BOOTSTRAP_COMPLETE'


def process_cpu(pid):
    """CPU seconds (user + sys) of process ``pid`` and of its children it has waited for."""
    fields = pathlib.Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    # After the command's name: state is field 3; utime, stime, cutime, cstime 14-17.
    return sum(int(v) for v in fields[11:15]) / TICK


def tree_cpu(root):
    """CPU seconds of process ``root`` and of every live descendant (plus reaped children)."""
    children = {}
    for stat in pathlib.Path('/proc').glob('[0-9]*/stat'):
        try:
            fields = stat.read_text().rsplit(')', 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    total, pending = 0.0, [root]
    while pending:
        pid = pending.pop()
        try:
            total += process_cpu(pid)
        except OSError:
            continue
        pending.extend(children.get(pid, ()))
    return total


def timed_run(command, env, timeout=600):
    """Run ``command`` to its exit: (CPU seconds of it and its children, wall seconds)."""
    with tempfile.TemporaryFile('w+') as errors:
        start = time.perf_counter()
        process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=errors)
        _, status, usage = os.wait4(process.pid, 0)
        wall = time.perf_counter() - start
        process.returncode = os.waitstatus_to_exitcode(status)
        if process.returncode:
            errors.seek(0)
            message = errors.read()[-2000:]
            raise RuntimeError(f'{" ".join(command)} failed ({process.returncode}):\n{message}')
    return usage.ru_utime + usage.ru_stime, wall


def stop(process):
    """SIGINT, as Ctrl-C and the launcher stop a node; SIGKILL if it lingers."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def measure_imports(env):
    figures = {}
    for key, module in MODULES.items():
        cpu, wall = timed_run([sys.executable, '-c', f'import {module}'], env)
        figures[f'import_{key}_cpu'], figures[f'import_{key}_wall'] = cpu, wall
    figures['python_cpu'], figures['python_wall'] = timed_run([sys.executable, '-c', 'pass'], env)
    unguarded = {k: v for k, v in env.items() if k != BOOTSTRAP_GUARD}
    cpu, wall = timed_run([sys.executable, '-c', 'pass'], unguarded)
    figures['python_bootstrap_cpu'], figures['python_bootstrap_wall'] = cpu, wall
    return figures


def measure_libraries(env):
    figures = {}
    for library in LIBRARIES:
        figures[f'library_{library}_cpu'], _ = timed_run(
            [sys.executable, '-c', f'import {library}'], env
        )
    return figures


def measure_nodes(env, scratch):
    import rclpy
    from rcl_interfaces.srv import GetParameters

    figures = {}
    rclpy.init()
    probe = rclpy.create_node('bench_startup_probe')
    try:
        for key, script, name, extra in NODES:
            arguments = [a.format(bag=scratch / f'{key}_bag') for a in extra]
            command = [str(VENV_BIN / script), '--ros-args', *arguments]
            client = probe.create_client(GetParameters, f'/{name}/get_parameters')
            start = time.perf_counter()
            process = subprocess.Popen(
                command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
            )
            try:
                future, sent = None, 0.0
                while time.perf_counter() - start < READY_TIMEOUT:
                    if process.poll() is not None:
                        raise RuntimeError(f'{script} exited ({process.returncode})')
                    if future is not None and time.perf_counter() - sent > 1.0:
                        # Unanswered: it went to a server discovery still lists from an
                        # earlier round's process; ask again.
                        future.cancel()
                        future = None
                    if future is None and client.wait_for_service(timeout_sec=0.02):
                        future = client.call_async(GetParameters.Request(names=['use_sim_time']))
                        sent = time.perf_counter()
                    if future is not None:
                        rclpy.spin_until_future_complete(probe, future, timeout_sec=0.02)
                        if future.done():
                            break
                else:
                    raise RuntimeError(f'{script} not ready in {READY_TIMEOUT} s')
                figures[f'ready_{key}_wall'] = time.perf_counter() - start
                figures[f'ready_{key}_cpu'] = process_cpu(process.pid)
            finally:
                stop(process)
                probe.destroy_client(client)
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
    return figures


def measure_cli(env):
    figures = {}
    hsv = str(VENV_BIN / 'hsv')
    figures['cli_help_cpu'], figures['cli_help_wall'] = timed_run([hsv, '--help'], env)
    for command in COMMANDS:
        cpu, wall = timed_run([hsv, command, '--help'], env)
        figures[f'cli_{command}_cpu'], figures[f'cli_{command}_wall'] = cpu, wall
    return figures


def measure_up(env, scratch):
    """``hsv up --realtime`` to its first /hsv/state; ``hsv step`` into the run."""
    import rclpy
    from sensor_msgs.msg import JointState

    figures = {}
    rclpy.init()
    probe = rclpy.create_node('bench_startup_state')
    received = []
    probe.create_subscription(JointState, '/hsv/state', received.append, 10)
    command = [str(VENV_BIN / 'hsv'), 'up', '--realtime', '--log-dir', str(scratch / 'up_logs')]
    start = time.perf_counter()
    process = subprocess.Popen(
        command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    try:
        while not received:
            if process.poll() is not None:
                raise RuntimeError(f'hsv up exited ({process.returncode})')
            if time.perf_counter() - start > READY_TIMEOUT:
                raise RuntimeError(f'no /hsv/state in {READY_TIMEOUT} s')
            rclpy.spin_once(probe, timeout_sec=0.01)
        figures['up_first_state_wall'] = time.perf_counter() - start
        figures['up_first_state_cpu'] = tree_cpu(process.pid)
        step = [str(VENV_BIN / 'hsv'), 'step', 'altitude', '+50']
        figures['step_cpu'], figures['step_wall'] = timed_run(step, env)
    finally:
        stop(process)
        probe.destroy_node()
        rclpy.try_shutdown()
    return figures


PARTS = ('imports', 'libraries', 'nodes', 'cli', 'up')
# The tests' domain reservations (tests/conftest.py): a lock file per domain id, held while the
# domain is in use; `hsv up --domain auto`'s claim takes a domain none of them holds.
TEST_DOMAIN_LOCKS = pathlib.Path(tempfile.gettempdir()) / 'hsv_test_domains'


def measure(parts):
    """One round of ``parts`` in this process's checkout; the figures."""
    from hsv_bringup.ros import domains

    os.environ.setdefault(domains.LOCKS_VARIABLE, str(TEST_DOMAIN_LOCKS))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # A domain no test or run on this machine holds (sets ROS_DOMAIN_ID); not the vehicle's
    # lock, which the `hsv up` measured takes.
    claim = domains.claim(domains.AUTO, vehicle=False)
    env = dict(os.environ)
    figures = {}
    with tempfile.TemporaryDirectory(prefix='bench_startup_') as tmp:
        scratch = pathlib.Path(tmp)
        env['ROS_LOG_DIR'] = str(scratch / 'ros_log')
        if 'imports' in parts:
            figures.update(measure_imports(env))
        if 'libraries' in parts:
            figures.update(measure_libraries(env))
        if 'nodes' in parts:
            figures.update(measure_nodes(env, scratch))
        if 'cli' in parts:
            figures.update(measure_cli(env))
        if 'up' in parts:
            figures.update(measure_up(env, scratch))
    claim.release()
    return figures


def figure_table():
    """(key, title, label) of every figure, in the order they are printed."""
    table = []
    for key in MODULES:
        table.append((f'import_{key}_cpu', f'import {MODULES[key]}: CPU s', f'import {key} CPU'))
    table.append(('python_cpu', 'python -c pass: CPU s', 'python CPU'))
    table.append(('python_bootstrap_cpu', 'python -c pass, re-exec: CPU s', 'bootstrap CPU'))
    for library in LIBRARIES:
        table.append((f'library_{library}_cpu', f'import {library}: CPU s', f'{library} CPU'))
    for key, script, _, _ in NODES:
        table.append((f'ready_{key}_cpu', f'{script} to ready: CPU s', f'{script} ready CPU'))
        table.append((f'ready_{key}_wall', f'{script} to ready: wall s', f'{script} ready wall'))
    table.append(('cli_help_cpu', 'hsv --help: CPU s', 'hsv --help CPU'))
    for command in COMMANDS:
        table.append(
            (f'cli_{command}_cpu', f'hsv {command} --help: CPU s', f'hsv {command} --help CPU')
        )
    table.append(
        ('up_first_state_cpu', 'hsv up to first state: CPU s', 'hsv up to first state CPU')
    )
    table.append(
        ('up_first_state_wall', 'hsv up to first state: wall s', 'hsv up to first state wall')
    )
    table.append(('step_cpu', 'hsv step altitude +50: CPU s', 'hsv step CPU'))
    table.append(('step_wall', 'hsv step altitude +50: wall s', 'hsv step wall'))
    return table


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--only', choices=PARTS, action='append', help='repeatable')
    parser.add_argument('--baseline', help='another checkout, measured in turn')
    parser.add_argument('--measure', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    parts = tuple(args.only or PARTS)
    if args.measure:  # one round in this process's checkout (PYTHONPATH), as JSON
        print(json.dumps(measure(parts)))
        return
    only = [a for p in parts for a in ('--only', p)]
    compare(
        lambda root: run_in(root, [HERE, '--measure', *only]),
        figure_table(),
        baseline=args.baseline,
        repeats=args.repeats,
    )


if __name__ == '__main__':
    main()
