"""``hsv robust montecarlo --scheduler`` against a real Dask cluster on the loopback: a
``dask scheduler`` and two ``dask worker`` processes of this venv, on ports of their own.
The result equals the in-process run's; a worker killed mid-run does not change it (Dask
re-runs the lost tasks on the other) and nothing hangs (every wait is bounded, every process
is killed in the end)."""

import json
import os
import signal
import socket
import subprocess
import time

import pyarrow.parquet as pq
import pytest
from conftest import VENV_BIN
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec
from hsv_controller.gains import PAPER_GAINS

SAMPLES, BATCH = 8, 2
ARGS = ('--samples', str(SAMPLES), '--batch-size', str(BATCH), '--seed', '11')
START_TIMEOUT = 180  # s for the cluster to come up on a loaded machine (a bound, not a margin)


def free_port():
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _start(*args):
    return subprocess.Popen(
        [str(VENV_BIN / 'dask'), *args],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,  # its own group: killed whole in the end
    )


def _kill(process):
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
    process.wait(timeout=30)


def _workers(address):
    from dask.distributed import Client

    with Client(address, timeout=30) as client:
        return len(client.scheduler_info(n_workers=-1)['workers'])


@pytest.fixture
def cluster():
    """(address, [worker processes]): a scheduler and two single-threaded workers."""
    port = free_port()
    address = f'tcp://127.0.0.1:{port}'
    processes = [_start('scheduler', '--host', '127.0.0.1', '--port', str(port), '--no-dashboard')]
    try:
        workers = [
            _start(
                'worker',
                address,
                '--host',
                '127.0.0.1',
                '--nthreads',
                '1',
                '--no-nanny',
                '--no-dashboard',
                '--death-timeout',
                '60',
            )  # fmt: skip
            for _ in range(2)
        ]
        processes += workers
        deadline = time.monotonic() + START_TIMEOUT
        while time.monotonic() < deadline:
            try:
                if _workers(address) == 2:
                    break
            except OSError:
                pass
            time.sleep(1.0)
        else:
            pytest.fail(f'the Dask cluster at {address} did not come up with two workers')
        yield address, workers
    finally:
        for process in reversed(processes):
            _kill(process)


@pytest.fixture(scope='module')
def local():
    """The truth: the same samples in this process."""
    spec = SamplingSpec(('cl_scale', 'cd_scale'), samples=SAMPLES, seed=11)
    return json.loads(json.dumps(run_montecarlo(spec, PAPER_GAINS, batch_size=BATCH).summary))


def _montecarlo(out, *engine):
    """The command line of the run, on ``engine`` (none: in the process)."""
    return [str(VENV_BIN / 'hsv'), 'robust', 'montecarlo', *ARGS, *engine, '--out', str(out)]


def _rows(path):
    table = pq.read_table(path).sort_by('sample').to_pydict()
    return {key: [None if v != v else v for v in values] for key, values in table.items()}


def test_a_run_on_a_scheduler_with_two_workers_equals_the_local_run(cluster, local, tmp_path):
    address, _ = cluster
    out = tmp_path / 'mc.json'
    result = subprocess.run(
        _montecarlo(out, '--scheduler', address),
        capture_output=True, text=True, timeout=900, check=False,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    document = json.loads(out.read_text())
    assert document['engine'] == f'dask scheduler {address}'
    assert document['summary'] == local
    alone = tmp_path / 'alone.json'
    subprocess.run(_montecarlo(alone), capture_output=True, timeout=900, check=True)
    assert _rows(tmp_path / 'mc.parquet') == _rows(tmp_path / 'alone.parquet')


def test_a_worker_killed_mid_run_changes_nothing(cluster, local, tmp_path):
    address, workers = cluster
    out = tmp_path / 'mc.json'
    process = subprocess.Popen(
        _montecarlo(out, '--scheduler', address),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        # After the first finished batch, one worker dies with whatever it was running.
        buffer = ''
        while f'{BATCH}/{SAMPLES}' not in buffer and process.poll() is None:
            buffer += process.stderr.read(1)
        _kill(workers[0])
        stdout, stderr = process.communicate(timeout=900)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()
    assert process.returncode == 0, buffer + stderr
    assert json.loads(out.read_text())['summary'] == local
    assert _workers(address) == 1  # the run finished on the one that was left
