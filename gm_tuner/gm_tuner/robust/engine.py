"""One engine for the numerics that split into independent tasks: in-process or on Dask.

:func:`map_ordered` runs ``function(item)`` for every item and returns the results in item
order: in this process (``workers=0``), on a local Dask cluster of N single-threaded worker
processes (``workers=N``) or on a running Dask scheduler (``scheduler='tcp://host:port'``).
A task's result depends only on its item, so every engine gives the same results as a serial
run. The Monte Carlo (:func:`run_montecarlo`) and the envelope map use it.

Why Dask distributed: pure pip (no daemon, no compiled extension of its own), a local
cluster of worker processes in one call (``LocalCluster``), the same client for a running
scheduler (``Client(address)``), futures for progress and ``cancel``; our tasks are plain
NumPy work, which needs nothing of Ray's actor model.

Failures: an unreachable scheduler is an :class:`EngineError` of one line; a worker that dies
has its tasks re-run by the scheduler on the others (Dask's own retry), and a task that has
killed ``distributed.scheduler.allowed-failures`` workers, or a scheduler left without any
worker for :data:`NO_WORKER_TIMEOUT` seconds, is an :class:`EngineError` that says how many
tasks are missing. A stop (Ctrl-C, SIGTERM: any KeyboardInterrupt) cancels the tasks still
queued and raises :class:`Interrupted`, which holds the results that finished, by index.

The Monte Carlo's samples are drawn once, in order, by the driver
(:meth:`.montecarlo.SamplingSpec.draw`) and cut into contiguous batches; each batch runs
:func:`.montecarlo.run_samples` and its outcomes are put back by sample index. A sample's
outcome depends only on the sample (the batch simulator treats every sample element-wise),
so one process, two workers or any batch size give identical results for the same seed.
"""

import contextlib
import dataclasses
import math
import signal
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any

import numpy as np
from hsv_controller.gains import Gains
from hsv_controller.reference_model import Shaping
from hsv_controller.schedule import Schedule

from ..defaults import DEFAULT_BATCH
from .montecarlo import (
    SamplingSpec,
    check_thresholds,
    default_thresholds,
    load_scenario,
    run_samples,
    summarize,
)

CONNECT_TIMEOUT = 5.0  # s, to reach a running scheduler
NO_WORKER_TIMEOUT = 30.0  # s a scheduler may stay without any worker before the run stops
POLL = 0.5  # s between checks of the cluster while waiting for results
CLOSE_TIMEOUT = 1.0  # s given to a local cluster to shut down (its nannies then kill)
# The environment of a local cluster's worker processes: one BLAS thread each, as Dask's
# nanny sets by default, but without its MALLOC_TRIM_THRESHOLD_=65536. That setting makes
# glibc hand the top of the heap back to the system as soon as 64 KiB are free, and the
# tasks here (thousands of small NumPy arrays made and freed per second) then refault it
# all the time (docs/cluster.md). The workers live as long as one command: nothing is
# gained by trimming.
WORKER_ENVIRON = {'OMP_NUM_THREADS': 1, 'MKL_NUM_THREADS': 1, 'OPENBLAS_NUM_THREADS': 1}
WORKER_CONFIG = {'distributed.nanny.pre-spawn-environ': WORKER_ENVIRON}


class EngineError(RuntimeError):
    """The engine cannot run: unreachable scheduler, worker failure."""


class Interrupted(KeyboardInterrupt):
    """The run was stopped (Ctrl-C, SIGTERM) before every task finished.

    results: {item index: result} of the tasks that finished; total: number of items;
    signum: the signal that stopped it (SIGINT for a plain KeyboardInterrupt). A
    KeyboardInterrupt, so that a caller that does not look at the results still stops.
    """

    def __init__(self, results: dict[int, Any], total: int, signum: int) -> None:
        super().__init__(f'stopped by {signal.Signals(signum).name}: {len(results)} of {total}')
        self.results, self.total, self.signum = results, total, signum

    @property
    def exit_code(self) -> int:
        """128 + the signal number, as a shell reports a job ended by that signal."""
        return 128 + self.signum


