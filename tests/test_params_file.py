"""Parameter files are read as ROS 2 nodes read them (``--params-file``), by every reader.

The truth is a real rclpy node: for each file the parameters that a node started with
``--params-file`` (in the root namespace and in /ns) takes are compared with what
hsv_sim.contract.params_file reads for it. Then the gains and regions files: a file with ``/**:``
and one with a namespaced node name are accepted by hsv simulate, hsv up (through the real nodes)
and hsv tune, and ``hsv up --gains`` runs the gains it was given.
"""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from cli import assert_one_line_error, run_hsv
from hsv_controller.gains import PAPER_GAINS, load_gains
from hsv_controller.loops import LAW
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import Schedule, load_schedule, save_schedule
from hsv_controller.simulation import simulate
from hsv_sim.contract.params_file import name_matches, node_parameters

# What a real node takes from each file: its parameter overrides, as JSON (one line per file
# and namespace, each read by a node of its own, in a context of its own, initialised with that
# file's --params-file; one interpreter for them all, since its start is not what is tested).
NODE_READER = textwrap.dedent(
    """
    import json, sys
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    arguments = sys.argv[1:]
    for path, namespace in zip(arguments[::2], arguments[1::2]):
        context = Context()
        rclpy.init(args=['reader', '--ros-args', '--params-file', path], context=context)
        node = Node('hsv_controller', namespace=namespace, context=context,
                    automatically_declare_parameters_from_overrides=True)
        values = {name: parameter.value for name, parameter in
                  node.get_parameters_by_prefix('').items()}
        node.destroy_node()
        rclpy.shutdown(context=context)
        print(json.dumps(values))
    """
)
# Parameters every rclpy node has without a file.
NODE_BUILTINS = {'use_sim_time', 'start_type_description_service'}


def entry(name, body, indent=''):
    lines = [f'{indent}{name}:', f'{indent}  ros__parameters:']
    lines += [f'{indent}    {line}' for line in body.splitlines()]
    return '\n'.join(lines) + '\n'


FILES = {
    'bare name': entry('hsv_controller', 'a: 1.5'),
    'root name': entry('/hsv_controller', 'a: 1.5'),
    'wildcard': entry('/**', 'a: 1.5'),
    'namespaced': entry('/ns/hsv_controller', 'a: 1.5'),
    'namespaced without slash': entry('ns/hsv_controller', 'a: 1.5'),
    'nested namespace': 'ns:\n' + entry('hsv_controller', 'a: 1.5', indent='  '),
    'any namespace': entry('/**/hsv_controller', 'a: 1.5'),
    'one namespace token': entry('/*/hsv_controller', 'a: 1.5'),
    'any node in ns': entry('/ns/*', 'a: 1.5'),
    'other node': entry('/hsv_plant', 'a: 1.5') + entry('/**', 'b: 2'),
    'later entry wins': entry('/hsv_controller', 'a: 1.5') + entry('/**', 'a: 2.5'),
    'wildcard then node': entry('/**', 'a: 2.5') + entry('/hsv_controller', 'a: 1.5'),
    'rcl scalars': entry(
        '/**',
        'exp: 1e-3\nbig: 1.5E+2\nhalf: .5\ncount: 2\nhex: 0x10\nquoted: "3.0"\nflag: yes\n'
        'under: 1_000\nlist: [1.0, 2.0]\ngroup:\n  inner: 4.0',
    ),
}


def node_reads(readings, env):
    """[what a real node takes] for each (path, namespace) of ``readings``."""
    arguments = [str(part) for reading in readings for part in reading]
    result = subprocess.run(
        [sys.executable, '-c', NODE_READER, *arguments],
        capture_output=True,
        text=True,
        env=env,
        timeout=60 + 10 * len(readings),
        check=True,
    )
    lines = result.stdout.strip().splitlines()[-len(readings) :]
    assert len(lines) == len(readings), result.stdout
    return [
        {name: value for name, value in json.loads(line).items() if name not in NODE_BUILTINS}
        for line in lines
    ]


