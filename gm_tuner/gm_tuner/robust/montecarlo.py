"""Monte Carlo stochastic robustness of the nonlinear closed loop (issue 13, item 3).

Samples of the multipliers (uniform in a box or a normal law around 1, from a seed) are run
through the full nonlinear closed loop of a scenario by the batch simulator
(:func:`hsv_controller.batch.simulate_batch`: the discrete controller with its limits and
anti-windup, RK4, exactly as ``hsv simulate``). For each sample the outcome is:

- unstable: the run diverged or left the flight envelope before its end;
- a violation of each requirement, per stepped loop (defaults :data:`DEFAULT_THRESHOLDS`):
  2 % settling time above ``settling_s`` (or never settled), overshoot above
  ``overshoot_pct``, |final error| above ``final_error_h`` (m) / ``final_error_V`` (m/s),
  and time with any actuator limit active above ``limit_s`` (s); for a maneuver (a scenario
  with ramps, flown with fixed gains or a schedule, shaped or not) instead the largest
  error of each followed loop to its reference above ``max_error_h`` (m) / ``max_error_V``
  (m/s) (:data:`MANEUVER_THRESHOLDS`);
- the linear prediction: all poles of the nominal-trim linearization with the sample's
  multipliers (:class:`.multipliers.ClosedLoopFamily`) in the open left half plane (for a
  maneuver at its start, with the gains in force there).

Probabilities are reported with Clopper-Pearson (exact binomial) 95 % intervals: with 0
failures in n samples the upper bound is 1 - 0.025^(1/n), below 1e-3 from n = 3 688
(the one-sided 95 % bound 1 - 0.05^(1/n) from n = 2 995).

The samples are drawn all at once from ``numpy.random.default_rng(seed)`` in sample order,
so sample i is the same whatever the batches, and a batch's outcomes depend only on its
samples (:func:`run_samples` is what a worker runs).
"""

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import Gains
from hsv_controller.reference_model import Shaping
from hsv_controller.scenarios import Scenario
from hsv_controller.scenarios import scenario as named_scenario
from hsv_controller.schedule import Schedule
from scipy import stats

from hsv_sim import ranges

from ..defaults import DEFAULT_THRESHOLDS, DISTRIBUTIONS, MANEUVER_THRESHOLDS
from ..region import Region
from .multipliers import (
    ClosedLoopFamily,
    FlightCondition,
    MultiplierError,
    check_multiplier,
    uncertainty,
)

# A normal sample below this multiplier is redrawn (truncated normal): no k <= 0.
NORMAL_FLOOR = 0.05
CONFIDENCE = 0.95


@dataclasses.dataclass(frozen=True)
class SamplingSpec:
    """How the multipliers are drawn.

    multipliers: names (MULTIPLIER_NAMES) that vary, the others stay 1; distribution:
    'uniform' (k in [1 - spread, 1 + spread]) or 'normal' (k = 1 + spread z, truncated at
    NORMAL_FLOOR); spread: half width or standard deviation (-), finite, > 0; samples and
    seed: integers in the ranges ``samples`` and ``seed`` (hsv_sim.ranges).
    """

    multipliers: tuple
    distribution: str = 'uniform'
    spread: float = 0.5
    samples: int = 3000
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.multipliers:
            raise MultiplierError('no multiplier to sample')
        for name in self.multipliers:
            check_multiplier(name)
        if len(set(self.multipliers)) != len(self.multipliers):
            raise MultiplierError(f'a multiplier is named twice in {list(self.multipliers)}')
        if self.distribution not in DISTRIBUTIONS:
            raise MultiplierError(
                f'unknown distribution {self.distribution!r}; choose one of {list(DISTRIBUTIONS)}'
            )
        spread = self.spread
        if isinstance(spread, bool) or not isinstance(spread, int | float):
            raise MultiplierError(f'spread must be a number, not {spread!r}')
        if not math.isfinite(spread) or spread <= 0.0:
            raise MultiplierError(f'spread must be finite and > 0, not {spread}')
        if self.distribution == 'uniform' and spread >= 1.0:
            raise MultiplierError(f'a uniform spread must be < 1 (k > 0), not {spread}')
        for quantity in ('samples', 'seed'):
            value = getattr(self, quantity)
            if isinstance(value, bool) or not isinstance(value, int):
                raise MultiplierError(f'{quantity} must be an integer, not {value!r}')
            try:
                ranges.check(quantity, value)
            except ValueError as exc:
                raise MultiplierError(f'{exc} ({ranges.RANGES[quantity].why})') from None

    def draw(self) -> npt.NDArray[np.float64]:
        """(samples, len(multipliers)) array of multiplier values, in sample order."""
        rng = np.random.default_rng(self.seed)
        shape = (self.samples, len(self.multipliers))
        if self.distribution == 'uniform':
            return rng.uniform(1.0 - self.spread, 1.0 + self.spread, shape)
        low = (NORMAL_FLOOR - 1.0) / self.spread
        z = stats.truncnorm.rvs(low, np.inf, size=shape, random_state=rng)
        return 1.0 + self.spread * z

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def clopper_pearson(
    failures: int, trials: int, confidence: float = CONFIDENCE
) -> tuple[float, float]:
    """Exact two-sided binomial interval (lo, hi) for a probability, failures of trials."""
    if trials <= 0:
        return (0.0, 1.0)
    tail = 0.5 * (1.0 - confidence)
    low = 0.0 if failures == 0 else float(stats.beta.ppf(tail, failures, trials - failures + 1))
    high = (
        1.0
        if failures == trials
        else float(stats.beta.ppf(1 - tail, failures + 1, trials - failures))
    )
    return (low, high)


