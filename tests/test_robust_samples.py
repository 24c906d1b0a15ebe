"""Every Monte Carlo sample in its Parquet file, and the scalar re-flight of one sample."""

import json
import math

import numpy as np
import pyarrow.parquet as pq
import pytest
from cli import assert_one_line_error
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec, clopper_pearson
from gm_tuner.robust.samples import read_samples, replay_sample, write_samples
from hsv_controller.gains import PAPER_GAINS
from test_simulation_cli import run_in_process

# Wide enough that some samples fail a requirement and the weak elevator makes one diverge.
SPEC = SamplingSpec(('cl_scale', 'cm_delta_e_scale'), spread=0.7, samples=6, seed=3)
DURATION = 30.0  # s: short, and the step metrics are still judged


@pytest.fixture(scope='module')
def result():
    return run_montecarlo(SPEC, PAPER_GAINS, batch_size=3, duration=DURATION)


@pytest.fixture(scope='module')
def sample_file(result, tmp_path_factory):
    path = tmp_path_factory.mktemp('samples') / 'mc.parquet'
    write_samples(result, path)
    return path


def test_the_file_read_by_pyarrow_holds_every_sample_and_gives_the_summary(result, sample_file):
    table = pq.read_table(sample_file).to_pydict()
    assert table['sample'] == list(range(SPEC.samples))
    assert np.array_equal(np.array([table['cl_scale'], table['cm_delta_e_scale']]).T, SPEC.draw())
    # The summary's counts recomputed from the rows alone, and its intervals from them.
    summary = result.summary
    violations = [k for k in table if k == 'unstable' or '_violation' in k]
    assert violations and sum(table['unstable']) >= 1
    for key in violations:
        failures = sum(bool(v) for v in table[key])
        assert summary[key]['failures'] == failures, key
        assert summary[key]['ci95'] == list(clopper_pearson(failures, SPEC.samples))
    any_failure = [any(table[k][i] for k in violations) for i in range(SPEC.samples)]
    assert summary['any_requirement']['failures'] == sum(any_failure)
    metadata = json.loads(pq.read_schema(sample_file).metadata[b'hsv_montecarlo'])
    assert metadata['sampling'] == json.loads(json.dumps(SPEC.as_dict()))
    assert metadata['gains'] == PAPER_GAINS.as_dict()


def test_a_replay_equals_the_batch_outcome_to_round_off(result, sample_file):
    samples = read_samples(sample_file)
    unstable = int(np.nonzero(result.outcomes['unstable'])[0][0])
    for sample in (0, unstable):
        run, outcome = replay_sample(samples, sample)
        assert run.scenario.duration == DURATION
        for key, value in outcome.items():
            stored = result.outcomes[key][sample]
            if isinstance(value, bool):
                assert bool(stored) == value, (sample, key)
            elif math.isnan(value):
                assert np.isnan(stored), (sample, key)
            else:
                assert value == pytest.approx(stored, rel=1e-9, abs=1e-9), (sample, key)
    assert not replay_sample(samples, unstable)[0].completed


def test_an_interrupted_run_writes_only_its_finished_samples(tmp_path):
    def stop_after_first(done, total):
        raise KeyboardInterrupt

    partial = run_montecarlo(
        SPEC, PAPER_GAINS, batch_size=2, duration=5.0, progress=stop_after_first
    )
    write_samples(partial, tmp_path / 'p.parquet')
    table = pq.read_table(tmp_path / 'p.parquet')
    assert table.column('sample').to_pylist() == [0, 1]
    assert json.loads(table.schema.metadata[b'hsv_montecarlo'])['partial'] is True


def test_the_cli_writes_the_file_beside_the_summary_and_replays_a_sample(tmp_path):
    out = tmp_path / 'mc.json'
    ran = run_in_process('robust', 'montecarlo', '--samples', '3', '--seed', '5', '--out', out)
    assert ran.returncode == 0, ran.stderr
    document = json.loads(out.read_text())
    assert document['samples_file'] == str(tmp_path / 'mc.parquet')
    rows = pq.read_table(tmp_path / 'mc.parquet').to_pydict()
    assert len(rows['sample']) == document['summary']['samples'] == 3
    for key in ('unstable', 'settling_violation_h', 'final_error_violation_V'):
        assert sum(rows[key]) == document['summary'][key]['failures']
    figure = tmp_path / 'sample.png'
    replay = run_in_process(
        'robust', 'montecarlo', '--replay', '2', '--out', out, '--json', '--plot', figure
    )
    assert replay.returncode == 0, replay.stderr
    outcome = json.loads(replay.stdout)['outcome']
    assert outcome['final_error_h']['replayed'] == pytest.approx(rows['final_error_h'][2], rel=1e-9)
    for row in outcome.values():
        if isinstance(row['stored'], float):
            assert row['replayed'] == pytest.approx(row['stored'], rel=1e-9, abs=1e-9)
        else:
            assert row['replayed'] == row['stored']
    assert figure.read_bytes()[:4] == b'\x89PNG'


def test_bad_sample_files_and_indices_are_one_line_errors(sample_file, tmp_path):
    corrupt = tmp_path / 'corrupt.parquet'
    corrupt.write_bytes(sample_file.read_bytes()[:-40])
    foreign = tmp_path / 'foreign.parquet'
    pq.write_table(pq.read_table(sample_file).replace_schema_metadata({}), foreign)
    cases = [
        (('--replay', '6', '--samples-file', sample_file), 'sample 6 is out of range'),
        (('--replay', '-1', '--samples-file', sample_file), 'sample -1 is out of range'),
        (('--replay', '0', '--samples-file', corrupt), 'not a readable Parquet file'),
        (('--replay', '0', '--samples-file', tmp_path / 'none.parquet'), 'no sample file'),
        (('--replay', '0', '--samples-file', foreign), 'not a Monte Carlo sample file'),
        (('--replay', '0'), '--replay needs the samples'),
    ]
    for args, fragment in cases:
        result = run_in_process('robust', 'montecarlo', *args)
        assert result.returncode == 2, (args, result.stderr)
        assert_one_line_error(result, fragment)
