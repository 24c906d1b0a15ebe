"""``hsv robust``: JSON against the library, figures, bad input, Ctrl-C (issue 13, item 6)."""

import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pyarrow.parquet as pq
import pytest
from cli import assert_one_line_error
from conftest import VENV_BIN
from gm_tuner.region import Region
from gm_tuner.robust import certificate as cert
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec
from gm_tuner.robust.multipliers import ClosedLoopFamily
from hsv_controller.gains import PAPER_GAINS
from test_simulation_cli import run_in_process

PNG_MAGIC = b'\x89PNG\r\n\x1a\n'
# A gains file of our own (the controller node's form): the paper's gains but Kp_h and Kd_V.
GAINS_FILE_TEXT = 'hsv_controller:\n  ros__parameters:\n    kp_h: 0.002\n    kd_v: 0.01\n'
FILE_GAINS = PAPER_GAINS.replace(kp_h=0.002, kd_v=0.01)


@pytest.fixture
def gains_file(tmp_path):
    path = tmp_path / 'gains.yaml'
    path.write_text(GAINS_FILE_TEXT)
    return path


def test_interval_json_is_the_library_certificate(tmp_path):
    figure = tmp_path / 'intervals.png'
    result = run_in_process(
        'robust', 'interval', '--multiplier', 'cm_delta_e_scale', '--multiplier', 'mass_scale',
        '--linearization', 'nominal-trim', '--scan', '2000', '--json', '--plot', figure,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    rows = {row['multiplier']: row for row in json.loads(result.stdout)['intervals']}
    family = ClosedLoopFamily(PAPER_GAINS)
    for name in ('cm_delta_e_scale', 'mass_scale'):
        library = cert.exact_interval(family, name, Region(alpha=0.0))
        assert rows[name]['interval'][0] == pytest.approx(library.lower.value, rel=1e-12)
        assert rows[name]['scan']['agrees']
    assert figure.read_bytes()[:8] == PNG_MAGIC


def test_interval_range_means_the_same_for_both_linearizations():
    """--range bounds the reported interval of either linearization: an end beyond it is the
    range's end (reason 'range'), never the exact method's infinity beside the Chebyshev
    search's cut."""
    low, high = 0.5, 2.0
    result = run_in_process(
        'robust', 'interval', '--multiplier', 'cl_scale', '--multiplier', 'mass_scale',
        '--range', low, high, '--scan', '0', '--json',
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout)['intervals']
    assert {row['linearization'] for row in rows} == {'nominal-trim', 'retrimmed'}
    family = ClosedLoopFamily(PAPER_GAINS)
    for row in rows:
        for end, bound in (('lower', low), ('upper', high)):
            assert low <= row[end]['value'] <= high, row
            if row[end]['reason'] == 'range':
                assert row[end]['value'] == bound
        if row['linearization'] == 'nominal-trim':
            exact = cert.exact_interval(family, row['multiplier'], Region(alpha=0.0))
            for end, bound in (('lower', low), ('upper', high)):
                value = getattr(exact, end).value
                inside = low <= value <= high
                assert row[end]['value'] == (value if inside else bound)


def test_domain_json_writes_infinity_only_where_no_boundary_exists():
    """A ray's boundary that lies at a multiplier <= 0 is its value, marked not physical;
    checked against the eigenvalues of the closed loop just before and beyond it."""
    from gm_tuner.robust.domain import joint_affine

    result = run_in_process('robust', 'domain', '--json')
    assert result.returncode == 0, result.stderr
    rays = json.loads(result.stdout)['rays']
    family = ClosedLoopFamily(PAPER_GAINS)
    A0, A1, A2 = joint_affine(family, 'cl_scale', 'cd_scale')
    region = Region(alpha=0.0)
    crossings = [ray for ray in rays if np.isfinite(ray['distance'])]
    for ray in crossings:  # a boundary found is written as the number it is
        assert all(np.isfinite(ray['boundary_point'])), ray
    beyond_physical = 0
    for ray in rays:
        if not np.isfinite(ray['distance']):
            assert ray['boundary_point'] is None  # no boundary along this ray
            continue
        point = ray['boundary_point']
        assert all(np.isfinite(point)), ray
        assert ray['physical'] == (min(point) > 0.0), ray
        beyond_physical += not ray['physical']
        # Linear multipliers: the point is (1, 1) + distance * direction itself.
        direction = np.array(ray['direction'])
        assert np.allclose(point, 1.0 + ray['distance'] * direction, rtol=1e-12)
        for scale, inside in ((1.0 - 1e-6, True), (1.0 + 1e-6, False)):
            k1, k2 = 1.0 + scale * ray['distance'] * direction
            poles = np.linalg.eigvals(A0 + k1 * A1 + k2 * A2)
            assert bool(region.contains(poles)) == inside, (ray, scale)
    assert beyond_physical, 'the paper gains have boundaries at cl_scale <= 0'


def test_domain_reports_the_box_verdicts(tmp_path):
    figure = tmp_path / 'domain.png'
    stable = run_in_process('robust', 'domain', '--json', '--plot', figure)
    assert stable.returncode == 0, stable.stderr
    assert json.loads(stable.stdout)['box_certified'] is True
    assert figure.read_bytes()[:8] == PNG_MAGIC
    performance = run_in_process('robust', 'domain', '--region', 'performance', '--json')
    document = json.loads(performance.stdout)
    # CL x1.28 already pushes the slow pair below 0.4 damping: the box is not inside.
    assert document['box_certified'] is False and document['box_edge_zeros']
    assert document['grid_agrees']


def test_interval_of_a_gains_file_ends_where_a_pole_crosses(gains_file):
    result = run_in_process(
        'robust', 'interval', '--gains', gains_file, '--multiplier', 'cm_delta_e_scale',
        '--linearization', 'nominal-trim', '--scan', '0', '--json',
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document['gains'] == FILE_GAINS.as_dict()
    (row,) = document['intervals']
    low = row['interval'][0]
    # Dense eigenvalues of the closed loop with the file's gains: stable just above the lower
    # end, unstable just below it (the guardian map's zero, read another way).
    family = ClosedLoopFamily(FILE_GAINS)
    assert np.max(family.eigenvalues({'cm_delta_e_scale': low * 1.001}).real) < 0.0
    assert np.max(family.eigenvalues({'cm_delta_e_scale': low * 0.999}).real) > 0.0
    # The file's gains are not the paper's: the paper's interval ends elsewhere.
    paper = cert.exact_interval(
        ClosedLoopFamily(PAPER_GAINS), 'cm_delta_e_scale', Region(alpha=0.0)
    )
    assert abs(paper.lower.value - low) > 1e-3


def _inside_outer_region(poles):
    """The tuner's outer region as docs/tuning.md states it: Re s < -0.01, damping > 0.4,
    |s| < 6, written out here on the eigenvalues."""
    return all(p.real < -0.01 and -p.real / abs(p) > 0.4 and abs(p) < 6.0 for p in poles)


def test_domain_certifies_the_box_it_is_given(gains_file):
    small = (0.97, 1.03, 0.98, 1.02)
    result = run_in_process(
        'robust', 'domain', '--gains', gains_file, '--region', 'performance',
        '--box', *small, '--json',
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document['box'] == [[0.97, 1.03], [0.98, 1.02]]
    family = ClosedLoopFamily(FILE_GAINS)
    grid = [
        {'cl_scale': cl, 'cd_scale': cd}
        for cl in np.linspace(small[0], small[1], 4)
        for cd in np.linspace(small[2], small[3], 4)
    ]
    assert all(_inside_outer_region(family.eigenvalues(values)) for values in grid)
    assert document['box_certified'] is True
    # The default box, +-50 %, holds CL x 1.5, where a pole has left the outer region.
    assert not _inside_outer_region(family.eigenvalues({'cl_scale': 1.5, 'cd_scale': 1.0}))
    default = run_in_process('robust', 'domain', '--gains', gains_file, '--region',
                             'performance', '--json')  # fmt: skip
    assert json.loads(default.stdout)['box_certified'] is False


def test_montecarlo_options_reach_the_engine_and_a_cluster_agrees(gains_file, tmp_path):
    figure = tmp_path / 'mc.png'
    result = run_in_process(
        'robust', 'montecarlo', '--gains', gains_file, '--multipliers', 'cl_scale',
        '--distribution', 'normal', '--spread', '0.3', '--seed', '7', '--samples', '2',
        '--batch-size', '1', '--workers', '2', '--json', '--plot', figure,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads(result.stdout)
    assert document['sampling'] == {
        'multipliers': ['cl_scale'],
        'distribution': 'normal',
        'spread': 0.3,
        'samples': 2,
        'seed': 7,
    }
    assert document['gains'] == FILE_GAINS.as_dict()
    assert document['engine'] == 'dask local cluster, 2 worker(s)'
    # The same samples in this process, one batch: outcomes depend only on the sample.
    alone = run_montecarlo(SamplingSpec(('cl_scale',), 'normal', 0.3, 2, 7), FILE_GAINS)
    assert document['summary'] == json.loads(json.dumps(alone.summary))
    assert figure.read_bytes()[:8] == PNG_MAGIC
    text = run_in_process('robust', 'montecarlo', '--samples', '1', '--multipliers', 'cl_scale')
    assert text.returncode == 0 and 'Monte Carlo, paper gains, uniform' in text.stdout
    with pytest.raises(json.JSONDecodeError):
        json.loads(text.stdout)


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('interval', '--gains', 'no-such-gains.yaml'), 'cannot read gains file'),
        (('domain', '--gains', 'no-such-gains.yaml'), 'cannot read gains file'),
        (('montecarlo', '--gains', 'no-such-gains.yaml'), 'cannot read gains file'),
        (('domain', '--box', '1.5', '0.5', '0.5', '1.5'), 'empty or inverted'),
        (('domain', '--box', '0.5', '1.5', '0.2', '0.9'), 'contain the nominal value 1'),
        (('domain', '--box', 'nan', '1.5', '0.5', '1.5'), "--box: 'nan' is not a finite number"),
        (('montecarlo', '--distribution', 'cauchy'), 'invalid choice'),
        (('montecarlo', '--seed', '1.5'), "--seed: '1.5' is not a whole number"),
        (('montecarlo', '--workers', '0'), 'must be in [1, 256], not 0'),
        (('montecarlo', '--plot', '/no-such-dir-hsv/mc.png'), 'does not exist'),
        (('montecarlo', '--out', '/no-such-dir-hsv/mc.json'), 'does not exist'),
        (('montecarlo', '--json', '--plot', '.'), 'is a directory, not a file'),
        (('interval', '--plot', '/no-such-dir-hsv/i.png'), 'does not exist'),
        (('domain', '--plot', '/no-such-dir-hsv/d.png'), 'does not exist'),
        (('interval', '--multiplier', 'lift_scale'), 'unknown multiplier'),
        (('interval', '--range', '2', '0.5'), 'empty or inverted'),
        (('interval', '--range', '1.1', '2'), 'contain the nominal value 1'),
        (('interval', '--region', 'beta=3'), '--region'),
        (('domain', '--pair', 'cl_scale', 'cl_scale'), 'must differ'),
        (('montecarlo', '--samples', '0'), '--samples: must be in [1, 1000000] samples, not 0'),
        (('montecarlo', '--samples', '-5'), '--samples: must be in [1, 1000000]'),
        (('montecarlo', '--spread', 'nan'), '--spread: invalid finite number'),
        (('montecarlo', '--spread', 'inf'), '--spread: invalid finite number'),
        (('montecarlo', '--multipliers', 'cl_scale,drag'), 'unknown multiplier'),
        (('montecarlo', '--threshold', 'speed=3'), 'unknown threshold'),
        (('montecarlo', '--samples', '2', '--scheduler', 'tcp://127.0.0.1:9'), 'cannot reach'),
    ],
)
def test_bad_input_is_a_one_line_error_with_exit_2(args, fragment):
    result = run_in_process('robust', *args)
    assert result.returncode == 2
    assert_one_line_error(result, fragment)


def _progress_count(text):
    """The last 'done/total' count of the progress bar in ``text`` (0 before any)."""
    counts = re.findall(r'\] (\d+)/\d+', text)
    return int(counts[-1]) if counts else 0


def run_until_progress_then_signal(args, signum, wait_for=2, count=_progress_count):
    """Start ``hsv ARGS``, wait until ``count(stderr so far)`` (default: the progress bar's
    done count) reaches ``wait_for``, send ``signum``; (returncode, stdout, stderr, count when
    signalled). Bounded waits; killed in the end."""
    process = subprocess.Popen(
        [str(VENV_BIN / 'hsv'), *map(str, args)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ),
    )  # fmt: skip
    try:
        buffer = ''
        deadline = time.monotonic() + 400
        while count(buffer) < wait_for and time.monotonic() < deadline:
            character = process.stderr.read(1)
            if not character:
                break
            buffer += character
        seen = count(buffer)
        assert seen >= wait_for, buffer
        process.send_signal(signum)
        stdout, stderr = process.communicate(timeout=120)
        return process.returncode, stdout, buffer + stderr, seen
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


@pytest.mark.parametrize(
    ('signum', 'engine'),
    [(signal.SIGINT, ()), (signal.SIGTERM, ()), (signal.SIGTERM, ('--workers', '2'))],
    ids=['SIGINT-in-process', 'SIGTERM-in-process', 'SIGTERM-dask'],
)
def test_a_stop_keeps_every_finished_sample_and_exits_128_plus_the_signal(tmp_path, signum, engine):
    out = tmp_path / 'mc.json'
    returncode, stdout, stderr, seen = run_until_progress_then_signal(
        ('robust', 'montecarlo', '--samples', '40', '--batch-size', '2', '--out', out, *engine),
        signum,
    )
    assert returncode == 128 + signum, stderr
    document = json.loads(out.read_text())
    kept = document['finished_samples']
    assert document['partial'] is True
    assert seen <= kept < 40  # every sample the progress bar had counted, and not the rest
    assert document['summary']['samples'] == kept
    assert f'kept {kept} of 40 samples' in stderr
    assert pq.read_table(tmp_path / 'mc.parquet').num_rows == kept  # the kept samples' rows
    assert 'PARTIAL' in stdout