class _Terminated(KeyboardInterrupt):
    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def sigterm_raises() -> Iterator[None]:
    """SIGTERM raises in the main thread where nobody handles it (a library caller): so that
    the tasks are cancelled and the finished results handed back instead of lost."""
    default = (
        threading.current_thread() is threading.main_thread()
        and signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    )
    if not default:
        yield
        return

    def handler(signum, _frame):
        raise _Terminated(signum)

    signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def map_ordered(
    function: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    workers: int = 0,
    scheduler: str | None = None,
    progress: Callable[[int, int], object] | None = None,
    on_result: Callable[[int, Any], object] | None = None,
) -> list[Any]:
    """``[function(item) for item in items]``, in item order, on the engine chosen.

    Parameters
    ----------
    function : callable
        A module-level function (Dask pickles it by reference: every worker must import the
        same code).
    items : iterable
        The tasks' arguments, picklable.
    workers : int
        0: run in this process; N > 0: a local Dask cluster of N single-threaded processes.
    scheduler : str, optional
        Address of a running Dask scheduler ('tcp://host:port'); excludes ``workers``.
    progress : callable(done, total), optional
        Called in this process after each task finishes.
    on_result : callable(index, result), optional
        Called in this process with each result as it arrives (any order on Dask).

    Raises
    ------
    EngineError
        Unreachable scheduler, cluster that cannot start, tasks lost with their workers.
    Interrupted
        On Ctrl-C / SIGTERM, with the finished results by index.
    """
    items = list(items)
    results: dict[int, Any] = {}

    def store(index: int, result: Any) -> None:
        results[index] = result
        if on_result is not None:
            on_result(index, result)
        if progress is not None:
            progress(len(results), len(items))

    with sigterm_raises():
        try:
            if scheduler is None and not workers:
                for index, item in enumerate(items):
                    store(index, function(item))
            else:
                _map_on_dask(function, items, workers, scheduler, store)
        except KeyboardInterrupt as stop:
            signum = getattr(stop, 'signum', signal.SIGINT)
            raise Interrupted(dict(results), len(items), signum) from None
    return [results[index] for index in range(len(items))]


def engine_name(workers: int = 0, scheduler: str | None = None) -> str:
    """How :func:`map_ordered` runs with these arguments, for reports."""
    if scheduler is not None:
        return f'dask scheduler {scheduler}'
    if workers:
        return f'dask local cluster, {workers} worker(s)'
    return 'in-process'


def _connect(workers, scheduler):
    """(client, cluster or None) for a running scheduler or a new local cluster."""
    from dask.distributed import Client

    if scheduler is not None:
        if workers:
            raise EngineError('give either workers or a scheduler, not both')
        try:
            return Client(scheduler, timeout=CONNECT_TIMEOUT), None
        except (OSError, TimeoutError, ValueError) as exc:
            reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise EngineError(f'cannot reach the Dask scheduler at {scheduler}: {reason}') from None
    local = _local_cluster(workers)
    return Client(local), local


def _local_cluster(workers):
    import dask
    from dask.distributed import LocalCluster

    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise EngineError(f'workers must be a positive integer, not {workers!r}')
    try:
        with dask.config.set(WORKER_CONFIG):
            return LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=50,
            )
    except Exception as exc:  # any failure to start is a one-line error
        raise EngineError(f'cannot start the Dask cluster: {exc}') from None


@contextlib.contextmanager
def cluster(workers: int = 0, scheduler: str | None = None) -> Iterator[Any]:
    """The ``scheduler`` argument for several :func:`map_ordered` calls on one cluster:
    None (in-process) for neither, ``scheduler`` itself, or the address of a local cluster of
    ``workers`` processes started here and closed at the end of the block (one start-up for
    every call)."""
    if scheduler is not None or not workers:
        yield scheduler
        return
    local = _local_cluster(workers)
    try:
        yield local.scheduler_address
    finally:
        with contextlib.suppress(Exception):
            local.close(timeout=CLOSE_TIMEOUT)


