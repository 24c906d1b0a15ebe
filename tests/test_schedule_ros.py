"""The gain schedule through the real nodes: lockstep run equal to the offline run, recorded;
bad schedules refused with the reason; the tuner computes and pushes one (docs/scheduling.md)."""

import json
import math

import numpy as np
import pytest
from bag_helpers import read_independently
from cli import assert_one_line_error, run_hsv
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.presets import preset
from hsv_bringup.ros import config_files
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LAW
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import Schedule, load_schedule, save_schedule
from hsv_controller.simulation import simulate
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter as NodeParameter
from std_srvs.srv import Trigger
from test_limits_at_edges import make_node, ros_context  # noqa: F401 (ros_context: a fixture)
from test_ros_nodes import call, graph, wait_for  # noqa: F401 (graph is a fixture)

# Integral action in every loop, so that every output is kept continuous at a gain change.
BASE = PAPER_GAINS.replace(ki_h=2e-4, ki_v=0.02)
# The maneuver accelerates from 4500 m/s at t = 20 s by 5 m/s per s: it leaves this
# schedule (edge at 4520 m/s) at about t = 24 s.
SPEEDS, ALTITUDES = [4400.0, 4520.0], [33000.0, 34000.0]


def _tables(scale):
    return {name: [BASE[name]] * 2 + [BASE[name] * scale] * 2 for name in LAW.gain_names}


def _array(name, values):
    return Parameter(
        name=name,
        value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=list(values)
        ),
    )


