"""The trim map, guarded domains of fixed gains and the gain schedule (docs/scheduling.md).

Coarse grids only: every guarded-domain answer is checked against eigenvalues computed at
the points themselves (an independent reading of the same closed loops).
"""

import json
import math

import numpy as np
import pytest
import yaml
from cli import assert_one_line_error, run_hsv
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.guarded_domain import condition_loops, guarded_domain
from gm_tuner.presets import preset
from gm_tuner.scheduling import (
    check_schedule,
    design_point,
    design_schedule,
    refined_axis,
    without_alternatives,
)
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LAW
from hsv_controller.schedule import Schedule, ScheduleError, load_schedule, save_schedule
from hsv_sim.trim import trim
from hsv_sim.trim_map import NoTrimError, trim_map

ELEVATOR = (math.radians(-20.0), math.radians(20.0))
CASCADE = preset('cascade')


@pytest.fixture(scope='module')
def nominal_gains():
    return run_cascade(CASCADE, paper_linear_model()).gains


def test_trim_map_matches_the_trim_and_says_why_not():
    grid = trim_map([2500.0, 4500.0], [33500.0, 47500.0], ELEVATOR)
    assert grid.status.tolist() == [['trim', 'lift'], ['trim', 'throttle']]
    point = trim(4500.0, 33500.0)
    assert grid.alpha[1, 0] == point.alpha and grid.beta[1, 0] == point.beta
    # The poles are those of the 7-state model: the engine pair -3.5 +/- 3.57j among them.
    assert np.min(np.abs(grid.poles[1, 0] - complex(-3.5, 3.5707))) < 1e-3
    assert np.isnan(grid.alpha[0, 1]) and grid.counts() == {
        'trim': 2,
        'lift': 1,
        'throttle': 1,
        'elevator': 0,
    }
    # A tight elevator range makes the nominal point untrimmable for the elevator alone.
    tight = trim_map([4500.0], [30000.0, 33500.0], (point.delta_e + 1e-4, 0.1))
    assert tight.status[0, 1] == 'elevator'
    with pytest.raises(NoTrimError, match='no grid point trims'):
        trim_map([2000.0], [60000.0], ELEVATOR)
    with pytest.raises(ValueError, match='strictly increasing'):
        trim_map([4500.0, 4000.0], [33500.0], ELEVATOR)


def test_guarded_domain_agrees_with_eigenvalues_at_every_point(nominal_gains):
    grid = trim_map([4000.0, 4500.0, 5000.0], [32000.0, 33500.0, 35000.0], ELEVATOR)
    lines = []
    domain = guarded_domain(grid, nominal_gains, CASCADE, progress=lines.append)
    # One progress line per grid line as it ends: the lines of constant h, then of constant V,
    # each with its zeros as the domain holds them.
    names = [f'line h = {h:g}' for h in grid.altitudes] + [f'line V = {v:g}' for v in grid.speeds]
    assert [line.split(':')[0] for line in lines] == names
    for text, line in zip(lines, [*domain.speed_lines, *domain.altitude_lines], strict=True):
        assert f': {len(line.zeros)} zeros, ' in text
    direct = np.array(
        [
            [condition_loops(v, h, CASCADE).inside(nominal_gains) for h in grid.altitudes]
            for v in grid.speeds
        ]
    )
    assert domain.disagreements == 0
    assert (domain.inside == direct).all()
    assert domain.inside[1, 1] and not domain.inside.all()
    # At every guardian-map zero that ends a guarded segment, the worst margin is ~0 there
    # (a pole on the boundary of its region), and of opposite signs just beside it.
    line = domain.speed_lines[1]  # h = 33500
    assert line.zeros and all(lo < 4500.0 < hi for lo, hi, _ in line.segments)
    for zero in line.zeros:
        margins = [
            condition_loops(zero + d, 33500.0, CASCADE).margin(nominal_gains)
            for d in (-1e-3, 0.0, 1e-3)
        ]
        assert abs(margins[1]) < 1e-6 and margins[0] * margins[2] < 0.0


def _schedule_mapping(speeds=(4000.0, 5000.0), altitudes=(33000.0, 34000.0)):
    size = len(speeds) * len(altitudes)
    mapping = {'speeds': list(speeds), 'altitudes': list(altitudes)}
    mapping.update({name: [PAPER_GAINS[name]] * size for name in LAW.gain_names})
    return mapping