def _map_on_dask(function, items, workers, scheduler, store):
    """Submit one task per item, store the results as they complete (see map_ordered)."""
    from dask.distributed import wait
    from distributed.scheduler import KilledWorker

    client, local = _connect(workers, scheduler)
    where = scheduler or 'the local cluster'
    # The function (often a partial holding a whole schedule: 0.6 MB) goes to the cluster
    # once, as the result of one task that the others depend on: submitted with every task,
    # the scheduler would unpickle it once per task (30 ms each) and each worker again.
    shared = client.submit(_held, function, pure=False)
    futures = [client.submit(_apply, shared, item, pure=False) for item in items]
    index_of = {future.key: index for index, future in enumerate(futures)}
    pending = set(futures)
    alone_since = None
    try:
        while pending:
            try:
                done, pending = wait(pending, timeout=POLL, return_when='FIRST_COMPLETED')
            except TimeoutError:
                done = set()
            for future in done:
                try:
                    result = future.result()
                except KilledWorker:
                    raise EngineError(
                        f'a task killed every worker that ran it on {where}: '
                        f'{len(pending) + 1} of {len(items)} tasks missing'
                    ) from None
                store(index_of[future.key], result)
            if done:
                alone_since = None
                continue
            if client.status != 'running':
                raise EngineError(
                    f'lost the Dask scheduler at {where}: '
                    f'{len(pending)} of {len(items)} tasks missing'
                )
            if _worker_count(client) == 0:
                alone_since = alone_since or time.monotonic()
                if time.monotonic() - alone_since > NO_WORKER_TIMEOUT:
                    raise EngineError(
                        f'no Dask worker on {where} for {NO_WORKER_TIMEOUT:g} s: '
                        f'{len(pending)} of {len(items)} tasks missing'
                    )
            else:
                alone_since = None
    except KeyboardInterrupt:
        _keep_finished(pending, index_of, store)
        raise
    finally:
        client.cancel([*pending, shared])
        # The results are stored: a close that times out (a loaded machine) loses nothing,
        # and must not turn a clean stop into a traceback.
        with contextlib.suppress(TimeoutError):
            client.close(timeout=CLOSE_TIMEOUT)
        if local is not None:
            with contextlib.suppress(Exception):
                local.close(timeout=CLOSE_TIMEOUT)


def _held(function: Callable[[Any], Any]) -> Callable[[Any], Any]:
    return function


def _apply(function: Callable[[Any], Any], item: Any) -> Any:
    return function(item)


def _worker_count(client):
    try:
        return len(client.scheduler_info(n_workers=-1).get('workers', {}))
    except TypeError:  # an older client without n_workers
        return len(client.scheduler_info().get('workers', {}))
    except Exception:  # a scheduler that does not answer has no worker for us
        return 0


def _keep_finished(
    pending: set[Any], index_of: Mapping[Any, int], store: Callable[[int, Any], None]
) -> None:
    """Store the results that finished while the stop arrived (no waiting for the others)."""
    for future in list(pending):
        if future.status == 'finished':
            with contextlib.suppress(Exception):
                store(index_of[future.key], future.result(timeout=1.0))
                pending.discard(future)


@dataclasses.dataclass(frozen=True)
class MonteCarloResult:
    """Outcomes of every finished sample, the summary, and whether the run was cut short."""

    spec: SamplingSpec
    gains: dict
    scenario: str
    duration: float | None  # s, None: the scenario's own
    thresholds: dict
    values: np.ndarray  # (samples, multipliers)
    outcomes: dict  # key -> (samples,) array; unfinished samples hold nan / False
    finished: np.ndarray  # (samples,) bool
    partial: bool
    seconds: float
    engine: str
    signum: int | None = None  # the signal that stopped the run, None: not stopped
    schedule: dict | None = None  # the schedule's parameters, None: the fixed gains
    shaping: dict | None = None  # the reference shaping's limits, None: unshaped

    @property
    def summary(self) -> dict[str, Any]:
        return summarize(self.outcomes, self.finished)

    def as_dict(self) -> dict[str, Any]:
        return {
            'sampling': self.spec.as_dict(),
            'gains': self.gains,
            'scenario': self.scenario,
            'scheduled': self.schedule is not None,
            'shaping': self.shaping,
            'thresholds': self.thresholds,
            'partial': self.partial,
            'finished_samples': int(self.finished.sum()),
            'seconds': self.seconds,
            'engine': self.engine,
            'summary': self.summary,
        }


