"""``hsv tune``: JSON, gains file, table, plots, region overrides and one-line errors."""

import json

import pytest
from hsv_bringup.cli import main
from hsv_controller.gains import load_gains
from hsv_controller.loops import LAW

FAST = ['--preset', 'paper-published-outer']  # the outer loop held: the quickest cascade


def run_tune(capsys, *arguments):
    code = main(['tune', *arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    errors = [line for line in err.splitlines() if line.startswith('hsv: error:')]
    assert len(errors) == 1, err
    assert 'Traceback' not in err
    for fragment in fragments:
        assert fragment in errors[0], errors[0]


def test_json_and_gains_file(capsys, tmp_path):
    out = tmp_path / 'gains.yaml'
    code, stdout, stderr = run_tune(capsys, *FAST, '--json', '--out', str(out))
    assert code == 0
    document = json.loads(stdout)
    assert set(document['gains']) == set(LAW.gain_names)
    assert [s['stage'] for s in document['stages']] == ['k_a_alpha', 'k_a_q', 'pitch', 'outer']
    pitch = document['stages'][2]
    assert pitch['inside_region'] and pitch['region'] == {'alpha': -0.02, 'xi': 0.1, 'omega': 5.0}
    assert pitch['steps'] and {'interval', 'region', 'before', 'after'} <= set(pitch['steps'][0])
    assert document['gains']['kp_h'] == 0.001 and document['gains']['kd_v'] == 0.005
    loaded = load_gains(out)
    assert loaded.as_dict() == pytest.approx(document['gains'], rel=1e-15)
    assert 'hsv_controller' in out.read_text() and 'ros__parameters' in out.read_text()
    for stage in ('k_a_alpha', 'k_a_q', 'pitch', 'outer'):
        assert f'stage {stage}' in stderr


def test_table_beside_the_paper(capsys):
    code, stdout, _ = run_tune(capsys, *FAST)
    assert code == 0
    rows = {line.split()[0]: line.split() for line in stdout.splitlines() if line.strip()}
    assert rows['k_a_alpha'][2] == '4.0368' and rows['ki_theta'][2] == '13.162'
    assert abs(float(rows['k_a_alpha'][1]) - 4.0368) / 4.0368 < 0.01
    assert 'literal region (alpha 0.01, omega 10): k_a_alpha = 15.7' in stdout


def test_regions_file_and_flag_override_the_preset(capsys, tmp_path):
    regions = tmp_path / 'regions.yaml'
    regions.write_text('regions:\n  k_a_q: {alpha: -1.5, xi: 0.5, omega: 10}\n')
    code, stdout, _ = run_tune(
        capsys,
        *FAST,
        '--json',
        '--regions',
        str(regions),
        '--region',
        'pitch',
        'alpha=-0.015, omega=6',
    )
    assert code == 0
    stages = {s['stage']: s for s in json.loads(stdout)['stages']}
    assert stages['k_a_q']['region'] == {'alpha': -1.5, 'xi': 0.5, 'omega': 10.0}
    assert stages['pitch']['region'] == {'alpha': -0.015, 'omega': 6.0}
    assert all(stages[name]['inside_region'] for name in ('k_a_q', 'pitch'))


def test_plots_are_png_files(capsys, tmp_path):
    code, _, stderr = run_tune(capsys, *FAST, '--plot', str(tmp_path / 'plots'))
    assert code == 0
    pngs = sorted((tmp_path / 'plots').glob('*.png'))
    assert [p.name for p in pngs] == [
        'k_a_alpha_k_a_alpha.png',
        'k_a_q_k_a_q.png',
        'pitch_ki_theta.png',
        'pitch_kp_theta.png',
    ]
    assert all(p.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n' for p in pngs)
    assert 'plot ' in stderr


def test_infeasible_region_is_a_one_line_error(capsys):
    code, _, err = run_tune(capsys, *FAST, '--region', 'k_a_alpha', 'alpha=-5')
    assert_one_line_error(code, err, 'stage k_a_alpha', 'Re(s) < -5', 'infeasible')


def test_a_region_without_a_disk_that_lets_the_gains_run_away(capsys):
    code, _, err = run_tune(capsys, *FAST, '--region', 'pitch', 'alpha=-0.015')
    assert_one_line_error(code, err, 'stage pitch', 'out of bounds', 'add a disk')


@pytest.mark.parametrize(
    ('stage', 'text', 'fragment'),
    [
        ('pitch', 'xi=0', 'xi'),
        ('pitch', 'xi=1.2', 'xi'),
        ('outer', 'omega=-1', 'omega'),
        ('outer', 'omega=0', 'omega'),
        ('k_a_q', 'alpha=nan', 'alpha'),
        ('k_a_q', 'alpha=inf', 'alpha'),
        ('k_a_q', 'zeta=0.3', 'zeta'),
        ('k_a_q', '', 'empty'),
        ('velocity', 'alpha=-1', 'unknown stage'),
    ],
)
def test_invalid_regions_are_rejected(capsys, stage, text, fragment):
    code, _, err = run_tune(capsys, *FAST, '--region', stage, text)
    assert_one_line_error(code, err, fragment)


def test_bad_regions_files(capsys, tmp_path):
    code, _, err = run_tune(capsys, '--regions', str(tmp_path / 'missing.yaml'))
    assert_one_line_error(code, err, 'cannot read regions file')
    broken = tmp_path / 'broken.yaml'
    broken.write_text('pitch: {alpha: [\n')
    code, _, err = run_tune(capsys, '--regions', str(broken))
    assert_one_line_error(code, err, 'not valid YAML')
    typo = tmp_path / 'typo.yaml'
    typo.write_text('pitch: {alpha: -0.02, omgea: 5}\n')
    code, _, err = run_tune(capsys, '--regions', str(typo))
    assert_one_line_error(code, err, 'stage pitch', 'omgea')


def test_live_prints_the_service_answer_or_fails_in_one_line(capsys, monkeypatch):
    from hsv_bringup.ros import live

    answer = {'gains': {'k_a_alpha': 4.0}, 'stages': []}
    monkeypatch.setattr(live, 'call_tune', lambda timeout, namespace='': (True, json.dumps(answer)))
    monkeypatch.setattr(live, 'controller_gains', lambda timeout, namespace='': {'k_a_alpha': 4.0})
    code, stdout, _ = run_tune(capsys, '--live', '--json')
    assert code == 0 and json.loads(stdout) == answer
    monkeypatch.setattr(live, 'controller_gains', lambda timeout, namespace='': {'k_a_alpha': 3.0})
    code, _, err = run_tune(capsys, '--live')
    assert_one_line_error(code, err, 'does not fly the tuned gains', 'k_a_alpha')
    failure = json.dumps({'error': 'stage pitch: region Re(s) < -2 is infeasible'})
    monkeypatch.setattr(live, 'call_tune', lambda timeout, namespace='': (False, failure))
    code, _, err = run_tune(capsys, '--live')
    assert_one_line_error(code, err, 'gm_tuner: stage pitch', 'infeasible')

    def unavailable(timeout, namespace=''):
        raise live.LiveError('service /gm_tuner/tune is not available (is gm_tuner running?)')

    monkeypatch.setattr(live, 'call_tune', unavailable)
    code, _, err = run_tune(capsys, '--live')
    assert_one_line_error(code, err, 'not available')
