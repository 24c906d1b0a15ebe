"""The Monte Carlo split into batches and run in-process or on a Dask cluster (issue 13, 5).

Why Dask distributed: pure pip (no daemon, no compiled extension of its own), a local
cluster of worker processes in one call (``LocalCluster``), the same client for a running
scheduler (``Client(address)``), futures with ``as_completed`` for progress and ``cancel``
for Ctrl-C; our batches are plain NumPy work, which needs nothing of Ray's actor model.

The samples are drawn once, in order, by the driver (:meth:`.montecarlo.SamplingSpec.draw`)
and cut into contiguous batches; each batch runs :func:`.montecarlo.run_samples` and its
outcomes are put back by sample index. A sample's outcome depends only on the sample (the
batch simulator treats every sample element-wise), so one process, two workers or any
batch size give identical results for the same seed.
"""

import dataclasses
import math
import time

import numpy as np

from .montecarlo import SamplingSpec, check_thresholds, run_samples, summarize

DEFAULT_BATCH = 500
CONNECT_TIMEOUT = 5.0  # s, to reach a running scheduler


class EngineError(RuntimeError):
    """The engine cannot run: unreachable scheduler, worker failure."""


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

    @property
    def summary(self):
        return summarize(self.outcomes, self.finished)

    def as_dict(self):
        return {
            'sampling': self.spec.as_dict(),
            'gains': self.gains,
            'scenario': self.scenario,
            'thresholds': self.thresholds,
            'partial': self.partial,
            'finished_samples': int(self.finished.sum()),
            'seconds': self.seconds,
            'engine': self.engine,
            'summary': self.summary,
        }


def batches(count, size):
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


def run_montecarlo(
    spec,
    gains,
    scenario='altitude-velocity',
    thresholds=None,
    batch_size=DEFAULT_BATCH,
    workers=None,
    scheduler=None,
    progress=None,
    duration=None,
):
    """Run the Monte Carlo of ``spec`` with ``gains`` (Gains); see the module doc.

    workers: start a local Dask cluster of that many single-threaded worker processes;
    scheduler: address of a running Dask scheduler; neither: run in this process.
    progress(done, total): called after each batch. Ctrl-C (KeyboardInterrupt) stops the
    run and returns what finished, with ``partial`` set. ``duration`` (s) shortens the
    scenario (tests).
    """
    started = time.perf_counter()
    values = spec.draw()
    gain_map = gains.as_dict()
    ranges = batches(spec.samples, batch_size)
    arguments = [
        (values[a:b], spec.multipliers, gain_map, scenario, thresholds, a, duration)
        for a, b in ranges
    ]
    outcomes, finished = None, np.zeros(spec.samples, dtype=bool)
    partial = False

    def store(result):
        nonlocal outcomes
        if outcomes is None:
            outcomes = _empty_outcomes(result, spec.samples)
        index = result['index']
        for key, array in result.items():
            outcomes[key][index] = array
        finished[index] = True
        if progress is not None:
            progress(int(finished.sum()), spec.samples)

    if workers is None and scheduler is None:
        engine = 'in-process'
        try:
            for args in arguments:
                store(run_samples(*args))
        except KeyboardInterrupt:
            partial = True
    else:
        engine, partial = _run_on_dask(arguments, workers, scheduler, store)
    if outcomes is None:  # interrupted before the first batch
        outcomes = _empty_outcomes(
            run_samples(values[:1], *arguments[0][1:5], 0, duration), spec.samples
        )
    return MonteCarloResult(
        spec=spec,
        gains=gain_map,
        scenario=scenario,
        duration=duration,
        thresholds=check_thresholds(thresholds),
        values=values,
        outcomes=outcomes,
        finished=finished,
        partial=partial or not bool(finished.all()),
        seconds=time.perf_counter() - started,
        engine=engine,
    )


def _run_on_dask(arguments, workers, scheduler, store):
    """Submit every batch to Dask, store results as they complete; (engine, interrupted)."""
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if scheduler is not None:
            try:
                client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError) as exc:
                raise EngineError(
                    f'cannot reach the Dask scheduler at {scheduler}: {exc}'
                ) from None
            engine = f'dask scheduler {scheduler}'
        else:
            if isinstance(workers, bool) or not isinstance(workers, int) or workers <= 0:
                raise EngineError(f'--workers must be a positive integer, not {workers!r}')
            cluster = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                silence_logs=50,
            )
            client = Client(cluster)
            engine = f'dask local cluster, {workers} worker(s)'
    except EngineError:
        raise
    except Exception as exc:  # any failure to start is a one-line error
        raise EngineError(f'cannot start the Dask cluster: {exc}') from None
    futures = [client.submit(run_samples, *args, pure=False) for args in arguments]
    interrupted = False
    try:
        for future in as_completed(futures):
            store(future.result())
    except KeyboardInterrupt:
        interrupted = True
        client.cancel(futures)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return engine, interrupted


def seconds_per_sample(result):
    return result.seconds / max(1, int(result.finished.sum())) if result.seconds else math.nan