def batches(count: int, size: int) -> list[tuple[int, int]]:
    """Contiguous (start, stop) index ranges of at most ``size`` samples."""
    if size <= 0:
        raise ValueError(f'batch size must be > 0, not {size}')
    return [(start, min(start + size, count)) for start in range(0, count, size)]


def _empty_outcomes(template, count):
    outcomes = {}
    for key, values in template.items():
        fill = False if values.dtype == bool else (-1 if values.dtype.kind == 'i' else np.nan)
        outcomes[key] = np.full(count, fill, dtype=values.dtype)
    return outcomes


def _run_batch(arguments):
    """One Monte Carlo task: :func:`.montecarlo.run_samples` of a batch (a worker runs it)."""
    return run_samples(*arguments)


def run_montecarlo(
    spec: SamplingSpec,
    gains: Gains,
    scenario: str = 'altitude-velocity',
    thresholds: Mapping[str, float] | None = None,
    batch_size: int = DEFAULT_BATCH,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int], object] | None = None,
    duration: float | None = None,
    schedule: Schedule | None = None,
    shaping: Shaping | None = None,
) -> 'MonteCarloResult':
    """Run the Monte Carlo of ``spec`` with ``gains`` (Gains); see the module doc.

    ``schedule`` (:class:`hsv_controller.schedule.Schedule`): the gains follow each sample's
    V and h; ``shaping`` (:class:`hsv_controller.reference_model.Shaping`): the references.

    workers: start a local Dask cluster of that many single-threaded worker processes;
    scheduler: address of a running Dask scheduler; neither: run in this process.
    progress(done, total): samples finished, after each batch. A stop (Ctrl-C, SIGTERM)
    returns what finished, with ``partial`` set and ``signum`` the signal. ``duration`` (s)
    shortens the scenario (tests).
    """
    started = time.perf_counter()
    values = spec.draw()
    gain_map = gains.as_dict()
    thresholds = check_thresholds(thresholds, default_thresholds(load_scenario(scenario)))
    schedule_map = None if schedule is None else schedule.as_parameters()
    shaping_map = None if shaping is None or not shaping.active else dict(shaping.limits)
    flown = (schedule_map, shaping_map)
    ranges = batches(spec.samples, batch_size)
    arguments = [
        (values[a:b], spec.multipliers, gain_map, scenario, thresholds, a, duration, *flown)
        for a, b in ranges
    ]
    finished = np.zeros(spec.samples, dtype=bool)
    signum = None

    def count(index: int, _result: Any) -> None:
        a, b = ranges[index]
        finished[a:b] = True
        if progress is not None:
            progress(int(finished.sum()), spec.samples)

    try:
        results = map_ordered(
            _run_batch, arguments, workers=workers or 0, scheduler=scheduler, on_result=count
        )
    except Interrupted as stop:
        results, signum = [stop.results[i] for i in sorted(stop.results)], stop.signum
    if not results:  # stopped before the first batch: the keys of one sample, all unfinished
        results = [run_samples(values[:1], *arguments[0][1:5], 0, duration, *flown)]
        finished[:] = False
    outcomes = _empty_outcomes(results[0], spec.samples)
    for result in results:
        for key, array in result.items():
            outcomes[key][result['index']] = array
    return MonteCarloResult(
        spec=spec,
        gains=gain_map,
        scenario=scenario,
        duration=duration,
        thresholds=thresholds,
        values=values,
        outcomes=outcomes,
        finished=finished,
        partial=signum is not None or not bool(finished.all()),
        seconds=time.perf_counter() - started,
        engine=engine_name(workers or 0, scheduler),
        signum=signum,
        schedule=schedule_map,
        shaping=shaping_map,
    )


def seconds_per_sample(result: 'MonteCarloResult') -> float:
    return result.seconds / max(1, int(result.finished.sum())) if result.seconds else math.nan
