"""Schedules with triangulated cells through the controller node and the tools that take a
schedule: a parameter file with a mesh loaded by the node (rcl reads it), a mesh set at run
time in one atomic call, bad meshes refused with the reason and the old schedule kept, the
lockstep run equal to the offline one, and the round trips (file, Monte Carlo parameters)."""

import json

import numpy as np
import pytest
import rclpy
import yaml
from cli import assert_up_flies_as_offline, run_hsv
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec, flown_schedule
from gm_tuner.robust.multipliers import uncertainty
from hsv_bringup.cli.common import load_schedule_file
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LAW
from hsv_controller.reference_model import recommended
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import Schedule, load_schedule, save_schedule
from hsv_controller.simulation import simulate
from mesh_schedules import triangulated
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from test_ros_nodes import call, graph, wait_for  # noqa: F401 (graph is a fixture)
from test_schedule_ros import _array

BASE = PAPER_GAINS.replace(ki_h=2e-4, ki_v=0.02)
# Two cells; the first (4400..4520 m/s) triangulated about a mesh node at its centre whose
# gains are 1.3 times the corners': the gains there are the triangles', not bilinear.
SPEEDS, ALTITUDES = [4400.0, 4520.0, 4640.0], [33000.0, 34000.0]


def _plain(scale=1.0):
    return Schedule(
        SPEEDS,
        ALTITUDES,
        {name: [BASE[name]] * 2 + [BASE[name] * scale] * 4 for name in LAW.gain_names},
    )


def _mesh(scale=1.0, centre=1.3):
    return triangulated(_plain(scale), [(0, 0)], scale=centre)


def _names(schedule):
    return [f'schedule.{key}' for key in schedule.as_parameters()]


def _assert_same(flown, expected):
    np.testing.assert_array_equal(flown.node_speeds, expected.node_speeds)
    np.testing.assert_array_equal(flown.node_altitudes, expected.node_altitudes)
    np.testing.assert_array_equal(flown.mesh_triangles, expected.mesh_triangles)
    for name in LAW.gain_names:
        np.testing.assert_array_equal(flown.node_tables[name], expected.node_tables[name])


def test_the_file_keeps_the_mesh_and_its_indices_integers(tmp_path):
    mesh = _mesh()
    path = tmp_path / 'mesh.yaml'
    save_schedule(path, mesh)
    written = yaml.safe_load(path.read_text())['hsv_controller']['ros__parameters']['schedule']
    assert written['mesh_triangles'] == [0, 2, 6, 2, 3, 6, 3, 1, 6, 1, 0, 6]
    assert all(type(v) is int for v in written['mesh_triangles'])
    for read in (load_schedule(path), load_schedule_file(path)):
        _assert_same(read, mesh)
    # The Monte Carlo sends a schedule to its workers as its parameters.
    _assert_same(flown_schedule(mesh.as_parameters()), mesh)
    # The centre node's own gains are flown there (1.3 times the plain cell's).
    assert mesh.gains(4460.0, 33500.0)[0]['kp_h'] == pytest.approx(1.3 * BASE['kp_h'])


@pytest.fixture
def mesh_node(ros_env, tmp_path):
    """A controller node in this process, started from a parameter file with a mesh."""
    from hsv_controller.ros.controller_node import HsvController

    path = tmp_path / 'mesh.yaml'
    save_schedule(path, _mesh())
    rclpy.init(args=['--ros-args', '--params-file', str(path)])
    node = HsvController()
    yield node
    node.destroy_node()
    rclpy.shutdown()


def test_a_parameter_file_with_a_mesh_loads_into_the_node(mesh_node):
    from hsv_controller.ros.controller_node import schedule_description

    parameter = mesh_node.get_parameter('schedule.mesh_triangles')
    assert parameter.type_ == rclpy.Parameter.Type.INTEGER_ARRAY
    _assert_same(mesh_node.config.schedule, _mesh())
    assert schedule_description(mesh_node.config.schedule) == '3 x 2 + 1 mesh node'
    assert schedule_description(_plain()) == '3 x 2'


def _integers(name, values):
    return Parameter(
        name=name,
        value=ParameterValue(
            type=ParameterType.PARAMETER_INTEGER_ARRAY, integer_array_value=list(values)
        ),
    )


