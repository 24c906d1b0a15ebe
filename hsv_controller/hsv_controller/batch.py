"""N closed-loop runs integrated together as arrays (issue 13, item 4).

:func:`simulate_batch` is :func:`hsv_controller.simulation.simulate` for N vehicles that
differ in their uncertainty multipliers: the same loop (module doc of
:mod:`hsv_controller.simulation`), with each step done once for all samples still flying:

- the plant: :class:`hsv_sim.plant.BatchPlant`, the plant core of the scalar run
  (:class:`hsv_sim.plant.Plant`) for N samples: the same RK4 code on arrays with the model's
  multipliers as arrays (:meth:`hsv_sim.vehicle.Uncertainty.stacked`), the same envelope and
  derivative checks; a sample whose step is refused stops there with the scalar run's
  reason and is removed from the arrays, so it never touches the others;
- the controller: :class:`BatchController`, the discrete controller of
  :mod:`hsv_controller.controller` on arrays: the law by the same
  :func:`hsv_controller.control_law.evaluate`, the limits in the order of
  :meth:`hsv_controller.controller.ActuatorLimits.apply`, and the anti-windup test of
  ``Controller._advance_integrators``, element by element.

Every sample's trajectory equals its scalar run to round-off (tests).

Per sample the run keeps step metrics streamed sample by sample (no N x 10 001 history):
overshoot, 2 % settling time and final error of each stepped loop exactly as
:func:`hsv_controller.simulation.step_metrics` defines them, and how many samples each
actuator limit clipped. ``record=True`` also keeps the full histories (for small N).
"""

import dataclasses

import numpy as np
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.plant import BatchPlant
from hsv_sim.vehicle import Uncertainty

from hsv_controller import control_law, loops
from hsv_controller.control_law import LOOPS, OUTPUTS
from hsv_controller.controller import (
    DEFAULT_PERIOD,
    RIGID_BODY_STATES,
    Controller,
    trim_values,
)
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.simulation import LIMIT_NAMES, SETTLING_BAND, paper_trim


class BatchController:
    """The discrete controller for N samples at once (same gains, mode, limits and trim).

    Built from a scalar :class:`hsv_controller.controller.Controller` (which validates the
    configuration and defines the law's weights); the per-sample state is the integrators
    (3, N) and the last applied command (2, N). References are common to all samples.
    """

    def __init__(self, controller, count):
        self.scalar = controller
        self.period = controller.period
        self.limits = controller.limits
        trim = controller.trim
        self._trim_state = np.array([trim[k] for k in STATE_NAMES[:RIGID_BODY_STATES]])[:, None]
        self._trim_command = np.array([trim[channel] for channel in OUTPUTS])[:, None]
        self.integrators = np.zeros((len(LOOPS), count))
        self.command = np.repeat(self._trim_command, count, axis=1)
        self.reference = np.zeros(len(LOOPS))
        self._trim_references = np.array([controller.trim_reference(n) for n in LOOPS])

    def set_reference(self, loop, absolute_value):
        self.scalar.set_reference(loop, absolute_value)  # the scalar checks
        self.reference = np.array([self.scalar.references[n] for n in LOOPS])
        self.reference -= self._trim_references

    def select(self, keep):
        """Keep only the samples ``keep`` (index array or mask)."""
        self.integrators = self.integrators[:, keep]
        self.command = self.command[:, keep]

    def apply_limits(self, command):
        """:meth:`ActuatorLimits.apply` column by column: (applied (2, N), clipped (3, N))."""
        limits, previous = self.limits, self.command
        delta_e = np.minimum(np.maximum(command[0], limits.delta_e[0]), limits.delta_e[1])
        step = limits.delta_e_rate * self.period
        rate_limited = np.minimum(np.maximum(delta_e, previous[0] - step), previous[0] + step)
        beta_c = np.minimum(np.maximum(command[1], limits.beta_c[0]), limits.beta_c[1])
        clipped = np.array([delta_e != command[0], rate_limited != delta_e, beta_c != command[1]])
        return np.array([rate_limited, beta_c]), clipped

    def measurement(self, x, x_dot):
        """The law's measurements (MEASUREMENTS, N) as ``Controller.measurement`` takes
        them: the rigid-body deviations, then each derivative loop's measured rate c x'."""
        y = np.empty((len(control_law.MEASUREMENTS), x.shape[1]))
        y[:RIGID_BODY_STATES] = x[:RIGID_BODY_STATES] - self._trim_state
        for row, terms in enumerate(self.scalar._rates, start=RIGID_BODY_STATES):
            y[row] = _weighted_sum(terms, x_dot)
        return y

    def update(self, x, x_dot):
        """Absolute commands (2, N) for states x (7, N) and derivatives x_dot (7, N).

        Returns (command, clipped, theta_command): clipped (3, N) bool in LIMIT_NAMES order.
        """
        scalar = self.scalar
        y = self.measurement(x, x_dot)
        output = control_law.evaluate(
            scalar.gains, scalar.mode, y, self.integrators, self.reference
        )
        deviation = np.broadcast_arrays(output.delta_e, output.beta_c, y[0])[:2]
        unsaturated = self._trim_command + np.array(deviation)
        command, clipped = self.apply_limits(unsaturated)
        excess = unsaturated - command
        for i, (_, weights) in enumerate(scalar._integrator_weights):
            on_delta_e, on_beta_c = weights
            error = output.errors[i]
            if scalar.freeze_integrators or (on_delta_e == 0.0 and on_beta_c == 0.0):
                continue
            held = (on_delta_e * error * excess[0] > 0.0) | (on_beta_c * error * excess[1] > 0.0)
            self.integrators[i] = np.where(
                held, self.integrators[i], self.integrators[i] + self.period * error
            )
        self.command = command
        return command, clipped, output.theta_command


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
    def count(self):
        return self.completed.size