def our_reading(path, namespace):
    try:
        return node_parameters(path, 'hsv_controller', namespace)
    except ValueError as exc:
        assert 'has no parameters for node' in str(exc)
        return {}


def test_the_reader_takes_what_a_real_node_takes(tmp_path, ros_env):
    readings = []
    for label, text in FILES.items():
        path = tmp_path / f'{label.replace(" ", "_")}.yaml'
        path.write_text(text)
        readings += [(label, path, namespace) for namespace in ('/', '/ns')]
    theirs = node_reads([(path, namespace) for _, path, namespace in readings], ros_env)
    for (label, path, namespace), node_took in zip(readings, theirs, strict=True):
        assert our_reading(path, namespace) == node_took, (label, namespace)
    # The cases above do differ between the namespaces (the check is not vacuous).
    path = tmp_path / 'namespaced.yaml'
    assert our_reading(path, '/') == {} and our_reading(path, '/ns') == {'a': 1.5}


def test_rclpy_python_reader_agrees_where_it_applies_and_differs_from_the_nodes(tmp_path):
    """rclpy.parameter.parameter_dict_from_yaml_file, a second reader: it agrees with ours on
    an exact node key with the wildcard, but reads 1e-3 as a string where every node (rcl)
    reads a double, so it cannot be the reader of our files (hsv_sim.contract.params_file doc)."""
    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    path = tmp_path / 'exact.yaml'
    path.write_text(entry('/**', 'a: 2.5\nb: 2') + entry('/hsv_controller', 'a: 1.5\nc: [1.0]'))
    theirs = parameter_dict_from_yaml_file(str(path), True, ['/hsv_controller'])
    values = {name: parameter_value_to_python(msg.value) for name, msg in theirs.items()}
    assert values == our_reading(path, '/') == {'a': 1.5, 'b': 2, 'c': [1.0]}
    path.write_text(entry('/**', 'exp: 1e-3'))
    theirs = parameter_dict_from_yaml_file(str(path), True)
    assert parameter_value_to_python(theirs['exp'].value) == '1e-3'
    assert our_reading(path, '/') == {'exp': 1e-3}  # as the real node reads it (test above)


def test_name_patterns():
    assert name_matches('/**', '/a/b/c') and name_matches('hsv_controller', '/hsv_controller')
    assert not name_matches('hsv_controller', '/ns/hsv_controller')
    assert name_matches('/*/x', '/ns/x') and not name_matches('/*/x', '/a/b/x')
    assert name_matches('/a/**/x', '/a/x') and name_matches('/a/**/x', '/a/b/c/x')


WILDCARD_GAINS = entry('/**', 'kp_theta: 5.0\nki_theta: 1e1')
NAMESPACED_GAINS = entry('/vehicle_2/hsv_controller', 'kp_theta: 5.0\nki_theta: 10')


def test_gains_files_with_wildcard_and_namespaced_names(tmp_path):
    wildcard = tmp_path / 'wildcard.yaml'
    wildcard.write_text(WILDCARD_GAINS)
    namespaced = tmp_path / 'namespaced.yaml'
    namespaced.write_text(NAMESPACED_GAINS)
    expected = PAPER_GAINS.replace(kp_theta=5.0, ki_theta=10.0)
    assert load_gains(wildcard, base=PAPER_GAINS) == expected
    assert load_gains(namespaced, base=PAPER_GAINS, namespace='vehicle_2') == expected
    for path, extra in ((wildcard, ()), (namespaced, ('--namespace', '/vehicle_2'))):
        run = run_hsv('simulate', '--scenario', 'pitch-step', '--gains', path, *extra, '--json')
        assert run.returncode == 0, run.stderr
        assert json.loads(run.stdout)['gains'] == expected.as_dict()
    # Read as the root controller reads it, the namespaced file has nothing for it.
    assert_one_line_error(
        run_hsv('simulate', '--gains', namespaced), 'no parameters for node /hsv_controller'
    )
    assert_one_line_error(
        run_hsv('simulate', '--gains', wildcard, '--namespace', 'bad name'), 'invalid namespace'
    )