def test_a_mesh_set_at_run_time_is_flown_and_a_bad_one_refused_keeping_the_old(graph):  # noqa: F811
    from hsv_controller.ros.controller_node import schedule_messages

    graph.start('hsv_plant', {'start_paused': True})
    graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe

    def push(parameters):
        request = SetParametersAtomically.Request(parameters=parameters)
        return call(
            probe, SetParametersAtomically, '/hsv_controller/set_parameters_atomically', request
        ).result

    def in_force(names):
        return call(
            probe,
            GetParameters,
            '/hsv_controller/get_parameters',
            GetParameters.Request(names=names),
        ).values

    # The tuner's messages (gm_tuner.ros.tuner_node pushes them): the whole schedule at once.
    mesh = _mesh()
    result = push(schedule_messages(mesh))
    assert result.successful, result.reason
    names = ['schedule.mesh_triangles', 'schedule.mesh_speeds', 'schedule.kp_h']
    triangles, speeds, kp_h = in_force(names)
    assert list(triangles.integer_array_value) == mesh.mesh_triangles.ravel().tolist()
    assert list(speeds.double_array_value) == [4460.0]
    assert list(kp_h.double_array_value) == mesh.node_tables['kp_h'].tolist()
    wait_for(
        lambda: (
            (probe.status_values('hsv_controller') or {}).get('schedule') == '3 x 2 + 1 mesh node'
        ),
        what='the mesh in the status',
    )
    triangles = mesh.mesh_triangles.ravel().tolist()
    bad = [
        ([_integers('schedule.mesh_triangles', triangles[:-3])], 'cover 0.75 of it, not 1'),
        ([_integers('schedule.mesh_triangles', [*triangles[:-1], 7])], 'outside 0..6'),
        (
            [_array('schedule.mesh_triangles', [float(v) for v in triangles])],
            'node indices (integers) only',
        ),
        # The mesh node moved onto the cell's edge V = 4520 m/s: two triangles go flat.
        ([_array('schedule.mesh_speeds', [4520.0])], 'triangle 1 has no area'),
        # A plain schedule without emptying the mesh: the gains lack the mesh node's value.
        (
            [_array(f'schedule.{k}', v) for k, v in _plain().as_parameters().items()],
            'and 1 mesh nodes need 7',
        ),
    ]
    kept = [list(v.integer_array_value or v.double_array_value) for v in in_force(names)]
    for parameters, fragment in bad:
        result = push(parameters)
        assert not result.successful, fragment
        assert fragment in result.reason, result.reason
        assert [
            list(v.integer_array_value or v.double_array_value) for v in in_force(names)
        ] == kept
    wait_for(
        lambda: sum('rejected parameter change' in m for m in probe.messages()) >= len(bad),
        what='the rejections on /diagnostics',
    )
    wait_for(
        lambda: (
            (probe.status_values('hsv_controller') or {}).get('schedule') == '3 x 2 + 1 mesh node'
        ),
        what='the mesh kept in the status',
    )
    # A plain schedule replaces the mesh one in one call (the mesh's lists emptied).
    result = push(schedule_messages(_plain(1.2)))
    assert result.successful, result.reason
    assert list(in_force(['schedule.mesh_triangles'])[0].integer_array_value) == []
    wait_for(
        lambda: (probe.status_values('hsv_controller') or {}).get('schedule') == '3 x 2',
        what='the plain schedule in the status',
    )


@pytest.fixture
def maneuver(tmp_path):
    """A maneuver through the triangulated cell: V from 4420 to 4500 m/s."""
    path = tmp_path / 'maneuver.yaml'
    document = {
        'description': 'test: through the triangulated cell, V 4420 to 4500 m/s',
        'start': {'V': 4420.0, 'h': 33500.0},
        'duration': 12.0,
        'targets': [{'time': 1.0, 'V': 4500.0, 'V_rate': 10.0}],
    }
    path.write_text(yaml.safe_dump(document))
    return path


def test_the_monte_carlo_flies_a_mesh_schedule_as_the_batch_does(maneuver):
    """The engine sends the schedule to its batches as parameters (a Dask worker's
    arguments) and keeps them in its result."""
    mesh = _mesh()
    spec = SamplingSpec(('cl_scale', 'cd_scale'), samples=3, seed=0)
    result = run_montecarlo(spec, PAPER_GAINS, str(maneuver), batch_size=2, schedule=mesh)
    samples = [uncertainty(dict(zip(spec.multipliers, row, strict=True))) for row in spec.draw()]
    batch = simulate_batch(scenario(str(maneuver)), samples, PAPER_GAINS, schedule=mesh)
    for loop in ('h', 'V'):
        np.testing.assert_array_equal(result.outcomes[f'max_error_{loop}'], batch.max_error[loop])
    plain = simulate_batch(scenario(str(maneuver)), samples, PAPER_GAINS, schedule=_plain())
    assert np.max(np.abs(plain.max_error['V'] - batch.max_error['V'])) > 1e-6
    assert result.schedule['mesh_triangles'] == mesh.mesh_triangles.ravel().tolist()
    _assert_same(Schedule.from_parameters(result.schedule), mesh)


def test_hsv_up_flies_a_mesh_schedule_file_as_offline(ros_env, tmp_path, maneuver):
    """In lockstep through the real nodes, the run that crosses the triangulated cell equals
    the offline simulation with the same schedule; the triangles changed it."""
    path = tmp_path / 'mesh.yaml'
    mesh = _mesh()
    save_schedule(path, mesh)
    plan = scenario(str(maneuver))
    offline = simulate(plan, PAPER_GAINS, schedule=mesh)
    plain = simulate(plan, PAPER_GAINS, schedule=_plain())
    assert np.max(np.abs(offline.u - plain.u)) > 1e-4
    assert_up_flies_as_offline(maneuver, path, offline, ros_env, tmp_path, option='--schedule')


def test_hsv_maneuver_flies_a_mesh_schedule_file(tmp_path, maneuver):
    """`hsv maneuver --schedule FILE` reads the mesh (hsv_bringup.cli.common) and flies it: its
    scheduled run's tracking is the offline simulation's with that schedule, not the plain
    one's."""
    path = tmp_path / 'mesh.yaml'
    mesh = _mesh()
    save_schedule(path, mesh)
    out = tmp_path / 'out'
    args = ('--scenario', maneuver, '--schedule', path, '--fixed', 'paper', '--out', out)
    run_hsv('maneuver', *args, check=True)
    report = json.loads((out / 'maneuver.json').read_text())
    plan = scenario(str(maneuver))
    for label, shaping in (('scheduled', None), ('scheduled-shaped', recommended())):
        flown = report['offline'][label]['tracking']['V']['max_abs_error']
        offline = simulate(plan, PAPER_GAINS, schedule=mesh, shaping=shaping)
        plain = simulate(plan, PAPER_GAINS, schedule=_plain(), shaping=shaping)
        largest = [np.max(np.abs(r.measured('V') - r.reference('V'))) for r in (offline, plain)]
        assert flown == pytest.approx(largest[0], rel=1e-12), label
        assert abs(largest[1] - largest[0]) > 1e-6 * largest[0], label
