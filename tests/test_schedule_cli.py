"""``hsv schedule`` on the engine: identical on Dask, and a stop keeps the finished syntheses."""

import json
import signal
import subprocess

import pytest
from cli import run_hsv
from conftest import VENV_BIN

GRID = ('--speeds', 4300, 4700, 200, '--altitudes', 33000, 34000, 500, '--rounds', 0)


def test_dask_workers_give_the_serial_schedule(tmp_path):
    serial, dask = tmp_path / 'serial', tmp_path / 'dask'
    printed = run_hsv('schedule', *GRID, '--certify', '--out', serial, check=True).stdout
    run_hsv('schedule', *GRID, '--certify', '--workers', 2, '--out', dask, check=True)
    assert (serial / 'schedule.yaml').read_text() == (dask / 'schedule.yaml').read_text()
    first, second = (json.loads((d / 'schedule.json').read_text()) for d in (serial, dask))
    assert [d['gains'] for d in first['designs']] == [d['gains'] for d in second['designs']]
    # The certificate of every cell, mapped on the same engine, is the serial one too.
    cells = [[c['pieces'] for c in r['certificate']['cells']] for r in (first, second)]
    assert cells[0] == cells[1] and len(cells[0]) == (len(first['breakpoints']['speeds']) - 1) * (
        len(first['breakpoints']['altitudes']) - 1
    )
    fraction = first['certificate']['certified_fraction_of_trimmed_area']
    assert f'certified between the nodes: {fraction:.1%}' in printed


def test_dask_workers_give_the_serial_locally_refined_schedule(tmp_path):
    """A grid across the strip where the designs change steeply: the local refinement adds
    mesh nodes, and on two Dask workers the same ones with the same gains and regions."""
    grid = ('--speeds', 4250, 4750, 250, '--altitudes', 33500, 34500, 500, '--mesh-rounds', 1)
    serial, dask = tmp_path / 'serial', tmp_path / 'dask'
    printed = run_hsv('schedule', *grid, '--out', serial, check=True).stdout
    run_hsv('schedule', *grid, '--workers', 2, '--out', dask, check=True)
    report = json.loads((serial / 'schedule.json').read_text())
    assert report['mesh_nodes'] > 0 and report['mesh_rounds'][0]['nodes_added'] > 0
    assert f'mesh: {report["mesh_nodes"]} nodes' in printed
    for name in ('schedule.yaml', 'schedule_regions.json'):
        assert (serial / name).read_text() == (dask / name).read_text(), name


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_a_stop_keeps_the_finished_syntheses_and_exits_128_plus_the_signal(tmp_path, signum):
    out = tmp_path / 'stopped'
    grid = ('--speeds', 3000, 6000, 250, '--altitudes', 30000, 40000, 1000)
    process = subprocess.Popen(
        [str(VENV_BIN / 'hsv'), 'schedule', *map(str, grid), '--out', str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        seen = 0
        for line in process.stderr:
            if line.startswith('hsv: synthesis '):
                seen = int(line.split()[2])
                if seen >= 2:
                    break
        process.send_signal(signum)
        _, rest = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 128 + signum, rest
    document = json.loads((out / 'schedule.json').read_text())
    assert document['interrupted'] is True
    kept = len(document['designs'])
    assert kept >= seen and f'kept {kept} finished syntheses' in rest
    assert all(d['gains'] is not None for d in document['designs'][:seen])
    assert not (out / 'schedule.yaml').exists()