def test_scheduled_lockstep_run_equals_the_offline_run_and_warns_once(ros_env, tmp_path):
    schedule = Schedule(SPEEDS, ALTITUDES, _tables(1.5))
    schedule_file = tmp_path / 'schedule.yaml'
    save_schedule(schedule_file, schedule)
    plan = scenario('envelope-transit').with_duration(30.0)
    # The node starts with its default gains (the paper's); the schedule takes over at once.
    offline = simulate(plan, PAPER_GAINS, schedule=schedule)
    fixed = simulate(plan, PAPER_GAINS)
    csv, bag = tmp_path / 'run.csv', tmp_path / 'bag'
    result = run_hsv(
        'up', '--scenario', plan.name, '--duration', plan.duration,
        '--schedule', schedule_file, '--csv', csv, '--record', bag, env=ros_env,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    ros = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert ros.shape == (offline.t.size, 10)
    assert np.max(np.abs(ros[:, 1:8] - offline.x)) <= 1e-9
    assert np.max(np.abs(ros[:, 8:10] - offline.u)) <= 1e-9
    # The schedule changed the run (so the comparison above is not the fixed gains').
    assert np.max(np.abs(offline.u - fixed.u)) > 1e-4
    messages = read_independently(bag)
    warnings = [
        status.message
        for topic, _, msg in messages
        if topic == '/diagnostics'
        for status in msg.status
        if 'outside the gain schedule' in status.message
    ]
    assert len(warnings) == 1, warnings
    assert 'in V' in warnings[0] and 'holding the edge gains' in warnings[0]
    states = [msg for topic, _, msg in messages if topic == '/hsv/state']
    assert len(states) == offline.t.size


@pytest.mark.parametrize('name', ['default', 'none'])
def test_hsv_up_flies_the_shipped_schedule_by_name(ros_env, tmp_path, name):
    """`hsv up --schedule default` flies config/schedule_default.yaml (the offline run with
    that schedule, to the last digits); `--schedule none` the node's fixed gains."""
    shipped = load_schedule(config_files.schedule_file('default'))
    plan = scenario('altitude-velocity').with_duration(4.0)  # steps at t = 0: gains matter
    scheduled = simulate(plan, PAPER_GAINS, schedule=shipped)
    fixed = simulate(plan, PAPER_GAINS)
    assert np.max(np.abs(scheduled.u - fixed.u)) > 1e-4  # the two runs tell the gains apart
    csv = tmp_path / 'run.csv'
    result = run_hsv(
        'up', '--scenario', plan.name, '--duration', plan.duration, '--schedule', name,
        '--csv', csv, env=ros_env,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr + result.stdout
    ros = np.loadtxt(csv, delimiter=',', skiprows=1)
    offline = scheduled if name == 'default' else fixed
    assert ros.shape == (offline.t.size, 10)
    assert np.max(np.abs(ros[:, 1:8] - offline.x)) <= 1e-9
    assert np.max(np.abs(ros[:, 8:10] - offline.u)) <= 1e-9


def test_a_bad_schedule_is_refused_with_the_reason_and_the_old_one_stays(graph):  # noqa: F811
    graph.start('hsv_plant')
    graph.start('hsv_controller', {'use_sim_time': True})
    probe = graph.probe
    good = Schedule(SPEEDS, ALTITUDES, _tables(1.2)).as_parameters()

    def push(parameters):
        request = SetParametersAtomically.Request(
            parameters=[_array(f'schedule.{k}', v) for k, v in parameters.items()]
        )
        return call(
            probe, SetParametersAtomically, '/hsv_controller/set_parameters_atomically', request
        ).result

    assert push(good).successful
    names = [f'schedule.{k}' for k in ('speeds', 'kp_h')]
    answer = call(
        probe, GetParameters, '/hsv_controller/get_parameters', GetParameters.Request(names=names)
    )
    before = [list(v.double_array_value) for v in answer.values]
    assert before[0] == SPEEDS
    bad = [
        ({'speeds': [4520.0, 4400.0]}, 'unsorted breakpoint 4400 after 4520'),
        ({'altitudes': [33000.0, 33000.0]}, 'repeated breakpoint 33000'),
        ({'kp_h': [0.001, math.nan, 0.001, 0.001]}, 'gain kp_h must be finite'),
        ({'kd_v': [0.005]}, 'kd_v has 1 values'),
        ({'speeds': [4400.0, 4520.0, 4600.0]}, 'needs 6'),
    ]
    for change, fragment in bad:
        result = push(change)
        assert not result.successful
        assert fragment in result.reason, result.reason
    answer = call(
        probe, GetParameters, '/hsv_controller/get_parameters', GetParameters.Request(names=names)
    )
    assert [list(v.double_array_value) for v in answer.values] == before
    wait_for(
        lambda: sum('rejected parameter change' in m for m in probe.messages()) >= 5,
        what='the rejections on /diagnostics',
    )


# The controller's schedule parameters of the gains, named in full.
SCHEDULE_GAIN_PARAMETERS = (
    'schedule.k_a_alpha',
    'schedule.k_a_q',
    'schedule.kp_theta',
    'schedule.ki_theta',
    'schedule.kp_h',
    'schedule.kd_h',
    'schedule.ki_h',
    'schedule.kp_v',
    'schedule.kd_v',
    'schedule.ki_v',
)


def test_every_schedule_gain_parameter_is_flown_and_a_bad_table_kept_out(ros_context):  # noqa: F811
    from hsv_controller.ros.controller_node import HsvController

    assert set(SCHEDULE_GAIN_PARAMETERS) == {f'schedule.{name}' for name in LAW.gain_names}
    node = make_node(ros_context, HsvController)
    good = Schedule(SPEEDS, ALTITUDES, _tables(1.0)).as_parameters()
    result = node.set_parameters_atomically(
        [NodeParameter(f'schedule.{key}', value=list(v)) for key, v in good.items()]
    )
    assert result.successful, result.reason
    for parameter in SCHEDULE_GAIN_PARAMETERS:
        gain = parameter.removeprefix('schedule.')
        # Four distinct node values: (4400, 33000), (4400, 34000), (4520, 33000), ...
        table = [BASE[gain] * f for f in (0.9, 1.0, 1.1, 1.2)]
        (result,) = node.set_parameters([NodeParameter(parameter, value=table)])
        assert result.successful, (parameter, result.reason)
        flown = node.config.schedule  # what the controller flies (it is built from config)
        assert flown.node_gains(1, 0)[gain] == table[2], parameter
        assert flown.gains(4400.0, 34000.0)[0][gain] == pytest.approx(table[1])
        (refused,) = node.set_parameters([NodeParameter(parameter, value=[math.nan] * 4)])
        assert not refused.successful and f'gain {gain} must be finite' in refused.reason
        assert list(node.get_parameter(parameter).value) == table
        assert node.config.schedule.node_gains(1, 0)[gain] == table[2]


def test_hsv_up_refuses_a_bad_schedule_file(tmp_path):
    path = tmp_path / 'schedule.yaml'
    schedule = Schedule(SPEEDS, ALTITUDES, _tables(1.0))
    save_schedule(path, schedule)
    text = path.read_text().replace('4520.0]', '4300.0]', 1)
    assert text != path.read_text()
    path.write_text(text)
    assert_one_line_error(run_hsv('up', '--schedule', path), 'unsorted breakpoint 4300')
    assert_one_line_error(run_hsv('up', '--schedule', tmp_path / 'none.yaml'), 'cannot read')


def test_tuner_computes_a_schedule_and_pushes_it(graph):  # noqa: F811
    graph.start('hsv_plant', {'start_paused': True})
    graph.start('hsv_controller', {'use_sim_time': True})
    graph.start(
        'gm_tuner',
        {
            'use_sim_time': True,
            'schedule_preset': 'paper',
            'schedule_speeds': [4400.0, 4600.0, 200.0],
            'schedule_altitudes': [33000.0, 34000.0, 1000.0],
            'schedule_rounds': 0,
            'schedule_mesh_rounds': 1,
        },
    )
    probe = graph.probe
    answer = call(probe, Trigger, '/gm_tuner/schedule', Trigger.Request(), timeout=600.0)
    assert answer.success, answer.message
    report = json.loads(answer.message)
    assert report['syntheses'] >= 1 and 0.0 < report['coverage'] <= 1.0
    names = ['schedule.speeds', 'schedule.altitudes', 'schedule.kp_theta', 'schedule.mesh_speeds']
    values = call(
        probe, GetParameters, '/hsv_controller/get_parameters', GetParameters.Request(names=names)
    ).values
    speeds, altitudes, kp_theta, mesh_speeds = (list(v.double_array_value) for v in values)
    assert speeds == report['breakpoints']['speeds']
    assert altitudes == report['breakpoints']['altitudes']
    # One round of local refinement: its mesh nodes reach the controller with their gains.
    assert len(mesh_speeds) == report['mesh_nodes']
    assert len(kp_theta) == len(speeds) * len(altitudes) + report['mesh_nodes']
    # The node at the plant's trim holds the schedule_preset's design there, computed here
    # again; the default preset (cascade-integral) designs another one.
    nominal = run_cascade(preset('paper'), paper_linear_model()).gains
    other = run_cascade(preset('cascade-integral'), paper_linear_model()).gains
    node = speeds.index(4500.0) * len(altitudes) + altitudes.index(33500.0)
    assert kp_theta[node] == pytest.approx(nominal['kp_theta'], rel=1e-12)
    assert kp_theta[node] != pytest.approx(other['kp_theta'], rel=1e-6)


def test_tuner_refuses_an_unknown_schedule_preset_and_keeps_its_own(ros_context):  # noqa: F811
    from gm_tuner.ros.tuner_node import GmTuner

    node = make_node(ros_context, GmTuner)
    assert node.set_parameters([NodeParameter('schedule_preset', value='paper')])[0].successful
    (refused,) = node.set_parameters([NodeParameter('schedule_preset', value='nope')])
    assert not refused.successful and 'unknown preset' in refused.reason
    assert node.get_parameter('schedule_preset').value == 'paper'


def test_tuner_refuses_mesh_rounds_out_of_range_and_keeps_its_own(ros_context):  # noqa: F811
    from gm_tuner.ros.tuner_node import GmTuner

    node = make_node(ros_context, GmTuner)
    assert node.set_parameters([NodeParameter('schedule_mesh_rounds', value=2)])[0].successful
    (refused,) = node.set_parameters([NodeParameter('schedule_mesh_rounds', value=31)])
    assert not refused.successful and 'schedule_mesh_rounds' in refused.reason
    assert node.get_parameter('schedule_mesh_rounds').value == 2


def _doubles(name, values):
    return Parameter(
        name=name,
        value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=list(values)
        ),
    )


@pytest.mark.parametrize(
    ('grid', 'fragment'),
    [
        # Ends beyond the speed range: the trim of 1e300 m/s overflowed and killed the node.
        ([1e300, 1e301, 1e299], 'must lie within [1000, 8000] m/s'),
        # 7001 x 2 points per axis would pass; with the altitudes below, the product not.
        ([1000.0, 8000.0, 1.0], 'more than 40000'),
    ],
    ids=['beyond-the-envelope', 'too-many-points'],
)
def test_tuner_refuses_an_unbounded_schedule_grid_keeps_its_own_and_stays_up(
    graph,  # noqa: F811
    grid,
    fragment,
):
    tuner = graph.start('gm_tuner', {'schedule_altitudes': [5000.0, 80000.0, 1000.0]})
    probe = graph.probe
    answer = call(
        probe,
        SetParameters,
        '/gm_tuner/set_parameters',
        SetParameters.Request(parameters=[_doubles('schedule_speeds', grid)]),
    )
    (result,) = answer.results
    assert not result.successful and 'schedule_speeds' in result.reason, result.reason
    assert fragment in result.reason, result.reason
    kept = call(
        probe,
        GetParameters,
        '/gm_tuner/get_parameters',
        GetParameters.Request(names=['schedule_speeds']),
    ).values[0]
    assert list(kept.double_array_value) == [4000.0, 5000.0, 500.0]  # the default, in force
    assert tuner.alive(), tuner.tail()


def test_a_running_schedule_reports_progress_and_is_cancelled(graph):  # noqa: F811
    graph.start('hsv_plant', {'start_paused': True})
    tuner = graph.start(
        'gm_tuner',
        {
            'use_sim_time': True,
            'schedule_speeds': [3000.0, 6000.0, 50.0],  # 61 x 21 trims: minutes, not seconds
            'schedule_altitudes': [28000.0, 38000.0, 500.0],
        },
    )
    probe = graph.probe
    client = probe.create_client(Trigger, '/gm_tuner/schedule')
    assert client.wait_for_service(timeout_sec=60.0)
    scheduling = client.call_async(Trigger.Request())
    wait_for(
        lambda: any(m.startswith('scheduling: V = ') for m in probe.messages('gm_tuner')),
        300.0,
        'progress of the schedule on /diagnostics',
    )
    cancel = call(probe, Trigger, '/gm_tuner/cancel', Trigger.Request())
    assert cancel.success, cancel.message
    wait_for(scheduling.done, 120.0, 'the cancelled schedule to answer')
    answer = scheduling.result()
    assert not answer.success
    report = json.loads(answer.message)
    assert report['cancelled'] is True and 'cancelled by' in report['error']
    # Nothing runs any more: a second cancel has nothing to stop, and the node serves on.
    idle = call(probe, Trigger, '/gm_tuner/cancel', Trigger.Request())
    assert not idle.success and 'no schedule is running' in idle.message
    assert tuner.alive(), tuner.tail()
