"""Two vehicles side by side in one ROS domain, each under its namespace: separate topics,
services, clocks and parameters, no crosstalk (a lockstep run that saw the other vehicle's
messages would no longer equal the offline simulation)."""

import json
import subprocess

import numpy as np
import pytest
import yaml
from cli import run_hsv
from conftest import VENV_BIN
from hsv_bringup.ros import config_files
from hsv_bringup.ros.launcher import (
    NodeProcess,
    RosSession,
    executable,
    ros_arguments,
    stop_processes,
)
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate
from hsv_sim.contract import interface
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from std_msgs.msg import String
from test_ros_nodes import wait_for

from hsv_controller import loops

RUNS = {'/a': ('pitch-step', 4.0), '/fleet/b': ('altitude-velocity', 6.0)}


def test_two_namespaced_runs_at_once_each_equal_their_offline_simulation(ros_env, tmp_path):
    launched = {}
    for namespace, (name, duration) in RUNS.items():
        extra = ['--record', tmp_path / 'bag_b'] if namespace == '/fleet/b' else []
        launched[namespace] = subprocess.Popen(
            [str(VENV_BIN / 'hsv'), 'up', '--namespace', namespace, '--scenario', name]
            + ['--duration', str(duration), '--csv', str(tmp_path / f'{name}.csv')]
            + [str(a) for a in extra],
            env=ros_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
    for process in launched.values():
        out, err = process.communicate(timeout=300)
        assert process.returncode == 0, err + out
    for name, duration in RUNS.values():
        plan = scenario(name)
        offline = simulate(plan.with_duration(duration), PAPER_GAINS)
        run = np.loadtxt(tmp_path / f'{name}.csv', delimiter=',', skiprows=1)
        assert run.shape == (offline.t.size, 10)
        assert np.max(np.abs(run[:, 1:8] - offline.x)) <= 1e-9, name
        assert np.max(np.abs(run[:, 8:10] - offline.u)) <= 1e-9, name
    # The recorder of /fleet/b recorded that vehicle alone, under its names.
    info = json.loads(run_hsv('bag', 'info', tmp_path / 'bag_b', '--json', env=ros_env).stdout)
    vehicle = {t for t in info['topics'] if t != '/diagnostics'}
    streams = (interface.CLOCK, interface.STATE, interface.TRIM, interface.ACTUATORS)
    assert {interface.qualified(t, '/fleet/b') for t in (*streams, interface.STATUS)} <= vehicle
    assert all(t.startswith('/fleet/b/') for t in vehicle), vehicle
    assert info['topics']['/fleet/b/hsv/state']['count'] == round(6.0 / 0.01) + 1
    assert info['run'] == {
        'state': rs.FINISHED,
        'sim_time_s': pytest.approx(6.0),
        'reason': 'finished at t = 6.00 s',
    }
    plotted = run_hsv('plot', tmp_path / 'bag_b', '--out', tmp_path / 'figures', env=ros_env)
    assert plotted.returncode == 0, plotted.stderr
    assert (tmp_path / 'figures' / 'h.png').is_file()


def start_vehicle(env, tmp_path, namespace, nodes, tuner=False):
    graph = [('hsv_plant', {}), ('hsv_controller', {'use_sim_time': True})]
    if tuner:
        graph.append(('gm_tuner', {'use_sim_time': True}))
    for name, parameters in graph:
        files = [
            config_files.in_namespace(f, name, namespace, tmp_path / namespace.strip('/'))
            for f in config_files.params_files(name)
        ]
        node = NodeProcess(
            name,
            [executable(name), *ros_arguments(parameters, files, namespace)],
            tmp_path / f'{namespace.strip("/")}_{name}.log',
        )
        node.start(env)
        nodes.append(node)


def test_step_and_tune_reach_only_their_own_vehicle(ros_env, tmp_path):
    nodes = []
    session = RosSession(collect=False)
    statuses = {}
    for namespace in ('/a', '/b'):

        def on_status(msg, namespace=namespace):
            status = rs.decode(msg.data)
            if status[rs.NODE] == 'hsv_controller':
                statuses[namespace] = status

        session.node.create_subscription(
            String,
            interface.qualified(interface.STATUS, namespace),
            on_status,
            rc.STATUS_READER_QOS,
        )
    try:
        start_vehicle(ros_env, tmp_path, '/a', nodes, tuner=True)
        start_vehicle(ros_env, tmp_path, '/b', nodes)

        def reference(namespace, loop):
            status = statuses.get(namespace)
            return status and status.get(rs.REFERENCES, {}).get(loop)

        wait_for(lambda: reference('/a', 'h') and reference('/b', 'h'), what='both controllers')
        trim_h, trim_v = reference('/a', 'h'), reference('/a', 'V')
        sent = run_hsv('step', 'altitude', '+50', '--namespace', 'a', env=ros_env)
        assert sent.returncode == 0, sent.stderr
        assert f'sent /a/hsv/cmd/altitude data={trim_h + 50.0!r}' in sent.stdout
        sent = run_hsv('step', 'velocity', '+30', '--namespace', '/b', env=ros_env)
        assert sent.returncode == 0, sent.stderr
        wait_for(lambda: reference('/a', 'h') == trim_h + 50.0, what='a to take its step')
        wait_for(lambda: reference('/b', 'V') == trim_v + 30.0, what='b to take its step')
        assert reference('/a', 'V') == trim_v and reference('/b', 'h') == trim_h
        # Nothing listens at the root.
        nobody = run_hsv('step', 'altitude', '+50', '--timeout', '2', env=ros_env)
        assert (
            nobody.returncode == 2
            and 'hsv_controller not subscribed to /hsv/cmd/altitude' in nobody.stderr
        )

        # The tuner of /a pushes to the controller of /a; /b keeps the paper's gains.
        tuned = run_hsv('tune', '--live', '--namespace', 'a', '--json', env=ros_env, timeout=300)
        assert tuned.returncode == 0, tuned.stderr
        gains = json.loads(tuned.stdout)['gains']
        wait_for(lambda: statuses['/a'][rs.GAINS] == gains, what='the tuned gains on /a')
        assert gains != PAPER_GAINS.as_dict()
        assert statuses['/b'][rs.GAINS] == PAPER_GAINS.as_dict()
    finally:
        session.close()
        stop_processes(nodes)


def test_a_parameter_file_follows_its_node_into_a_namespace(tmp_path):
    source = config_files.node_params_file('hsv_plant')
    moved = config_files.in_namespace(source, 'hsv_plant', '/fleet/b', tmp_path)
    original, renamed = (yaml.safe_load(p.read_text()) for p in (source, moved))
    assert list(renamed) == ['/fleet/b/hsv_plant']
    assert renamed['/fleet/b/hsv_plant'] == original['hsv_plant']
    assert config_files.in_namespace(source, 'hsv_plant', '', tmp_path) == source
    # The recorder's file names the setpoint topics of the law the programs fly (relative to
    # its namespace); the recorder adds the simulator's table (hsv_sim.contract.interface).
    recorder = yaml.safe_load(config_files.node_params_file('hsv_recorder').read_text())
    parameters = recorder['hsv_recorder']['ros__parameters']
    assert 'topics' not in parameters
    assert parameters['setpoints'] == list(loops.LAW.setpoint_names), (
        'config/recorder.yaml: list the setpoint topics of hsv_controller.loops.LAW'
    )


@pytest.mark.parametrize('bad', ['1a', 'a b', 'a//b', 'a-b'])
def test_a_bad_namespace_is_one_line_error(bad):
    result = run_hsv('step', 'altitude', '+50', '--namespace', bad)
    assert result.returncode == 2 and 'namespace' in result.stderr
    assert 'Traceback' not in result.stderr