def test_schedule_interpolates_bilinearly_and_holds_its_edges(tmp_path):
    mapping = _schedule_mapping()
    mapping['kp_theta'] = [1.0, 2.0, 3.0, 5.0]  # (4000, 33000), (4000, 34000), (5000, ...)
    schedule = Schedule.from_parameters(mapping)
    gains, clamped = schedule.gains(4250.0, 33500.0)
    # bilinear: (1 - u)((1 - w) 1 + w 2) + u((1 - w) 3 + w 5), u = 0.25, w = 0.5
    assert gains['kp_theta'] == pytest.approx(0.75 * 1.5 + 0.25 * 4.0)
    assert clamped == ()
    assert schedule.gains(6000.0, 30000.0) == (schedule.node_gains(1, 0), ('V', 'h'))
    path = tmp_path / 'schedule.yaml'
    save_schedule(path, schedule)
    again = load_schedule(path)
    assert again.gains(4250.0, 33500.0)[0] == gains
    document = yaml.safe_load(path.read_text())
    assert document['hsv_controller']['ros__parameters']['schedule']['kp_theta'] == [1, 2, 3, 5]


@pytest.mark.parametrize(
    ('change', 'fragment'),
    [
        ({'speeds': [5000.0, 4000.0]}, 'unsorted breakpoint 4000 after 5000'),
        ({'altitudes': [33000.0, 33000.0]}, 'repeated breakpoint 33000'),
        ({'kd_h': None}, "missing key(s) ['kd_h']"),
        ({'ki_v': [0.0, 0.0, math.nan, 0.0]}, 'gain ki_v must be finite'),
        ({'kp_h': [0.0, 0.0, 0.0]}, 'needs 4'),
        ({'kp_hh': [0.0] * 4}, "unknown key(s) ['kp_hh']"),
        ({'speeds': [4000.0, math.inf]}, 'non-finite'),
    ],
)
def test_bad_schedule_is_refused_with_the_reason(change, fragment):
    mapping = _schedule_mapping()
    for key, value in change.items():
        if value is None:
            del mapping[key]
        else:
            mapping[key] = value
    with pytest.raises(ScheduleError) as caught:
        Schedule.from_parameters(mapping)
    assert fragment in str(caught.value)


def test_schedule_from_guardian_maps_covers_a_small_envelope():
    grid = trim_map([4300.0, 4500.0, 4700.0], [33000.0, 33500.0, 34000.0], ELEVATOR)
    result = design_schedule(grid, CASCADE, (4500.0, 33500.0), rounds=1)
    walk_v, walk_h = result.walks
    # Each design's guarded domain holds it; a walk searched only the end it walks towards
    # (the start design's two ends from its two directions).
    for point, low, high in walk_v.domains:
        assert (low is None or low < point) and (high is None or point < high)
    assert None not in walk_v.domains[[p for p, _, _ in walk_v.domains].index(4500.0)]
    assert 4500.0 in walk_v.points and 33500.0 in walk_h.points
    # The check grid is finer than the design grid, and the verdict is the eigenvalues'.
    assert len(result.check.speeds) == 5 and len(result.check.altitudes) == 5
    again = check_schedule(
        result.schedule, refined_axis(grid.speeds), refined_axis(grid.altitudes), CASCADE
    )
    assert (again.inside == result.check.inside).all()
    assert result.check.coverage == 1.0, result.check.failures()
    # The fixed nominal gains alone do not cover the same check grid.
    fixed = Schedule.from_parameters(
        {
            'speeds': [4500.0],
            'altitudes': [33500.0],
            **{name: [value] for name, value in result.designs[0].gains.as_dict().items()},
        }
    )
    fixed_check = check_schedule(fixed, result.check.speeds, result.check.altitudes, CASCADE)
    assert fixed_check.coverage < 1.0
    assert result.syntheses >= 2


def test_envelope_cli_writes_json_and_figure(tmp_path):
    out = tmp_path / 'env'
    result = run_hsv(
        'envelope',
        '--speeds',
        '2500',
        '4500',
        '2000',
        '--altitudes',
        '33500',
        '47500',
        '14000',
        '--no-guard',
        '--out',
        out,
        check=True,
    )
    assert 'no trim (lift)' in result.stdout and 'no trim (throttle)' in result.stdout
    report = json.loads((out / 'envelope.json').read_text())
    assert report['envelope']['counts']['trim'] == 2
    assert (out / 'envelope.png').read_bytes()[:4] == b'\x89PNG'


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('--speeds', '2000', '2000', '100', '--altitudes', '60000', '60000', '100'), 'no grid'),
        (('--speeds', '5000', '4000', '100'), 'high >= low'),
        (('--altitudes', '30000', '31000', '0'), 'step > 0'),
        (('--preset', 'nope'), 'unknown preset'),
    ],
)
def test_envelope_cli_bad_input(tmp_path, args, fragment):
    assert_one_line_error(run_hsv('envelope', *args, '--out', tmp_path), fragment)


