"""``hsv report``: the paper's numbers beside ours, every figure, progress on stderr.

Runs in this process with the scenarios shortened to 10 s (the report's content does not
depend on the length, and the full-length runs are checked in test_simulation_scenarios).
"""

import re

import published
import pytest
from hsv_bringup import report, report_scheduling, robust_report
from hsv_bringup.cli import main
from hsv_controller.loops import LAW
from hsv_controller.scenarios import SCENARIOS

PNG = b'\x89PNG\r\n\x1a\n'


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp('report')
    short = {name: s.with_duration(10.0) for name, s in SCENARIOS.items()}
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(report, 'SCENARIOS', short)
        # A small envelope: the scheduling section's content, not its size, is tested here.
        grid = {'speeds': (4300.0, 4700.0, 200.0), 'altitudes': (33000.0, 34000.0, 500.0)}
        patch.setattr(report_scheduling, 'GRID', grid)
        # A few short Monte Carlo runs: the section's layout, not its statistics.
        patch.setattr(robust_report, 'MONTE_CARLO_SAMPLES', 4)
        patch.setattr(robust_report, 'MONTE_CARLO_DURATION', 10.0)
        messages = []
        path = report.write_report(out, progress=messages.append)
    return out, path.read_text(), messages


def test_paper_numbers_stand_beside_ours(written):
    _, text, _ = written
    for number in ('2.845', '-0.564', '0.217', '-0.737', '0.623', '-3.37', '-0.02'):
        assert number in text
    for name in LAW.gain_names:
        row = re.search(rf'^\| {name} \| ([^|]+) \|', text, re.MULTILINE)
        assert row, name
        assert float(row.group(1)) == pytest.approx(published.GAINS[name], rel=1e-12)


def test_every_scenario_and_corner_has_metrics(written):
    _, text, _ = written
    assert '| pitch-step | paper | 1 | 1 | theta (deg) |' in text
    for gains in ('paper', 'tuned-integral'):
        for cl, cd in report.CORNERS:
            assert f'| altitude-velocity | {gains} | {cl:g} | {cd:g} | h (m) |' in text


def test_figures_are_written_and_linked(written):
    out, text, _ = written
    names = re.findall(r'!\[[^]]*\]\(([^)]+)\)', text)
    assert {'fig6_pitch_step.png', 'fig9_robustness.png', 'pd_vs_integral.png'} <= set(names)
    assert {
        'envelope_schedule.png',
        'maneuver_tracking.png',
        'maneuver_margins.png',
        'maneuver_stability.png',
    } <= set(names)
    assert {'robust_domain_paper.png', 'robust_domain_tuned-integral.png'} <= set(names)
    assert len(names) == 11
    for name in names:
        assert (out / name).read_bytes()[:8] == PNG


def test_scheduling_section_states_the_must_show_numbers(written):
    _, text, _ = written
    section = text.split('## The envelope and gain scheduling', 1)[1].split('## Figures')[0]
    for fragment in (
        'guarded domain of the nominal design',
        'syntheses',
        'check grid | 5 x 5',
        'coverage',
        'envelope-transit',
        '| fixed |',
        '| scheduled |',
    ):
        assert fragment in section, fragment


def test_differences_are_listed(written):
    _, text, _ = written
    section = text.split('## Where and why we differ', 1)[1]
    assert section.count('\n- ') == len(report.DIFFERENCES)
    assert 'docs/paper_deviations.md' in section


def test_progress_counts_up_to_the_total(written):
    _, _, messages = written
    counters = [re.match(r'\[(\d+)/(\d+)\]', m).groups() for m in messages]
    assert [int(i) for i, _ in counters] == list(range(1, len(messages) + 1))
    assert all(int(total) == len(messages) for _, total in counters)


def test_unwritable_directory_is_a_one_line_error(tmp_path, capsys):
    blocker = tmp_path / 'file'
    blocker.write_text('')
    assert main(['report', '--out', str(blocker / 'sub')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('hsv: error: argument --out: cannot write into')


def test_robustness_section_states_the_claim_and_the_certificates(written):
    _, text, _ = written
    section = text.split('## Robustness over the model uncertainty', 1)[1].split('## Figures')[0]
    assert '50 % errors in CL and CD' in section
    for gains in robust_report.GAIN_SETS:
        assert f'### {gains} gains' in section
    for name in ('cl_scale', 'cd_scale', 'mass_scale', 'density_scale'):
        assert section.count(f'| {name} |') == len(robust_report.GAIN_SETS)
    # The exact stability end of the elevator effectiveness, paper gains (CLI and tests agree).
    assert '| cm_delta_e_scale | (0.4632, inf) |' in section
    assert section.count('+-50 % CL-CD box: Re(s) < 0: certified inside') == 2
    assert section.count('| CL, CD uniform +-50 % | 4 |') == 2
