"""``hsv simulate``: its JSON against the library, its files, and its errors."""

import contextlib
import io
import json
import math
import subprocess

import numpy as np
import pytest
from cli import assert_one_line_error, run_hsv
from hsv_bringup.cli import main
from hsv_controller.gains import PAPER_GAINS, save_gains


def run_in_process(*args):
    """``hsv ARGS`` in this process (no interpreter start-up), as a CompletedProcess."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:  # argparse's own errors
            code = exc.code
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def test_json_metrics_match_the_arrays(tmp_path):
    csv = tmp_path / 'run.csv'
    result = run_hsv('simulate', '--scenario', 'pitch-step', '--json', '--csv', csv, check=True)
    report = json.loads(result.stdout)
    theta = report['metrics']['theta']
    assert set(theta) >= {'overshoot_pct', 'settling_s', 'final_error'}
    assert report['completed'] and report['stopped'] is None
    table = np.genfromtxt(csv, delimiter=',', names=True)
    assert table['t'][-1] == pytest.approx(10.0)
    # Final error and overshoot recomputed from the CSV columns (independent of the metrics).
    error = table['theta'] - table['theta_ref']
    assert theta['final_error'] == pytest.approx(error[-1], abs=1e-9)
    step = math.radians(2.0)
    after = table['t'] >= 2.0
    overshoot = max(0.0, error[after].max()) / step * 100
    assert theta['overshoot_pct'] == pytest.approx(overshoot, rel=1e-6)


def test_text_summary_and_plot(tmp_path):
    plot = tmp_path / 'run.png'
    out = run_hsv('simulate', '--duration', '20', '--plot', plot, check=True).stdout
    assert 'overshoot' in out and 'h (m)' in out and 'V (m/s)' in out
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_gains_file_is_used(tmp_path):
    path = tmp_path / 'gains.yaml'
    save_gains(path, PAPER_GAINS.replace(kp_theta=2.0))
    args = ('simulate', '--scenario', 'pitch-step', '--json', '--duration', '4')
    report = json.loads(run_in_process(*args, '--gains', path).stdout)
    assert report['gains']['kp_theta'] == 2.0
    paper = json.loads(run_in_process(*args).stdout)
    assert report['metrics']['theta'] != paper['metrics']['theta']


def test_diverging_run_reports_when_and_why(tmp_path):
    path = tmp_path / 'wrong.yaml'
    save_gains(path, PAPER_GAINS.replace(k_a_alpha=-4.0, kp_theta=-3.9))
    result = run_hsv('simulate', '--gains', path, '--json')
    assert result.returncode == 1
    report = json.loads(result.stdout)
    assert not report['completed']
    assert 0 < report['stopped']['time'] < 100 and 'envelope' in report['stopped']['reason']
    text = run_in_process('simulate', '--gains', path)
    assert text.returncode == 1 and 'STOPPED at t =' in text.stdout


@pytest.mark.parametrize(
    ('args', 'fragment'),
    [
        (('--scenario', 'barrel-roll'), 'unknown scenario'),
        (('--gains', 'no/such/gains.yaml'), 'cannot read gains file'),
        (('--duration', '-5'), '--duration'),
        (('--duration', 'nan'), '--duration'),
        (('--cl-scale', 'nan'), 'finite'),
        (('--cd-scale', 'inf'), 'finite'),
    ],
)
def test_bad_input_gives_one_line_error(args, fragment):
    assert_one_line_error(run_in_process('simulate', *args), fragment)


@pytest.mark.parametrize(
    ('text', 'fragment'),
    [
        ('hsv_controller: {ros__parameters: {kp_theta: [1, 2', 'not valid YAML'),
        ('- just\n- a list\n', 'not a ROS 2 parameter file'),
        ('hsv_controller: {ros__parameters: {kp_theta: .nan}}\n', 'finite'),
        ('hsv_controller: {ros__parameters: {speed: 3}}\n', 'sets none of the gains'),
    ],
)
def test_bad_gains_file_gives_one_line_error(tmp_path, text, fragment):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    assert_one_line_error(run_in_process('simulate', '--gains', path), fragment)
