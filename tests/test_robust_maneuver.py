"""The Monte Carlo of a maneuver: ramps, shaping and the schedule on the batch engine, against
the scalar simulation, sample by sample; the CLI, its samples files and its bad input."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from cli import assert_one_line_error
from gm_tuner.robust.montecarlo import MANEUVER_THRESHOLDS, MultiplierError, run_samples
from hsv_bringup.ros import config_files
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.reference_model import recommended
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import load_schedule
from hsv_controller.simulation import simulate
from hsv_sim.vehicle import Uncertainty
from mesh_schedules import cells_around, triangulated
from test_simulation_cli import run_in_process

# A short maneuver with both ramps under way at once, and the ends of both inside the run.
MANEUVER = {
    'description': 'test: V +40 m/s at 5 m/s^2 and h +150 m at 20 m/s',
    'start': {'V': 4500.0, 'h': 33500.0},
    'duration': 12.0,
    'targets': [
        {'time': 1.0, 'V': 4540.0, 'V_rate': 5.0},
        {'time': 2.0, 'h': 33650.0, 'h_rate': 20.0},
    ],
}
SAMPLES = {
    'nominal': Uncertainty(),
    'low lift, high drag': Uncertainty(cl=0.5, cd=1.5),
    # Weak elevator: the short period goes unstable and alpha leaves the envelope.
    'diverging': Uncertainty(cm_delta_e=0.3),
}


@pytest.fixture(scope='module')
def maneuver_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('maneuver') / 'short.yaml'
    path.write_text(yaml.safe_dump(MANEUVER))
    return path


@pytest.fixture(scope='module')
def schedule():
    return load_schedule(config_files.schedule_file('default'))


@pytest.fixture(scope='module')
def mesh_schedule(schedule):
    """The shipped schedule with the cells about the maneuver's start triangulated (a mesh
    node at each centre): the gains are linear on triangles where the maneuver flies."""
    return triangulated(schedule, cells_around(schedule, 4500.0, 33500.0))


@pytest.mark.parametrize(
    ('flown_schedule', 'shaped'),
    [
        (None, False),
        (None, True),
        ('plain', False),
        ('plain', True),
        ('mesh', False),
        ('mesh', True),
    ],
    ids=['fixed', 'fixed-shaped', 'scheduled', 'scheduled-shaped', 'mesh', 'mesh-shaped'],
)
def test_every_sample_flies_its_scalar_run_to_round_off(
    maneuver_file, schedule, mesh_schedule, flown_schedule, shaped
):
    plan = scenario(str(maneuver_file))
    schedules = {None: None, 'plain': schedule, 'mesh': mesh_schedule}
    flown = {
        'schedule': schedules[flown_schedule],
        'shaping': recommended() if shaped else None,
    }
    batch = simulate_batch(plan, list(SAMPLES.values()), PAPER_GAINS, record=True, **flown)
    for i, (label, u) in enumerate(SAMPLES.items()):
        run = simulate(plan, PAPER_GAINS, uncertainty=u, **flown)
        n = run.t.size
        x = batch.history['x'][i]
        assert np.all(np.isnan(x[n:])), label
        scale = np.maximum(1.0, np.abs(run.x))
        assert np.max(np.abs(x[:n] - run.x) / scale) < 1e-9, label
        assert np.max(np.abs(batch.history['u'][i, :n] - run.u)) < 1e-9, label
        assert batch.completed[i] == run.completed, label
        for loop in ('h', 'V'):
            largest = np.max(np.abs(run.measured(loop) - run.reference(loop)))
            assert batch.max_error[loop][i] == pytest.approx(largest, rel=1e-9, abs=1e-9), label
    assert not batch.completed[list(SAMPLES).index('diverging')]
    if flown_schedule is not None:
        # The gains moved with V and h: the scheduled command differs from the fixed one's.
        fixed = simulate(plan, PAPER_GAINS, shaping=flown['shaping'])
        assert np.max(np.abs(batch.history['u'][0, : fixed.t.size] - fixed.u)) > 1e-3
    if flown_schedule == 'mesh':
        # ... and the triangles' gains differ from the plain cells' bilinear ones.
        plain = simulate(plan, PAPER_GAINS, schedule=schedule, shaping=flown['shaping'])
        assert np.max(np.abs(batch.history['u'][0, : plain.t.size] - plain.u)) > 1e-4


def test_a_maneuver_fails_on_its_tracking_thresholds_and_refuses_step_thresholds(
    maneuver_file, schedule
):
    values = np.array([[1.0, 1.0], [0.5, 1.5]])
    names = ('cl_scale', 'cd_scale')
    gains = PAPER_GAINS.as_dict()
    parameters = schedule.as_parameters()
    outcomes = run_samples(values, names, gains, str(maneuver_file), None, 0, None, parameters)
    assert set(outcomes) >= {'max_error_h', 'tracking_violation_h', 'tracking_violation_V'}
    assert not any(k.startswith('settling') for k in outcomes)
    assert not outcomes['tracking_violation_h'].any()  # a few metres against 100 m
    # A threshold below the error seen fails exactly the samples above it.
    limit = float(np.mean(outcomes['max_error_h']))
    tight = run_samples(
        values, names, gains, str(maneuver_file), {'max_error_h': limit}, 0, None, parameters
    )
    assert tight['tracking_violation_h'].tolist() == (outcomes['max_error_h'] > limit).tolist()
    with pytest.raises(MultiplierError, match='unknown threshold .settling_s.'):
        run_samples(values, names, gains, str(maneuver_file), {'settling_s': 1.0})
    assert set(MANEUVER_THRESHOLDS) == {'max_error_h', 'max_error_V'}


def test_the_cli_flies_both_side_by_side_writes_both_files_and_replays_a_scheduled_sample(
    maneuver_file, tmp_path
):
    out, figure = tmp_path / 'mc.json', tmp_path / 'mc.png'
    common = ('--scenario', maneuver_file, '--schedule', 'default', '--out', out)
    ran = run_in_process(
        'robust', 'montecarlo', *common, '--fixed', 'paper', '--samples', '4', '--plot', figure
    )
    assert ran.returncode == 0, ran.stderr
    document = json.loads(out.read_text())['runs']
    assert set(document) == {'fixed', 'scheduled'}
    assert document['scheduled']['scheduled'] and not document['fixed']['scheduled']
    rows = {}
    for label in document:
        path = tmp_path / f'mc-{label}.parquet'
        assert document[label]['samples_file'] == str(path)
        assert document[label]['shaping'] == {k: list(v) for k, v in recommended().limits.items()}
        rows[label] = pq.read_table(path).to_pydict()
        assert len(rows[label]['sample']) == 4
    # Same draws, different gains: the errors differ.
    assert rows['fixed']['cl_scale'] == rows['scheduled']['cl_scale']
    assert rows['fixed']['max_error_V'] != rows['scheduled']['max_error_V']
    assert figure.read_bytes()[:4] == b'\x89PNG'
    replay = run_in_process('robust', 'montecarlo', '--replay', '3', *common, '--json')
    assert replay.returncode == 0, replay.stderr
    outcome = json.loads(replay.stdout)['outcome']
    assert outcome['max_error_h']['stored'] == pytest.approx(rows['scheduled']['max_error_h'][3])
    for row in outcome.values():
        if isinstance(row['stored'], float):
            assert row['replayed'] == pytest.approx(row['stored'], rel=1e-9, abs=1e-9)
        else:
            assert row['replayed'] == row['stored']


def test_an_unknown_scenario_or_a_schedule_missing_a_cell_is_one_line_and_runs_nothing(tmp_path):
    document = yaml.safe_load(config_files.schedule_file('default').read_text())
    tables = document['hsv_controller']['ros__parameters']['schedule']
    tables['kp_h'] = tables['kp_h'][:-1]
    broken = tmp_path / 'broken.yaml'
    broken.write_text(yaml.safe_dump(document))
    out = tmp_path / 'mc.json'
    cases = [
        (('--scenario', 'envelope-nowhere'), 'unknown scenario'),
        (('--scenario', 'envelope-transit', '--schedule', broken), 'kp_h has'),
        (('--scenario', 'envelope-transit', '--schedule', tmp_path / 'none.yaml'), 'none.yaml'),
    ]
    for args, fragment in cases:
        result = run_in_process('robust', 'montecarlo', *args, '--samples', '2', '--out', out)
        assert result.returncode == 2, (args, result.stderr)
        assert_one_line_error(result, fragment)
        assert not list(tmp_path.glob('mc*')), args


def test_shaping_none_flies_the_commanded_ramps_unshaped(maneuver_file, tmp_path):
    out = tmp_path / 'mc.json'
    documents = {}
    for shaping in ('none', 'recommended'):
        args = ('--scenario', maneuver_file, '--shaping', shaping, '--samples', '2')
        ran = run_in_process('robust', 'montecarlo', *args, '--out', out)
        assert ran.returncode == 0, ran.stderr
        documents[shaping] = json.loads(out.read_text())
        rows = pq.read_table(tmp_path / 'mc.parquet').to_pydict()
        plan = scenario(str(maneuver_file))
        u = Uncertainty(cl=rows['cl_scale'][1], cd=rows['cd_scale'][1])
        run = simulate(
            plan, PAPER_GAINS, uncertainty=u, shaping=recommended() if shaping != 'none' else None
        )
        largest = np.max(np.abs(run.measured('h') - run.reference('h')))
        assert rows['max_error_h'][1] == pytest.approx(largest, rel=1e-9)
    assert documents['none']['shaping'] is None
    assert documents['recommended']['shaping']['h'] == list(recommended().of('h'))
    bad = run_in_process('robust', 'montecarlo', '--shaping', 'sometimes')
    assert bad.returncode == 2
    assert_one_line_error(bad, 'sometimes')