def is_maneuver(scenario: Scenario) -> bool:
    """True for a scenario with ramps (a maneuver): judged by its tracking errors."""
    return any(step.rate for step in scenario.steps)


def default_thresholds(scenario: Scenario) -> dict[str, float]:
    """The requirement thresholds of ``scenario``: a maneuver's or the step scenario's."""
    return MANEUVER_THRESHOLDS if is_maneuver(scenario) else DEFAULT_THRESHOLDS


def check_thresholds(
    thresholds: Mapping[str, float] | None, defaults: Mapping[str, float] = DEFAULT_THRESHOLDS
) -> dict[str, float]:
    """``defaults`` updated with ``thresholds``; MultiplierError for a bad one."""
    merged = dict(defaults)
    for name, value in (thresholds or {}).items():
        if name not in defaults:
            raise MultiplierError(f'unknown threshold {name!r}; choose from {", ".join(defaults)}')
        if not (math.isfinite(value) and value >= 0.0):
            raise MultiplierError(f'threshold {name} must be finite and >= 0, not {value}')
        merged[name] = float(value)
    return merged


def load_scenario(scenario_name: str, duration: float | None = None) -> Scenario:
    """The scenario (a name or a maneuver file), shortened to ``duration`` s if given."""
    scenario = named_scenario(scenario_name)
    return scenario if duration is None else scenario.with_duration(duration)


def run_samples(
    values: npt.NDArray[np.float64],
    multipliers: tuple[str, ...],
    gains: Any,  # a Mapping[str, float], rebound below to its Gains
    scenario_name: str,
    thresholds: Mapping[str, float] | None = None,
    start: int = 0,
    duration: float | None = None,
    schedule: Any = None,  # Schedule.as_parameters or None, rebound below to its Schedule
    shaping: Any = None,  # a Shaping's limits or None, rebound below to its Shaping
) -> dict[str, npt.NDArray[Any]]:
    """Outcomes of the samples ``values`` (m, len(multipliers)): a dict of arrays (m,).

    Picklable arguments only (a Dask worker runs this): gains as a dict, names as strings,
    ``schedule`` as its parameters (Schedule.as_parameters) or None, ``shaping`` as the
    limits of a Shaping or None; ``duration`` (s) shortens the scenario (tests).
    """
    gains = Gains(**gains)
    scenario = load_scenario(scenario_name, duration)
    thresholds = check_thresholds(thresholds, default_thresholds(scenario))
    schedule, shaping = flown_schedule(schedule), flown_shaping(shaping)
    samples = [uncertainty(dict(zip(multipliers, row, strict=True))) for row in values]
    result = simulate_batch(scenario, samples, gains=gains, schedule=schedule, shaping=shaping)
    start_point = getattr(scenario, 'start', None)
    condition = FlightCondition() if start_point is None else FlightCondition(*start_point)
    if schedule is not None:  # the linear prediction with the gains in force at the start
        gains = schedule.gains(condition.speed, condition.altitude)[0]
    family = ClosedLoopFamily(gains, condition=condition)
    stable = Region(alpha=0.0)
    predicted = np.array(
        [
            stable.contains(family.eigenvalues(dict(zip(multipliers, row, strict=True))))
            for row in values
        ]
    )
    outcomes = {
        'index': np.arange(start, start + len(values)),
        'unstable': ~result.completed,
        'stop_time': result.stop_time,
        'predicted_stable': predicted,
        'limit_s': result.limited_any * result.period,
    }
    if is_maneuver(scenario):
        for loop, largest in result.max_error.items():
            outcomes.update(tracking_outcomes(loop, largest, thresholds))
        return outcomes
    outcomes['limit_violation'] = outcomes['limit_s'] > thresholds['limit_s']
    for loop in result.loops:
        outcomes.update(
            loop_outcomes(
                loop,
                result.settling_s[loop],
                result.overshoot_pct[loop],
                result.final_error[loop],
                thresholds,
            )
        )
    return outcomes


