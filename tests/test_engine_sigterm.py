"""A real SIGTERM to a real process running the Monte Carlo from Python (a library caller,
not the CLI): the run stops, hands back the batches that finished, equal to an uninterrupted
run's, and leaves SIGTERM as it found it; a caller's own SIGTERM handler is left in charge."""

import json
import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec
from hsv_controller.gains import PAPER_GAINS

SPEC = SamplingSpec(('cl_scale', 'cd_scale', 'cm_delta_e_scale'), spread=0.6, samples=4, seed=7)
DURATION = 20.0  # s of flight per sample: enough to compare runs
BATCH = 2
HANG = 600.0  # s: a child that says nothing for this long hangs (a guard, not a margin)

# The child stops in its progress callback after the first batch until a SIGTERM arrives, so
# that the signal lands mid-run whatever the load (no race with the run's end).
CHILD = textwrap.dedent(
    f"""
    import json, signal, sys, time
    from gm_tuner.robust.engine import run_montecarlo
    from gm_tuner.robust.montecarlo import SamplingSpec
    from hsv_controller.gains import PAPER_GAINS

    caught = []
    if sys.argv[1] == 'own-handler':
        signal.signal(signal.SIGTERM, lambda signum, frame: caught.append(signum))

    def wait_for_the_signal():
        print('ready', flush=True)
        deadline = time.monotonic() + {HANG}
        while not caught and time.monotonic() < deadline:
            time.sleep(0.01)

    def progress(done, total):
        if done == {BATCH}:
            wait_for_the_signal()

    spec = SamplingSpec(
        ('cl_scale', 'cd_scale', 'cm_delta_e_scale'), spread=0.6, samples=4, seed=7
    )
    result = run_montecarlo(
        spec, PAPER_GAINS, batch_size={BATCH}, progress=progress, duration={DURATION}
    )
    print(json.dumps({{
        'partial': result.partial,
        'signum': result.signum,
        'finished': result.finished.tolist(),
        'outcomes': {{key: values.tolist() for key, values in result.outcomes.items()}},
        'sigterm_default': signal.getsignal(signal.SIGTERM) == signal.SIG_DFL,
        'caught': caught,
    }}), flush=True)
    if sys.argv[1] == 'library':
        wait_for_the_signal()  # the second SIGTERM: the default action ends the process
        sys.exit(3)
    """
)


def _read(stream, lines):
    """Every line of ``stream`` into ``lines``, then '' (the end)."""
    for line in stream:
        lines.put(line)
    lines.put('')


def _line(lines):
    """The child's next line of output, '' if it ended or said nothing for HANG s."""
    try:
        return lines.get(timeout=HANG).strip()
    except queue.Empty:
        return ''


def _run_child(mode):
    """(the child's result, its exit code): SIGTERM once the first batch finished, and in
    ``library`` mode once more after it answered."""
    process = subprocess.Popen(
        [sys.executable, '-c', CHILD, mode],
        stdout=subprocess.PIPE,
        text=True,
        env=dict(os.environ),
    )
    lines = queue.SimpleQueue()
    reader = threading.Thread(target=_read, args=(process.stdout, lines))
    reader.start()
    try:
        assert _line(lines) == 'ready'
        process.send_signal(signal.SIGTERM)
        answer = _line(lines)
        assert answer.startswith('{'), answer
        result = json.loads(answer)
        if mode == 'library':
            assert _line(lines) == 'ready'
            process.send_signal(signal.SIGTERM)
        return result, process.wait(timeout=HANG)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        reader.join()
        process.stdout.close()


@pytest.fixture(scope='module')
def uninterrupted():
    return run_montecarlo(SPEC, PAPER_GAINS, batch_size=BATCH, duration=DURATION)


def test_a_sigterm_stops_a_library_run_with_its_finished_batches(uninterrupted):
    result, code = _run_child('library')
    assert result['partial'] and result['signum'] == signal.SIGTERM
    assert result['finished'] == [True, True, False, False]
    for key, values in uninterrupted.outcomes.items():
        got = np.asarray(result['outcomes'][key], dtype=values.dtype)
        assert np.array_equal(got[:BATCH], values[:BATCH], equal_nan=True), key
        unfinished = got[BATCH:]
        if values.dtype == bool:
            assert not unfinished.any(), key
        elif values.dtype.kind == 'f':
            assert np.isnan(unfinished).all(), key
    # SIGTERM is the default again: the second one ends the process as a SIGTERM does.
    assert result['sigterm_default'] and result['caught'] == []
    assert code == -signal.SIGTERM


def test_a_callers_own_sigterm_handler_stays_in_charge(uninterrupted):
    result, code = _run_child('own-handler')
    assert result['caught'] == [signal.SIGTERM] and code == 0
    assert not result['partial'] and result['signum'] is None
    assert result['finished'] == [True] * SPEC.samples
    for key, values in uninterrupted.outcomes.items():
        got = np.asarray(result['outcomes'][key], dtype=values.dtype)
        assert np.array_equal(got, values, equal_nan=True), key
    assert not result['sigterm_default']
