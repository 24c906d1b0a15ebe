"""``hsv trim``: its JSON against the library and its errors."""

import json
import math

import numpy as np
import pytest
from cli import assert_one_line_error, run_hsv


def test_json_has_the_contract_keys_and_reproduces_the_paper():
    result = run_hsv('trim', '--velocity', '4500', '--altitude', '33500', '--json', check=True)
    report = json.loads(result.stdout)
    for key in (
        'alpha',
        'delta_e',
        'beta_c',
        'A5',
        'B5',
        'eigenvalues5',
        'A7',
        'B7',
        'eigenvalues7',
    ):
        assert key in report
    assert math.degrees(report['alpha']) == pytest.approx(2.845, abs=0.01)
    assert np.shape(report['A5']) == (5, 5) and np.shape(report['B7']) == (7, 2)
    # The eigenvalues printed are those of the matrices printed (a second reader's check).
    printed = np.sort_complex([complex(re, im) for re, im in report['eigenvalues7']])
    recomputed = np.sort_complex(np.linalg.eigvals(np.array(report['A7'])))
    assert np.allclose(printed, recomputed, atol=1e-12)


def test_table_shows_paper_values_side_by_side():
    out = run_hsv('trim', check=True).stdout
    assert '-0.737' in out and '0.623' in out and 'structural zero' in out
    assert 'rel. diff' in out


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('--altitude', '79000'), 'no level trim'),
        (('--velocity', '300'), '--velocity: must be in [1000, 8000] m/s'),
        (('--velocity', '-5'), '--velocity: must be in [1000, 8000] m/s'),
        (('--altitude', 'nan'), 'finite'),
        (('--velocity', 'inf'), 'finite'),
        (('--variant', 'warp'), 'unknown model variant'),
    ],
)
def test_bad_input_gives_one_line_error(args, fragment):
    assert_one_line_error(run_hsv('trim', *args), fragment)