ANY_NAMESPACE_GAINS = entry('/**/hsv_controller', 'kp_theta: 5.0\nki_theta: 1e1')


@pytest.mark.parametrize('text', [WILDCARD_GAINS, ANY_NAMESPACE_GAINS])
def test_hsv_robust_reads_gains_files_as_the_node_does(tmp_path, text):
    path = tmp_path / 'gains.yaml'
    path.write_text(text)
    run = run_hsv(
        'robust', 'interval', '--multiplier', 'cm_delta_e_scale', '--linearization',
        'nominal-trim', '--scan', '200', '--json', '--gains', path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    expected = PAPER_GAINS.replace(kp_theta=5.0, ki_theta=10.0)
    assert json.loads(run.stdout)['gains'] == expected.as_dict()


ROBUST_RUNS = {
    'interval': ('--multiplier', 'cm_delta_e_scale', '--linearization', 'nominal-trim'),
    'domain': (),
    'montecarlo': ('--samples', '4', '--batch-size', '2'),
}


@pytest.mark.parametrize('command', sorted(ROBUST_RUNS))
def test_hsv_robust_reads_a_namespaced_gains_file_for_its_namespace(tmp_path, command):
    """hsv robust interval/domain/montecarlo --gains FILE --namespace NS: the entry of
    /NS/hsv_controller applies, as for that controller node; the result equals the one of
    the same gains under /**, and without the namespace the file is a one-line error."""
    namespaced = tmp_path / 'namespaced.yaml'
    namespaced.write_text(NAMESPACED_GAINS)
    wildcard = tmp_path / 'wildcard.yaml'
    wildcard.write_text(WILDCARD_GAINS)
    extra = ROBUST_RUNS[command]
    run = run_hsv(
        'robust', command, *extra, '--json', '--gains', namespaced, '--namespace', 'vehicle_2'
    )
    assert run.returncode == 0, run.stderr
    same = run_hsv('robust', command, *extra, '--json', '--gains', wildcard)
    ours, theirs = json.loads(run.stdout), json.loads(same.stdout)
    for document in (ours, theirs):
        document.pop('gains_source')
        document.pop('seconds', None)  # the Monte Carlo's wall time
    assert ours == theirs
    if 'gains' in ours:
        assert ours['gains'] == PAPER_GAINS.replace(kp_theta=5.0, ki_theta=10.0).as_dict()
    assert_one_line_error(
        run_hsv('robust', command, *extra, '--gains', namespaced),
        'no parameters for node /hsv_controller',
    )


@pytest.mark.parametrize('name', ['/**', '/**/hsv_controller'])
def test_schedule_files_in_ros_form_fly_the_maneuver(tmp_path, name):
    """hsv maneuver --schedule (and hsv up --schedule, the same reader) with the schedule
    under a wildcard node name: the file is read as the controller node reads it."""
    table = Schedule.from_parameters(
        {
            'speeds': [4400.0, 4600.0],
            'altitudes': [33000.0, 34000.0],
            **{gain: [PAPER_GAINS[gain]] * 4 for gain in LAW.gain_names},
            'kp_theta': [4.0, 4.5, 5.0, 5.5],
        }
    )
    path = tmp_path / 'schedule.yaml'
    save_schedule(path, table)
    path.write_text(path.read_text().replace('hsv_controller:', f"'{name}':", 1))
    assert load_schedule(path).gains(4500.0, 33500.0) == table.gains(4500.0, 33500.0)
    out = tmp_path / 'maneuver'
    run = run_hsv('maneuver', '--schedule', path, '--duration', 3, '--out', out)
    assert run.returncode == 0, run.stderr
    assert json.loads((out / 'maneuver.json').read_text())['offline']['scheduled']['completed']


@pytest.mark.parametrize(
    ('text', 'fragment'),
    [
        ('kp_theta: 5.0\n', 'not a ROS 2 parameter file'),
        (entry('/hsv_plant', 'kp_theta: 5.0'), 'no parameters for node /hsv_controller'),
        (entry('/**', 'speed: 3'), 'sets none of the gains'),
        (entry('/**', 'kp_theta: .nan'), 'finite'),
        ('hsv_controller:\n  ros__parameters: 3\n', 'is not a map'),
    ],
)
def test_bad_gains_files_are_one_line_errors_for_simulate_and_up(tmp_path, text, fragment):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    assert_one_line_error(run_hsv('simulate', '--gains', path), fragment)
    assert_one_line_error(run_hsv('up', '--gains', path, '--duration', '1'), fragment)


def test_hsv_up_runs_the_gains_file_it_was_given(tmp_path, ros_env):
    """``hsv up --gains FILE`` through the real nodes: the controller node takes the file by
    --params-file, and the run equals the offline simulation with those gains (bit for bit)."""
    path = tmp_path / 'gains.yaml'
    path.write_text(WILDCARD_GAINS)
    csv = tmp_path / 'run.csv'
    run = run_hsv(
        'up',
        '--scenario',
        'pitch-step',
        '--duration',
        3,
        '--gains',
        path,
        '--csv',
        csv,
        env=ros_env,
    )
    assert run.returncode == 0, run.stderr + run.stdout
    table = np.loadtxt(csv, delimiter=',', skiprows=1)
    gains = PAPER_GAINS.replace(kp_theta=5.0, ki_theta=10.0)
    offline = simulate(scenario('pitch-step').with_duration(3.0), gains)
    assert np.array_equal(table[:, 1:8], offline.x)
    # ... and not the run of the paper's gains.
    paper = simulate(scenario('pitch-step').with_duration(3.0), PAPER_GAINS)
    assert not np.array_equal(table[:, 1:8], paper.x)


def test_hsv_up_in_a_namespace_flies_the_namespaced_gains_file(tmp_path, ros_env):
    """hsv up --namespace vehicle_2 --gains FILE with the entry /vehicle_2/hsv_controller:
    checked as that controller reads it, and flown (equal to the offline run bit for bit)."""
    path = tmp_path / 'gains.yaml'
    path.write_text(NAMESPACED_GAINS)
    assert_one_line_error(
        run_hsv('up', '--gains', path, '--duration', '1'), 'no parameters for node /hsv_controller'
    )
    csv = tmp_path / 'run.csv'
    run = run_hsv(
        'up', '--namespace', 'vehicle_2', '--scenario', 'pitch-step', '--duration', 3,
        '--gains', path, '--csv', csv, env=ros_env,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr + run.stdout
    table = np.loadtxt(csv, delimiter=',', skiprows=1)
    gains = PAPER_GAINS.replace(kp_theta=5.0, ki_theta=10.0)
    offline = simulate(scenario('pitch-step').with_duration(3.0), gains)
    assert np.array_equal(table[:, 1:8], offline.x)


def test_tuner_parameter_file_serves_as_regions_file(tmp_path):
    for name in ('/**', '/gm_tuner'):
        path = tmp_path / 'tuner.yaml'
        path.write_text(
            entry(
                name,
                "preset: paper\nregion_k_a_q: 'alpha=-1.5, xi=0.5, omega=10'\nregion_pitch: ''",
            )
        )
        run = run_hsv('tune', '--preset', 'paper-published-outer', '--regions', path, '--json')
        assert run.returncode == 0, run.stderr
        stages = {stage['stage']: stage for stage in json.loads(run.stdout)['stages']}
        assert stages['k_a_q']['region'] == {'alpha': -1.5, 'xi': 0.5, 'omega': 10.0}
        assert stages['pitch']['region'] == {'alpha': -0.02, 'xi': 0.1, 'omega': 5.0}
    path.write_text(entry('/gm_tuner', 'preset: paper'))
    assert_one_line_error(run_hsv('tune', '--regions', path), 'sets none of the parameters')
