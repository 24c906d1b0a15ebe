"""N closed-loop runs integrated together as arrays (issue 13, item 4).

:func:`simulate_batch` is :func:`hsv_controller.simulation.simulate` for N vehicles that
differ in their uncertainty multipliers: the same loop (module doc of
:mod:`hsv_controller.simulation`), compiled, one sample after the other (:func:`_fly_kernel`),
from the scalar code's own operations:

- the plant: the point functions of :class:`hsv_sim.plant.BatchPlant`, the plant core of
  the scalar run (:class:`hsv_sim.plant.Plant`): the same RK4 and model code, compiled
  (:mod:`hsv_sim.compiled`), the same envelope and derivative checks; a sample whose step
  is refused stops there with the scalar run's reason;
- the controller: :class:`BatchController`, the discrete controller of
  :mod:`hsv_controller.controller` compiled the same way from
  :meth:`BatchController.update_rows`: the law by the same
  :func:`hsv_controller.control_law.evaluate_bound`, the limits in the order of
  :meth:`hsv_controller.controller.ActuatorLimits.apply`, and the anti-windup test of
  ``Controller._advance_integrators``.

Every sample's trajectory equals its scalar run bit for bit (tests): the compiled code does
the scalar run's floating-point operations in its order, with the same C library's sin,
cos and exp.

Per sample the run keeps step metrics streamed sample by sample (no N x 10 001 history):
overshoot, 2 % settling time and final error of each stepped loop exactly as
:func:`hsv_controller.simulation.step_metrics` defines them, and how many samples each
actuator limit clipped. ``record=True`` also keeps the full histories (for small N).
"""

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from hsv_sim.dynamics import BETA_C, DELTA_E, STATE_NAMES
from hsv_sim.envelope import Envelope
from hsv_sim.plant import BatchPlant
from hsv_sim.trim import TrimPoint
from hsv_sim.vehicle import Uncertainty

from hsv_controller import control_law
from hsv_controller.control_law import OUTPUTS, BoundLaw
from hsv_controller.controller import (
    DEFAULT_PERIOD,
    RIGID_BODY_STATES,
    ActuatorLimits,
    Controller,
    trim_values,
)
from hsv_controller.gains import PAPER_GAINS, Gains
from hsv_controller.loops import LawDefinition
from hsv_controller.scenarios import Scenario
from hsv_controller.simulation import LIMIT_NAMES, SETTLING_BAND, paper_trim
from hsv_sim import compiled


