"""The envelope map on the engine: the trim map's rows and the guarded domain's lines on a
local Dask cluster give exactly the serial result; a stop keeps every finished line."""

import functools
import json
import math
import signal

import numpy as np
import pytest
from cli import assert_one_line_error, run_hsv
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.guarded_domain import guarded_domain
from gm_tuner.presets import preset
from gm_tuner.robust.engine import cluster, map_ordered
from hsv_sim.trim_map import trim_map
from test_robust_cli import run_until_progress_then_signal

ELEVATOR = (math.radians(-20.0), math.radians(20.0))
CASCADE = preset('cascade')
# Across the trim boundary (no trim at 3000 m/s, 41 km) and through the nominal point.
SPEEDS, ALTITUDES = [3000.0, 4500.0, 6000.0], [33500.0, 41000.0]


def test_rows_and_lines_on_two_workers_equal_the_serial_run():
    gains = run_cascade(CASCADE, paper_linear_model()).gains
    serial_map = trim_map(SPEEDS, ALTITUDES, ELEVATOR)
    serial = guarded_domain(serial_map, gains, CASCADE)
    with cluster(workers=2) as address:
        mapper = functools.partial(map_ordered, scheduler=address)
        parallel_map = trim_map(SPEEDS, ALTITUDES, ELEVATOR, mapper=mapper)
        parallel = guarded_domain(parallel_map, gains, CASCADE, mapper=mapper)
    assert serial_map.counts()['trim'] < serial_map.status.size  # the boundary is in the grid
    assert json.dumps(parallel_map.as_dict()) == json.dumps(serial_map.as_dict())
    assert json.dumps(parallel.as_dict()) == json.dumps(serial.as_dict())
    assert np.array_equal(parallel.inside, serial.inside)


def test_a_stopped_envelope_keeps_its_finished_lines(tmp_path):
    out = tmp_path / 'env'
    grid = ('--speeds', '4000', '5000', '250', '--altitudes', '31000', '36000', '1000')
    returncode, _, stderr, seen = run_until_progress_then_signal(
        ('envelope', *grid, '--out', out, '--workers', '2'),
        signal.SIGTERM,
        wait_for=1,
        count=lambda text: text.count('hsv: line '),  # a guarded line finished
    )
    assert returncode == 128 + signal.SIGTERM, stderr
    report = json.loads((out / 'envelope.json').read_text())
    assert report['partial'] is True
    kept = len(report['finished'])
    assert report['phase'] == 'guarded-domain lines' and seen <= kept < 11  # 6 + 5 lines
    assert f'kept {kept} of 11 guarded-domain lines' in stderr
    assert report['envelope']['counts']['trim'] == 30  # the trim map, whole, with them
    # Each kept line is the whole run's line, whichever lines the workers finished first (at
    # 35 and 36 km no point of the line is guarded: their segments are empty).
    whole = tmp_path / 'whole'
    assert run_hsv('envelope', *grid, '--out', whole).returncode == 0
    domain = json.loads((whole / 'envelope.json').read_text())['guarded_domain']
    lines = {
        (line['axis'], line['fixed']): line
        for line in domain['lines_constant_h'] + domain['lines_constant_V']
    }
    for line in report['finished'].values():
        assert line == lines[(line['axis'], line['fixed'])]


@pytest.mark.parametrize('command', ['envelope', 'schedule'])
def test_an_unreachable_scheduler_is_a_one_line_error_and_nothing_is_written(command, tmp_path):
    out = tmp_path / 'out'
    result = run_hsv(
        command,
        '--speeds', '4400', '4600', '200', '--altitudes', '33000', '34000', '1000',
        '--scheduler', 'tcp://127.0.0.1:9',
        '--out', out,
    )  # fmt: skip
    assert result.returncode == 2
    assert_one_line_error(result, 'cannot reach')
    assert not (out / f'{command}.json').exists()