def flown_schedule(parameters: Mapping[str, Any] | None) -> Schedule | None:
    """The Schedule of ``parameters`` (Schedule.as_parameters), or None."""
    return None if parameters is None else Schedule.from_parameters(dict(parameters))


def flown_shaping(limits: Mapping[str, Sequence[Any]] | None) -> Shaping | None:
    """The Shaping of ``limits`` ({loop: (rate, accel)}), or None (unshaped)."""
    return None if limits is None else Shaping({k: tuple(v) for k, v in dict(limits).items()})


def tracking_outcomes(loop: str, largest: Any, thresholds: Mapping[str, float]) -> dict[str, Any]:
    """A maneuver's largest error of ``loop`` to its reference and its violation, keyed as
    in the Monte Carlo's outcomes (arrays over samples or floats; nan violates)."""
    limit = thresholds.get(f'max_error_{loop}', math.inf)  # none: no limit
    with np.errstate(invalid='ignore'):
        violation = ~np.asarray(np.abs(largest) <= limit)
    return {f'max_error_{loop}': largest, f'tracking_violation_{loop}': violation}


def loop_outcomes(
    loop: str, settling: Any, overshoot: Any, final: Any, thresholds: Mapping[str, float]
) -> dict[str, Any]:
    """One loop's step metrics and their requirement violations, keyed as in the Monte Carlo's
    outcomes; the metrics are arrays over samples (a batch) or floats (a scalar run), a nan
    metric violates its requirement."""
    final_limit = thresholds.get(f'final_error_{loop}', math.inf)  # none: no limit
    outcomes = {
        f'settling_{loop}': settling,
        f'overshoot_{loop}': overshoot,
        f'final_error_{loop}': final,
    }
    with np.errstate(invalid='ignore'):
        outcomes[f'settling_violation_{loop}'] = ~np.asarray(settling <= thresholds['settling_s'])
        outcomes[f'overshoot_violation_{loop}'] = ~np.asarray(
            overshoot <= thresholds['overshoot_pct']
        )
        outcomes[f'final_error_violation_{loop}'] = ~np.asarray(np.abs(final) <= final_limit)
    return outcomes


def violation_keys(outcomes: Mapping[str, Any]) -> list[str]:
    """The per-requirement violation keys present in ``outcomes``, in a stable order."""
    return ['unstable'] + sorted(
        k for k in outcomes if k.endswith('_violation') or '_violation_' in k
    )


def summarize(
    outcomes: Mapping[str, npt.NDArray[Any]], finished: npt.NDArray[np.bool_] | None = None
) -> dict[str, Any]:
    """Probabilities with Clopper-Pearson intervals and the linear-certificate agreement."""
    count = outcomes['unstable'].size
    finished = np.ones(count, dtype=bool) if finished is None else finished
    n = int(finished.sum())
    summary: dict[str, object] = {'samples': n}
    any_violation = np.zeros(count, dtype=bool)
    for key in violation_keys(outcomes):
        failures = int(np.count_nonzero(outcomes[key][finished]))
        any_violation |= outcomes[key]
        summary[key] = _probability(failures, n)
    summary['any_requirement'] = _probability(int(np.count_nonzero(any_violation[finished])), n)
    stable = ~outcomes['unstable'][finished]
    predicted = outcomes['predicted_stable'][finished]
    summary['certificate'] = {
        'agree': int(np.count_nonzero(stable == predicted)),
        'predicted_stable_but_unstable': int(np.count_nonzero(predicted & ~stable)),
        'predicted_unstable_but_stable': int(np.count_nonzero(~predicted & stable)),
    }
    return summary


def _probability(failures, trials):
    low, high = clopper_pearson(failures, trials)
    return {
        'failures': failures,
        'probability': failures / trials if trials else math.nan,
        'ci95': [low, high],
    }