class BatchController:
    """The discrete controller for N samples (same gains, mode, limits and trim), compiled.

    Built from a scalar :class:`hsv_controller.controller.Controller` (which validates the
    configuration and defines the law's weights). Its update of one sample is
    :meth:`update_rows`, compiled (:mod:`hsv_sim.compiled` traces it, and through it the
    law's one definition, ``control_law.evaluate_bound``) into ``kernels._update_point``;
    the gains (:attr:`gains`) and the anti-windup weights (:attr:`weights`) enter as values,
    so other gains reuse the compiled code. References are common to all samples
    (:attr:`reference`, deviations from trim, in the law's loop order).
    """

    def __init__(self, controller: Controller) -> None:
        self.scalar = controller
        self.period = controller.period
        self.limits = controller.limits
        trim = controller.trim
        self._trim_state = [trim[k] for k in STATE_NAMES[:RIGID_BODY_STATES]]
        self._trim_command = [trim[channel] for channel in OUTPUTS]
        self.loop_names = controller.law_definition.loop_names
        self.reference = np.zeros(len(self.loop_names))
        self._trim_references = np.array([controller.trim_reference(n) for n in self.loop_names])
        law = control_law.bind(controller.gains, controller.mode)
        self.gains = np.array(_law_gains(law), dtype=float)
        self.weights = np.array(
            [w for _, weights in controller._integrator_weights for w in weights]
        )
        self.kernels = compiled.module(
            [
                compiled.point_function(
                    '_update_point',
                    lambda s: self._traced_update(law, s),
                    [
                        ('x', len(STATE_NAMES), True),
                        ('x_dot', len(STATE_NAMES), True),
                        ('z', len(self.loop_names), True),
                        ('previous', len(OUTPUTS), True),
                        ('reference', len(self.loop_names), False),
                        ('gains', self.gains.size, False),
                        ('weights', self.weights.size, False),
                    ],
                )
            ],
            'controller',
        )

    def set_reference(self, loop: str, absolute_value: float) -> None:
        self.scalar.set_reference(loop, absolute_value)  # the scalar checks
        self.reference = np.array([self.scalar.references[n] for n in self.loop_names])
        self.reference -= self._trim_references

    def update_rows(
        self,
        law: BoundLaw,
        x: Sequence[Any],
        x_dot: Sequence[Any],
        z: Sequence[Any],
        previous: Sequence[Any],
        reference: Sequence[Any],
        weights: Sequence[tuple[float, float]],
    ) -> tuple[list[Any], list[Any], list[Any], Any]:
        """One update on rows (sequences over the state's entries, each a value or symbol).

        The scalar controller's update, in its order of operations: the measurement of
        ``Controller.measurement``, the law, the limits of :meth:`ActuatorLimits.apply`,
        the anti-windup test of ``Controller._advance_integrators`` (``weights``: per
        integrator its (delta_e, beta_c) weights, Dz's columns). Returns (command,
        clipped in LIMIT_NAMES order, next integrators, theta command).
        """
        y = [value - trim for value, trim in zip(x, self._trim_state, strict=False)]
        y += [_weighted_sum(terms, x_dot) for terms in self.scalar._rates]
        output = control_law.evaluate_bound(law, y, z, reference)
        unsaturated = [t + c for t, c in zip(self._trim_command, output.commands, strict=True)]
        limits, previous_e = self.limits, previous[DELTA_E]
        delta_e = np.minimum(np.maximum(unsaturated[DELTA_E], limits.delta_e[0]), limits.delta_e[1])
        step = limits.delta_e_rate * self.period
        rate_limited = np.minimum(np.maximum(delta_e, previous_e - step), previous_e + step)
        beta_c = np.minimum(np.maximum(unsaturated[BETA_C], limits.beta_c[0]), limits.beta_c[1])
        command = [0.0, 0.0]
        command[DELTA_E], command[BETA_C] = rate_limited, beta_c
        clipped = [delta_e != unsaturated[DELTA_E], rate_limited != delta_e]
        clipped.append(beta_c != unsaturated[BETA_C])
        excess = [u - c for u, c in zip(unsaturated, command, strict=True)]
        integrators = []
        for i, (on_delta_e, on_beta_c) in enumerate(weights):
            error = output.errors[i]
            # A weightless integrator drives nothing and holds, as does a frozen one.
            held = (on_delta_e == 0.0) & (on_beta_c == 0.0)
            held = held | (on_delta_e * error * excess[0] > 0.0)
            held = held | (on_beta_c * error * excess[1] > 0.0)
            if self.scalar.freeze_integrators:
                integrators.append(z[i])
            else:
                integrators.append(np.where(held, z[i], z[i] + self.period * error))
        return command, clipped, integrators, output.theta_command

    def _traced_update(self, law: BoundLaw, symbols: Mapping[str, Any]) -> list[Any]:
        def rows(name: str, count: int) -> list[Any]:
            return [symbols[f'{name}_{i}'] for i in range(count)]

        gains = iter(rows('gains', self.gains.size))
        symbolic = _law_with_gains(law, lambda _: next(gains))
        weights = rows('weights', self.weights.size)
        command, clipped, integrators, theta = self.update_rows(
            symbolic,
            rows('x', len(STATE_NAMES)),
            rows('x_dot', len(STATE_NAMES)),
            rows('z', len(self.loop_names)),
            rows('previous', len(OUTPUTS)),
            rows('reference', len(self.loop_names)),
            list(zip(weights[0::2], weights[1::2], strict=True)),
        )
        return [*command, *clipped, *integrators, theta]


def _law_with_gains(law: BoundLaw, gain: Callable[[Any], Any]) -> BoundLaw:
    """``law`` (a control_law.BoundLaw) with each gain value replaced by gain(value)."""
    augmentation = tuple((gain(g), y, c) for g, y, c in law.augmentation)
    steps = tuple(
        (*step[:6], tuple((gain(g), negative, source) for g, negative, source in step[6]))
        for step in law.steps
    )
    return law._replace(augmentation=augmentation, steps=steps)


def _law_gains(law: BoundLaw) -> list[float]:
    """The gain values of ``law``, in the order :func:`_law_with_gains` visits them."""
    values: list[float] = []
    _law_with_gains(law, lambda g: values.append(g))
    return values