def test_schedule_cli_designs_nodes_whose_poles_are_in_their_regions(tmp_path, nominal_gains):
    grid = ('--speeds', 4300, 4700, 200, '--altitudes', 33000, 34000, 500)
    out = tmp_path / 'cascade'
    run_hsv('schedule', *grid, '--preset', 'cascade', '--rounds', 0, '--out', out, check=True)
    report = json.loads((out / 'schedule.json').read_text())
    assert report['refinement_rounds'] == 0 and report['failed_syntheses'] == 0
    speeds, altitudes = report['breakpoints']['speeds'], report['breakpoints']['altitudes']
    assert 4500.0 in speeds and 33500.0 in altitudes
    assert 4300.0 <= min(speeds) and max(speeds) <= 4700.0
    assert 33000.0 <= min(altitudes) and max(altitudes) <= 34000.0
    schedule = load_schedule(out / 'schedule.yaml')
    # Every node's gains put every stage's poles in its region, by eigenvalues at the node.
    for i, speed in enumerate(speeds):
        for j, altitude in enumerate(altitudes):
            loops = condition_loops(speed, altitude, CASCADE)
            assert loops.inside(schedule.node_gains(i, j)), (speed, altitude)
    nominal = schedule.node_gains(speeds.index(4500.0), altitudes.index(33500.0)).as_dict()
    assert nominal == pytest.approx(nominal_gains.as_dict(), rel=1e-12)
    assert (out / 'schedule.png').read_bytes()[:4] == b'\x89PNG'
    # --preset: the paper preset designs the nodes, its nominal node is its own cascade's.
    paper_out = tmp_path / 'paper'
    run_hsv(
        'schedule',
        *grid,
        '--preset',
        'paper',
        '--rounds',
        1,
        '--mesh-rounds',  # a round of rows and columns is what this run is about
        0,
        '--out',
        paper_out,
        check=True,
    )
    paper_report = json.loads((paper_out / 'schedule.json').read_text())
    assert paper_report['refinement_rounds'] <= 1
    paper = load_schedule(paper_out / 'schedule.yaml')
    paper_speeds = paper_report['breakpoints']['speeds']
    paper_altitudes = paper_report['breakpoints']['altitudes']
    at_nominal = paper.node_gains(paper_speeds.index(4500.0), paper_altitudes.index(33500.0))
    expected = run_cascade(preset('paper'), paper_linear_model()).gains
    assert at_nominal.as_dict() == pytest.approx(expected.as_dict(), rel=1e-12)
    assert at_nominal.as_dict() != pytest.approx(nominal_gains.as_dict(), rel=1e-6)


def test_schedule_cli_refines_locally_within_its_node_budget_with_full_designs(tmp_path):
    """--mesh-rounds, --mesh-nodes, --mesh-design full: on a grid across the strip where the
    designs change (4000 m/s, 34.5 km), the round stops at the budget of 3 mesh nodes, each a
    full design_point at its own flight condition (not one cascade run in its edge's regions)."""
    out = tmp_path / 'mesh'
    grid = ('--speeds', 4000, 4500, 250, '--altitudes', 33500, 34500, 500, '--rounds', 0)
    options = ('--mesh-rounds', 1, '--mesh-nodes', 3, '--mesh-design', 'full')
    run_hsv('schedule', *grid, *options, '--out', out, check=True)
    report = json.loads((out / 'schedule.json').read_text())
    assert report['mesh_nodes'] == 3 and len(report['mesh_rounds']) <= 2
    schedule = load_schedule(out / 'schedule.yaml')
    assert schedule.mesh_speeds.size == 3 and schedule.mesh_triangles.shape[0] >= 6
    chosen = without_alternatives(preset('cascade-integral'))
    grid_nodes = schedule.speeds.size * schedule.altitudes.size
    for e, (speed, altitude) in enumerate(
        zip(schedule.mesh_speeds, schedule.mesh_altitudes, strict=True)
    ):
        expected = design_point(chosen, float(speed), float(altitude)).gains
        got = schedule.node_gains(grid_nodes + e).as_dict()
        assert got == pytest.approx(expected.as_dict(), rel=1e-12), (speed, altitude)
    # The regions document: a row per grid speed, then the mesh nodes' row, each designed.
    regions = json.loads((out / 'schedule_regions.json').read_text())
    assert len(regions['regions']) == schedule.speeds.size + 1
    assert len(regions['regions'][-1]) == 3 and regions['mesh_designed'] == [True] * 3


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('schedule', '--rounds', '-1'), 'must be in [0, 10], not -1'),
        (('schedule', '--mesh-nodes', '-1'), 'must be in [0, 5000] nodes, not -1'),
        (('schedule', '--mesh-design', 'nope'), "invalid choice: 'nope'"),
        (('schedule', '--speeds', '3900', '4300', '200'), 'the design point V = 4500 m/s is not'),
        (('schedule', '--preset', 'nope'), 'unknown preset'),
        (('schedule', '--speeds', '5000', '4000', '100'), 'high >= low'),
        (('schedule', '--altitudes', '30000', '31000', '0'), 'step > 0'),
        (('schedule', '--speeds', '4500', '4500', 'nan'), 'invalid finite number'),
        (('schedule', '--out', 'A_FILE'), 'a_file is not a directory'),
        (('envelope', '--out', 'BELOW_A_FILE'), 'a_file is not a directory'),
        (('maneuver', '--schedule', 'SCHEDULE', '--preset', 'nope'), 'unknown preset'),
        (('maneuver', '--schedule', 'SCHEDULE', '--out', 'A_FILE'), 'a_file is not a directory'),
    ],
)
def test_schedule_and_maneuver_cli_bad_input(tmp_path, args, fragment):
    a_file = tmp_path / 'a_file'
    a_file.write_text('')
    schedule_file = tmp_path / 'schedule.yaml'
    save_schedule(schedule_file, Schedule.from_parameters(_schedule_mapping()))
    where = {'A_FILE': a_file, 'BELOW_A_FILE': a_file / 'envelope', 'SCHEDULE': schedule_file}
    args = [where.get(a, a) for a in args]
    result = run_hsv(*args)
    assert result.returncode == 2
    assert_one_line_error(result, fragment)


