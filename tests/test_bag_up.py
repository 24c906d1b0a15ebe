"""``hsv up --record DIR``: the bag of a lockstep run through the real nodes, and its plots."""

import numpy as np
from bag_helpers import read_independently, stamp_ns
from cli import run_hsv
from hsv_bringup.cli import main as cli_main

DURATION = 1.0
PNG = b'\x89PNG\r\n\x1a\n'


def test_hsv_up_records_a_complete_bag_that_matches_the_run(ros_env, tmp_path, capsys):
    bag, csv = tmp_path / 'run', tmp_path / 'run.csv'
    result = run_hsv(
        'up',
        '--scenario',
        'pitch-step',
        '--duration',
        DURATION,
        '--record',
        bag,
        '--csv',
        csv,
        env=ros_env,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr + result.stdout
    trajectory = np.loadtxt(csv, delimiter=',', skiprows=1)
    assert trajectory[-1, 0] == DURATION

    messages = read_independently(bag)  # every message decodes in an independent reader
    states = {}
    for topic, log_time, msg in messages:
        if topic == '/hsv/state':
            assert stamp_ns(msg.header.stamp) == log_time
            states[log_time] = list(msg.position)
    # The recorded states are exactly the run's, every one of them: the launcher starts the
    # run only once the recorder reports it has matched every publisher.
    rows = {round(t * 1e9): list(row) for t, *row in trajectory[:, :8]}
    assert sorted(states) == sorted(rows)
    assert all(states[t] == rows[t] for t in states)
    stamps = sorted(states)
    assert stamps[-1] == round(DURATION * 1e9)
    # Every state is answered, and every answer is in the bag.
    answered = sorted({t for topic, t, _ in messages if topic == '/hsv/actuators'})
    assert answered == stamps

    assert cli_main(['bag', 'info', str(bag)]) == 0
    assert 'clean' in capsys.readouterr().out
    assert cli_main(['plot', str(bag), '--out', str(tmp_path / 'figures')]) == 0
    for name in ('flight', 'h', 'V', 'theta', 'alpha', 'delta_e', 'beta_c'):
        assert (tmp_path / 'figures' / f'{name}.png').read_bytes()[:8] == PNG