@dataclasses.dataclass(frozen=True)
class BatchResult:
    """Outcome of N runs (arrays over the samples, SI and radians).

    completed (N,) bool; stop_time (N,) s (nan if completed); stop_reason list of str or
    None; end_time (N,) s, the last recorded sample; loops: the stepped loops;
    overshoot_pct, settling_s (nan: never settled or stopped), final_error: dicts
    loop -> (N,); limited_samples (3, N) int per LIMIT_NAMES; limited_any (N,) int
    samples with any limit active; history: dict of arrays (N, n, ...) when recorded.
    """

    scenario: object
    uncertainty: Uncertainty
    completed: np.ndarray
    stop_time: np.ndarray
    stop_reason: list
    end_time: np.ndarray
    loops: tuple
    overshoot_pct: dict
    settling_s: dict
    final_error: dict
    limited_samples: np.ndarray
    limited_any: np.ndarray
    period: float
    history: dict | None = None

    @property
    def count(self) -> int:
        return self.completed.size


def _weighted_sum(terms: Sequence[tuple[int, float]], rows: Sequence[Any]) -> Any:
    """sum of weight * rows[index] over (index, weight) terms; one unit term is its row."""
    if len(terms) == 1 and terms[0][1] == 1.0:
        return rows[terms[0][0]]
    total = 0.0
    for index, weight in terms:
        total = total + weight * rows[index]
    return total