def _weighted_sum(terms, rows):
    """sum of weight * rows[index] over (index, weight) terms; one unit term is its row."""
    if len(terms) == 1 and terms[0][1] == 1.0:
        return rows[terms[0][0]]
    total = 0.0
    for index, weight in terms:
        total = total + weight * rows[index]
    return total


class _StepTracker:
    """The step metrics of one loop, accumulated one sample at a time for N samples."""

    def __init__(self, scenario, loop, period, trim_value, count):
        steps = [s for s in scenario.steps if s.loop == loop]
        self.step_sample = steps[-1].sample(period)
        self.step_time = self.step_sample * period
        # The loop's measured quantity c x, as (state index, weight) terms.
        self.terms = [(STATE_NAMES.index(s), w) for s, w in loops.loop(loop).measured.items()]
        self.target = trim_value + steps[-1].delta
        # The setpoint in force just before the last step (trim if it is the first).
        initial = trim_value + steps[-2].delta if len(steps) > 1 else trim_value
        self.size = self.target - initial
        self.peak = np.full(count, -np.inf)
        self.last_outside = np.full(count, -1)
        self.last_error = np.full(count, np.nan)

    def add(self, k, x, index):
        if k < self.step_sample:
            return
        error = _weighted_sum(self.terms, x) - self.target
        self.peak[index] = np.maximum(self.peak[index], error * np.sign(self.size))
        outside = np.abs(error) > SETTLING_BAND * abs(self.size)
        self.last_outside[index[outside]] = k
        self.last_error[index] = error

    def metrics(self, last_sample, completed, period, end_sample):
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


def simulate_batch(
    scenario,
    uncertainties,
    gains=PAPER_GAINS,
    limits=None,
    period=DEFAULT_PERIOD,
    trim_point=None,
    envelope=None,
    record=False,
):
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
        Controller(trim_values(trim_point), gains, scenario.mode, limits, period),
        plant.index.size,
    )
    trim_references = controller.scalar.references
    steps_total = scenario.sample_count(period) + 1
    trackers = {
        loop: _StepTracker(scenario, loop, period, trim_references[loop], count)
        for loop in scenario.tracked_loops()
    }
    end_sample = np.full(count, -1)
    limited = np.zeros((len(LIMIT_NAMES), count), dtype=int)
    limited_any = np.zeros(count, dtype=int)
    history: dict[str, np.ndarray] = {}
    if record:
        history['x'] = np.full((count, steps_total, len(STATE_NAMES)), np.nan)
        history['u'] = np.full((count, steps_total, len(OUTPUTS)), np.nan)
    for k in range(steps_total):
        index = plant.index  # the samples still flying, in order
        if index.size == 0:
            break
        for step in scenario.steps_between(k - 1, k, period):
            controller.set_reference(step.loop, trim_references[step.loop] + step.delta)
        u, clipped, _ = controller.update(plant.x, plant.derivative)
        limited[:, index] += clipped
        limited_any[index] += np.any(clipped, axis=0)
        end_sample[index] = k
        for tracker in trackers.values():
            tracker.add(k, plant.x, index)
        if record:
            history['x'][index, k] = plant.x.T
            history['u'][index, k] = u.T
        if k + 1 < steps_total:
            controller.select(plant.step(u))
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
