"""The engine of independent tasks: in-process, a local Dask cluster, a running scheduler."""

import math
import os
import signal

import pytest
from gm_tuner.robust.engine import EngineError, Interrupted, engine_name, map_ordered

ITEMS = list(range(1, 13))
SERIAL = [math.factorial(n) for n in ITEMS]  # the truth: a plain list comprehension


def test_in_process_and_a_two_worker_cluster_give_the_serial_results_in_order():
    seen = []
    assert map_ordered(math.factorial, ITEMS, progress=lambda d, t: seen.append((d, t))) == SERIAL
    assert seen == [(k, len(ITEMS)) for k in range(1, len(ITEMS) + 1)]
    arrived = {}
    clustered = map_ordered(
        math.factorial, ITEMS, workers=2, on_result=lambda i, r: arrived.setdefault(i, r)
    )
    assert clustered == SERIAL
    assert arrived == dict(enumerate(SERIAL))
    assert engine_name(2) == 'dask local cluster, 2 worker(s)'


def test_a_local_clusters_workers_run_one_blas_thread_without_malloc_trimming(monkeypatch):
    # Dask's nanny would set MALLOC_TRIM_THRESHOLD_=65536 in every worker (engine.WORKER_CONFIG).
    monkeypatch.delenv('MALLOC_TRIM_THRESHOLD_', raising=False)
    names = ['MALLOC_TRIM_THRESHOLD_', 'OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS']
    assert map_ordered(os.getenv, names, workers=2) == [None, '1', '1', '1']


def test_a_stop_raises_interrupted_with_the_finished_results_by_index():
    def stop_after_three(done, total):
        if done == 3:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted) as caught:
        map_ordered(math.factorial, ITEMS, progress=stop_after_three)
    assert caught.value.results == {0: 1, 1: 2, 2: 6}
    assert caught.value.total == len(ITEMS)
    assert caught.value.signum == signal.SIGINT and caught.value.exit_code == 130
    # A KeyboardInterrupt: a caller that does not look at the results still stops.
    assert isinstance(caught.value, KeyboardInterrupt)


def test_an_unreachable_scheduler_is_a_one_line_engine_error():
    with pytest.raises(
        EngineError, match='cannot reach the Dask scheduler at tcp://127.0.0.1:9'
    ) as caught:
        map_ordered(math.factorial, ITEMS, scheduler='tcp://127.0.0.1:9')
    assert '\n' not in str(caught.value)


def test_workers_and_scheduler_together_are_refused():
    with pytest.raises(EngineError, match='either workers or a scheduler'):
        map_ordered(math.factorial, ITEMS, workers=2, scheduler='tcp://127.0.0.1:9')