class _StepTracker:
    """The step metrics of one loop for N samples: what the compiled run accumulates per
    sample from the step on (peak of the signed error, last step outside the 2 % band, last
    error; :func:`_fly_kernel`), and the metrics made of them."""

    def __init__(
        self,
        scenario: Scenario,
        loop: str,
        period: float,
        trim_value: float,
        count: int,
        law: LawDefinition,
    ) -> None:
        steps = [s for s in scenario.steps if s.loop == loop]
        self.step_sample = steps[-1].sample(period)
        self.step_time = self.step_sample * period
        # The loop's measured quantity c x, as (state index, weight) terms.
        self.terms = [(STATE_NAMES.index(s), w) for s, w in law.loop(loop).measured.items()]
        self.target = trim_value + steps[-1].delta
        # The setpoint in force just before the last step (trim if it is the first).
        initial = trim_value + steps[-2].delta if len(steps) > 1 else trim_value
        self.size = self.target - initial
        self.peak = np.full(count, -np.inf)
        self.last_outside = np.full(count, -1)
        self.last_error = np.full(count, np.nan)

    def metrics(
        self, last_sample: int, completed: np.ndarray, period: float, end_sample: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(overshoot %, settling s, final error) per sample; nan where the run stopped
        before the step (no metrics) or, for settling, never settled or stopped."""
        reached = end_sample >= self.step_sample
        overshoot = np.where(reached, np.maximum(0.0, self.peak) / abs(self.size) * 100.0, np.nan)
        settled = completed & (self.last_outside < last_sample)
        settling = np.where(
            self.last_outside < self.step_sample,
            0.0,
            (self.last_outside + 1) * period - self.step_time,
        )
        return overshoot, np.where(settled, settling, np.nan), self.last_error


_FLY = """
@numba.njit(cache=True, error_model='numpy')
def fly(k, x0, u0, references, gains, weights, low, high, step_sample, sign, band, record,
        limited, limited_any, end_sample, stop_step, stop_x, stop_d, peak, last_outside,
        last_error, history_x, history_u):
    steps = references.shape[0]
    for j in range(k.shape[1]):
{start}
        r = _rates_point({plant_arguments})
        if not r[{good}]:
            stop_step[j] = 0
{stop}
            continue
{accept}
{integrators}
{previous}
        for s in range(steps):
            c = _update_point({controller_arguments})
            clipped = False
{count}
            if clipped:
                limited_any[j] += 1
{advance}
            end_sample[j] = s
            e = _track_point({states})
{track}
            if record:
{record}
            if s + 1 < steps:
                r = _step_point({step_arguments})
                if not r[{good}]:
                    stop_step[j] = s + 1
{stop_inner}
                    break
{accept_inner}
{previous_inner}
"""


def _fly_kernel(
    plant: BatchPlant, controller: BatchController, trackers: Sequence[_StepTracker]
) -> Callable[..., None]:
    """The whole run of every sample in one compiled loop over samples and steps.

    Per sample: the derivative at the start (a refused start stops at step 0), then per step
    the controller's point function (:meth:`BatchController.update_rows`), the limit counts,
    the step metrics of each tracker (:meth:`_StepTracker.add`) and the recorded history,
    and the plant's point function (RK4, the envelope and derivative checks) until the run
    ends or a step is refused: the loop of :func:`simulate_batch`, one sample at a time.
    """
    n, outputs = len(STATE_NAMES), len(OUTPUTS)
    states = [f'x_{i}' for i in range(n)]
    rates = [f'd_{i}' for i in range(n)]
    integrators = [f'z_{i}' for i in range(len(controller.loop_names))]
    previous = [f'p_{i}' for i in range(outputs)]
    multipliers = [f'k[{i}, j]' for i in range(plant.multipliers.shape[0])]
    bounds = [f'low[{i}]' for i in range(n)] + [f'high[{i}]' for i in range(n)]
    shared = [f'references[s, {i}]' for i in range(len(controller.loop_names))]
    shared += [f'gains[{i}]' for i in range(controller.gains.size)]
    shared += [f'weights[{i}]' for i in range(controller.weights.size)]
    command = [f'c[{i}]' for i in range(outputs)]
    clipped = range(outputs, outputs + len(LIMIT_NAMES))
    next_z = range(clipped.stop, clipped.stop + len(controller.loop_names))

    def block(indent: int, lines: Sequence[str]) -> str:
        return '\n'.join(' ' * indent + line for line in lines)

    def stop(indent: int) -> str:
        return block(
            indent,
            [f'stop_x[{i}, j] = r[{i}]' for i in range(n)]
            + [f'stop_d[{i}, j] = r[{n + i}]' for i in range(n)],
        )

    def accept(indent: int) -> str:
        return block(
            indent,
            [f'{states[i]} = r[{i}]' for i in range(n)]
            + [f'{rates[i]} = r[{n + i}]' for i in range(n)],
        )

    track = []
    for i in range(len(trackers)):
        track += [
            f'if s >= step_sample[{i}]:',
            f'    value = e[{i}] * sign[{i}]',
            f'    if value > peak[{i}, j]:',
            f'        peak[{i}, j] = value',
            f'    if abs(e[{i}]) > band[{i}]:',
            f'        last_outside[{i}, j] = s',
            f'    last_error[{i}, j] = e[{i}]',
        ]
    text = _FLY.format(
        start=block(8, [f'{states[i]} = x0[{i}]' for i in range(n)]),
        plant_arguments=', '.join([*states, 'u0[0]', 'u0[1]', *multipliers, *bounds]),
        good=2 * n,
        stop=stop(12),
        accept=accept(8),
        integrators=block(8, [f'{z} = 0.0' for z in integrators]),
        previous=block(8, [f'{p} = u0[{i}]' for i, p in enumerate(previous)]),
        controller_arguments=', '.join([*states, *rates, *integrators, *previous, *shared]),
        count=block(
            12,
            [
                line
                for row, position in enumerate(clipped)
                for line in (
                    f'if c[{position}]:',
                    f'    limited[{row}, j] += 1',
                    '    clipped = True',
                )
            ],
        ),
        advance=block(12, [f'{z} = c[{p}]' for z, p in zip(integrators, next_z, strict=True)]),
        states=', '.join(states),
        track=block(12, track) if track else '',
        record=block(
            16,
            [f'history_x[j, s, {i}] = {x}' for i, x in enumerate(states)]
            + [f'history_u[j, s, {i}] = {c}' for i, c in enumerate(command)],
        ),
        step_arguments=', '.join([*states, *command, *multipliers, *bounds]),
        stop_inner=stop(20),
        accept_inner=accept(16),
        previous_inner=block(12, [f'{p} = {c}' for p, c in zip(previous, command, strict=True)]),
    )

    def errors(symbols: Mapping[str, Any]) -> list[Any]:
        x = [symbols[f'x_{i}'] for i in range(n)]
        return [_weighted_sum(t.terms, x) - t.target for t in trackers] or [0.0]

    lines = [
        f'from {plant.kernels.__name__} import _rates_point, _step_point',
        f'from {controller.kernels.__name__} import _update_point',
        '',
        "@numba.njit(cache=True, error_model='numpy')",
        *compiled.source(compiled.trace(errors, tuple(states)), '_track_point'),
        *text.splitlines(),
    ]
    return compiled.module([lines], 'fly').fly


def simulate_batch(
    scenario: Scenario,
    uncertainties: Sequence[Uncertainty],
    gains: Gains = PAPER_GAINS,
    limits: ActuatorLimits | None = None,
    period: float = DEFAULT_PERIOD,
    trim_point: TrimPoint | None = None,
    envelope: Envelope | None = None,
    record: bool = False,
) -> BatchResult:
    """Run ``scenario`` for every Uncertainty in ``uncertainties`` at once (module doc).

    The trim is the nominal one for all samples, as in ``simulate``. Steps only: a scenario
    with ramps (its references move every sample) is refused.
    """
    if any(step.rate for step in scenario.steps):
        raise ValueError(
            f'scenario {scenario.name} has ramps; the batch engine flies setpoint steps only'
        )
    trim_point = trim_point or paper_trim()
    plant = BatchPlant(
        trim_point.model, uncertainties, trim_point.x, trim_point.u, period, envelope=envelope
    )
    count = len(plant.stops)
    controller = BatchController(
        Controller(trim_values(trim_point), gains, scenario.mode, limits, period)
    )
    trim_references = controller.scalar.references
    steps_total = scenario.sample_count(period) + 1
    trackers = {
        loop: _StepTracker(
            scenario, loop, period, trim_references[loop], count, controller.scalar.law_definition
        )
        for loop in scenario.tracked_loops()
    }
    # The references in force at each step (the scalar controller checks each setpoint).
    references = np.empty((steps_total, len(controller.loop_names)))
    for k in range(steps_total):
        for step in scenario.steps_between(k - 1, k, period):
            controller.set_reference(step.loop, trim_references[step.loop] + step.delta)
        references[k] = controller.reference
    tracked = list(trackers.values())
    size = max(1, len(tracked))
    end_sample = np.full(count, -1)
    limited = np.zeros((len(LIMIT_NAMES), count), dtype=np.int64)
    limited_any = np.zeros(count, dtype=np.int64)
    stop_step = np.full(count, -1)
    stop_x, stop_d = np.empty((len(STATE_NAMES), count)), np.empty((len(STATE_NAMES), count))
    peak = np.full((size, count), -np.inf)
    last_outside = np.full((size, count), -1)
    last_error = np.full((size, count), np.nan)
    shape = (count, steps_total) if record else (0, 0)
    history = {
        'x': np.full((*shape, len(STATE_NAMES)), np.nan),
        'u': np.full((*shape, len(OUTPUTS)), np.nan),
    }
    _fly_kernel(plant, controller, tracked)(
        compiled.multiplier_rows(plant.uncertainty),
        np.asarray(trim_point.x, dtype=float),
        np.asarray(trim_point.u, dtype=float),
        references,
        controller.gains,
        controller.weights,
        plant.low,
        plant.high,
        np.array([t.step_sample for t in tracked] or [0]),
        np.array([np.sign(t.size) for t in tracked] or [0.0]),
        np.array([SETTLING_BAND * abs(t.size) for t in tracked] or [0.0]),
        record,
        limited,
        limited_any,
        end_sample,
        stop_step,
        stop_x,
        stop_d,
        peak,
        last_outside,
        last_error,
        history['x'],
        history['u'],
    )
    for i, tracker in enumerate(tracked):
        tracker.peak, tracker.last_outside, tracker.last_error = (
            peak[i],
            last_outside[i],
            last_error[i],
        )
    for j in np.flatnonzero(stop_step >= 0):  # the plant's reasons, from the refused state
        plant.stops[j] = plant.refusal(stop_x[:, j], stop_d[:, j], stop_step[j])
    stop_time = np.array([np.nan if s is None else s.time for s in plant.stops])
    stop_reason = [None if s is None else s.reason for s in plant.stops]
    completed = np.isnan(stop_time)
    metrics = {
        loop: tracker.metrics(steps_total - 1, completed, period, end_sample)
        for loop, tracker in trackers.items()
    }
    return BatchResult(
        scenario=scenario,
        uncertainty=plant.uncertainty,
        completed=completed,
        stop_time=stop_time,
        stop_reason=stop_reason,
        end_time=end_sample * period,
        loops=tuple(trackers),
        overshoot_pct={loop: m[0] for loop, m in metrics.items()},
        settling_s={loop: m[1] for loop, m in metrics.items()},
        final_error={loop: m[2] for loop, m in metrics.items()},
        limited_samples=limited,
        limited_any=limited_any,
        period=period,
        history=history if record else None,
    )
