"""Every Monte Carlo sample in a Parquet file, and the re-flight of one sample.

The file holds one row per finished sample: ``sample`` (its index in the seeded draw), one
column per sampled multiplier (the value, -), and every outcome of
:func:`.montecarlo.run_samples` (``unstable``, each requirement's metric in SI and its
``*_violation*`` flag, ``predicted_stable``). The run's description (sampling, gains,
scenario, duration, thresholds, the schedule's tables and the shaping) is in the file's
schema metadata under ``hsv_montecarlo``, so the file alone is enough to re-fly a sample.

Why Parquet (pyarrow): columnar and typed (booleans stay booleans, NaN stays NaN), read by
pandas, polars, DuckDB and Spark without our code; 3 000 samples take ~100 kB.

:func:`replay_sample` re-flies a sample with the scalar simulation
(:func:`hsv_controller.simulation.simulate`, the same closed loop as ``hsv simulate``) and
computes its outcome from the scalar run, independently of the batch simulator.
"""

import dataclasses
import json
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
from hsv_controller.gains import Gains
from hsv_controller.simulation import SimulationResult, run_metrics, simulate

from .montecarlo import (
    check_thresholds,
    default_thresholds,
    flown_schedule,
    flown_shaping,
    is_maneuver,
    load_scenario,
    loop_outcomes,
    tracking_outcomes,
)
from .multipliers import uncertainty

METADATA_KEY = b'hsv_montecarlo'
SAMPLE = 'sample'


class SampleFileError(ValueError):
    """A sample file that is missing, unreadable or not one of ours (one line)."""


@dataclasses.dataclass(frozen=True)
class SampleFile:
    """The rows of a sample file as arrays and the run's description (``meta``)."""

    path: str
    meta: dict
    columns: dict  # name -> (rows,) array

    @property
    def multipliers(self) -> tuple[str, ...]:
        return tuple(self.meta['sampling']['multipliers'])

    def row(self, sample: int) -> dict[str, Any]:
        """The column values of sample index ``sample``; SampleFileError if not in the file."""
        where = np.nonzero(self.columns[SAMPLE] == sample)[0]
        if where.size == 0:
            total = self.meta['sampling']['samples']
            if not 0 <= sample < total:
                raise SampleFileError(
                    f'sample {sample} is out of range: the run drew 0..{total - 1}'
                )
            raise SampleFileError(f'sample {sample} did not finish (the run was interrupted)')
        return {name: values[where[0]] for name, values in self.columns.items()}


def write_samples(result: Any, path: str | pathlib.Path) -> None:
    """Write the finished samples of a :class:`.engine.MonteCarloResult` to ``path``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = np.nonzero(result.finished)[0]
    columns = {SAMPLE: rows}
    for k, name in enumerate(result.spec.multipliers):
        columns[name] = result.values[rows, k]
    for key, values in result.outcomes.items():
        if key != 'index':
            columns[key] = values[rows]
    meta = {
        'sampling': result.spec.as_dict(),
        'gains': result.gains,
        'scenario': result.scenario,
        'duration': result.duration,
        'thresholds': result.thresholds,
        'partial': result.partial,
        'schedule': result.schedule,
        'shaping': result.shaping,
    }
    table = pa.table(columns).replace_schema_metadata({METADATA_KEY: json.dumps(meta)})
    pq.write_table(table, path)


def read_samples(path: str | pathlib.Path) -> SampleFile:
    """:class:`SampleFile` of ``path``; SampleFileError (one line) for a bad file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    name = pathlib.Path(path)
    if not name.is_file():
        raise SampleFileError(f'no sample file {path}')
    try:
        table = pq.read_table(name)
    except (OSError, pa.ArrowException) as exc:
        reason = str(exc).splitlines()[0].split('. ')[0]
        raise SampleFileError(f'{path} is not a readable Parquet file: {reason}') from None
    raw = (table.schema.metadata or {}).get(METADATA_KEY)
    try:
        meta = json.loads(raw or '')
        multipliers = meta['sampling']['multipliers']
        int(meta['sampling']['samples'])
        meta['gains'], meta['scenario']  # noqa: B018 - the keys a replay needs
    except (TypeError, ValueError, KeyError):
        raise SampleFileError(f'{path} is not a Monte Carlo sample file of hsv') from None
    missing = [c for c in (SAMPLE, *multipliers, 'unstable') if c not in table.column_names]
    if missing:
        raise SampleFileError(f'{path} lacks the column(s) {", ".join(missing)}')
    columns = {c: table.column(c).to_numpy(zero_copy_only=False) for c in table.column_names}
    return SampleFile(str(path), meta, columns)


def sample_scenario(meta: Mapping[str, Any]) -> Any:
    return load_scenario(meta['scenario'], meta.get('duration'))


def scalar_outcome(run: SimulationResult, thresholds: Mapping[str, float] | None) -> dict[str, Any]:
    """The outcome of a scalar run (SimulationResult), keyed as :func:`run_samples`'s."""
    thresholds = check_thresholds(thresholds, default_thresholds(run.scenario))
    period = run.controller.period
    limit_s = float(np.count_nonzero(run.limited.any(axis=1))) * period
    outcome = {
        'unstable': not run.completed,
        'stop_time': math.nan if run.completed or run.stop is None else run.stop.time,
        'limit_s': limit_s,
    }
    if is_maneuver(run.scenario):  # the largest error over the run, from its histories
        for loop in run.controller.law_definition.mode(run.scenario.mode).follows:
            largest = float(np.max(np.abs(run.measured(loop) - run.reference(loop))))
            outcome.update(tracking_outcomes(loop, largest, thresholds))
        return outcome
    outcome['limit_violation'] = limit_s > thresholds['limit_s']
    for loop, metric in run_metrics(run).items():
        settling = math.nan if metric.settling_s is None else metric.settling_s
        outcome.update(
            loop_outcomes(loop, settling, metric.overshoot_pct, metric.final_error, thresholds)
        )
    return outcome


def replay_sample(samples: SampleFile, sample: int) -> tuple[SimulationResult, dict[str, Any]]:
    """(SimulationResult, outcome) of sample index ``sample`` of a :class:`SampleFile`,
    re-flown by the scalar simulation."""
    row = samples.row(sample)
    values = {name: float(row[name]) for name in samples.multipliers}
    run = simulate(
        sample_scenario(samples.meta),
        gains=Gains(**samples.meta['gains']),
        uncertainty=uncertainty(values),
        schedule=flown_schedule(samples.meta.get('schedule')),
        shaping=flown_shaping(samples.meta.get('shaping')),
    )
    return run, scalar_outcome(run, samples.meta.get('thresholds'))