def test_maneuver_cli_flies_fixed_and_scheduled(tmp_path):
    mapping = _schedule_mapping(speeds=(4400.0, 4600.0), altitudes=(33000.0, 34000.0))
    schedule_file = tmp_path / 'schedule.yaml'
    save_schedule(schedule_file, Schedule.from_parameters(mapping))
    out = tmp_path / 'maneuver'
    result = run_hsv(
        'maneuver', '--schedule', schedule_file, '--duration', 30, '--out', out, check=True
    )
    report = json.loads((out / 'maneuver.json').read_text())
    fixed, scheduled = report['offline']['fixed'], report['offline']['scheduled']
    assert fixed['completed'] and scheduled['completed']
    assert fixed['duration_s'] == pytest.approx(30.0)
    # The ramp has begun at 20 s: V has left its trim by some tens of m/s.
    assert fixed['speed_range'][1] > 4520.0
    assert 'frozen-time poles outside' in result.stdout
    for name in report['figures']:
        assert (out / name).read_bytes()[:4] == b'\x89PNG'
    bad = tmp_path / 'bad.yaml'
    bad.write_text(schedule_file.read_text().replace('4600.0', '4400.0', 1))
    assert_one_line_error(run_hsv('maneuver', '--schedule', bad), 'repeated breakpoint 4400')


def test_maneuver_through_the_ros_nodes_records_the_offline_run(tmp_path, ros_env):
    from bag_helpers import read_independently
    from hsv_controller.scenarios import scenario
    from hsv_controller.simulation import simulate
    from hsv_sim.linearize import linearize

    mapping = _schedule_mapping(speeds=(4400.0, 4600.0), altitudes=(33000.0, 34000.0))
    schedule_file = tmp_path / 'schedule.yaml'
    save_schedule(schedule_file, Schedule.from_parameters(mapping))
    out = tmp_path / 'maneuver'
    command = ('maneuver', '--schedule', schedule_file, '--preset', 'paper', '--ros')
    result = run_hsv(*command, '--duration', 8, '--out', out, env=ros_env, check=True)
    report = json.loads((out / 'maneuver.json').read_text())
    # --preset: the fixed gains are the paper preset's cascade at the nominal trim.
    nominal = run_cascade(preset('paper'), linearize(trim(4500.0, 33500.0))).gains
    assert report['nominal_gains'] == pytest.approx(nominal.as_dict(), rel=1e-12)
    # --ros: the lockstep nodes fly the offline run; the bag, read by rosbags, holds it.
    offline = simulate(scenario('envelope-transit').with_duration(8.0), nominal)
    assert report['ros']['fixed']['completed'] and report['ros']['scheduled']['completed']
    states = [
        list(msg.position)
        for topic, _, msg in read_independently(out / 'bag_fixed')
        if topic == '/hsv/state'
    ]
    assert len(states) == offline.t.size
    assert np.max(np.abs(np.array(states) - offline.x)) <= 1e-9
    assert 'ROS lockstep: completed True' in result.stdout
    # A second --ros run into the same directory would overwrite the bags: refused.
    again = run_hsv(*command, '--out', out, env=ros_env)
    assert_one_line_error(again, 'bag directory', 'exists; choose another --out')
