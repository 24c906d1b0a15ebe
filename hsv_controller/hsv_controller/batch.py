"""N closed-loop runs integrated together as arrays (issue 13, item 4).

:func:`simulate_batch` is :func:`hsv_controller.simulation.simulate` for N vehicles that
differ in their uncertainty multipliers: the same loop (module doc of
:mod:`hsv_controller.simulation`), with each step done once for all samples still flying:

- the plant: :class:`hsv_sim.plant.BatchPlant`, the plant core of the scalar run
  (:class:`hsv_sim.plant.Plant`) for N samples: the same RK4 and model code, compiled per
  sample (:mod:`hsv_sim.compiled`), the same envelope and derivative checks; a sample whose
  step is refused stops there with the scalar run's reason and is removed from the arrays,
  so it never touches the others;
- the controller: :class:`BatchController`, the discrete controller of
  :mod:`hsv_controller.controller` for N samples, compiled the same way from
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

import numpy as np
from hsv_sim.dynamics import BETA_C, DELTA_E, STATE_NAMES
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
from hsv_sim import compiled


class BatchController:
    """The discrete controller for N samples at once (same gains, mode, limits and trim).

    Built from a scalar :class:`hsv_controller.controller.Controller` (which validates the
    configuration and defines the law's weights); the per-sample state is the integrators
    (3, N) and the last applied command (2, N). References are common to all samples.

    One update is :meth:`update_rows` on every sample, compiled (:mod:`hsv_sim.compiled`
    traces it, and through it the law's one definition, ``control_law.evaluate``); the gains
    and the anti-windup weights enter as values, so other gains reuse the compiled code.
    """

    def __init__(self, controller, count):
        self.scalar = controller
        self.period = controller.period
        self.limits = controller.limits
        trim = controller.trim
        self._trim_state = [trim[k] for k in STATE_NAMES[:RIGID_BODY_STATES]]
        self._trim_command = [trim[channel] for channel in OUTPUTS]
        self.integrators = np.zeros((len(LOOPS), count))
        self.command = np.repeat(np.array(self._trim_command)[:, None], count, axis=1)
        self.reference = np.zeros(len(LOOPS))
        self._trim_references = np.array([controller.trim_reference(n) for n in LOOPS])
        law = control_law.bind(controller.gains, controller.mode)
        self._gains = np.array(_law_gains(law), dtype=float)
        self._weights = np.array(
            [w for _, weights in controller._integrator_weights for w in weights]
        )
        self._kernel = compiled.module(
            [
                compiled.columns_kernel(
                    'update',
                    lambda s: self._traced_update(law, s),
                    [
                        ('x', len(STATE_NAMES), True),
                        ('x_dot', len(STATE_NAMES), True),
                        ('z', len(LOOPS), True),
                        ('previous', len(OUTPUTS), True),
                        ('reference', len(LOOPS), False),
                        ('gains', self._gains.size, False),
                        ('weights', self._weights.size, False),
                    ],
                    [
                        ('command', len(OUTPUTS)),
                        ('clipped', len(LIMIT_NAMES)),
                        ('z_out', len(LOOPS)),
                        ('theta_command', 1),
                    ],
                )
            ],
            'controller',
        ).update

    def set_reference(self, loop, absolute_value):
        self.scalar.set_reference(loop, absolute_value)  # the scalar checks
        self.reference = np.array([self.scalar.references[n] for n in LOOPS])
        self.reference -= self._trim_references

    def select(self, keep):
        """Keep only the samples ``keep`` (index array or mask)."""
        self.integrators = self.integrators[:, keep]
        self.command = self.command[:, keep]

    def update_rows(self, law, x, x_dot, z, previous, reference, weights):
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

    def _traced_update(self, law, symbols):
        def rows(name, count):
            return [symbols[f'{name}_{i}'] for i in range(count)]

        gains = iter(rows('gains', self._gains.size))
        symbolic = _law_with_gains(law, lambda _: next(gains))
        weights = rows('weights', self._weights.size)
        command, clipped, integrators, theta = self.update_rows(
            symbolic,
            rows('x', len(STATE_NAMES)),
            rows('x_dot', len(STATE_NAMES)),
            rows('z', len(LOOPS)),
            rows('previous', len(OUTPUTS)),
            rows('reference', len(LOOPS)),
            list(zip(weights[0::2], weights[1::2], strict=True)),
        )
        return [*command, *clipped, *integrators, theta]

    def update(self, x, x_dot):
        """Absolute commands (2, N) for states x (7, N) and derivatives x_dot (7, N).

        Returns (command, clipped, theta_command): clipped (3, N) bool in LIMIT_NAMES order.
        """
        count = x.shape[1]
        command = np.empty((len(OUTPUTS), count))
        clipped = np.empty((len(LIMIT_NAMES), count), dtype=bool)
        integrators = np.empty_like(self.integrators)
        theta_command = np.empty((1, count))
        self._kernel(
            x,
            x_dot,
            self.integrators,
            self.command,
            self.reference,
            self._gains,
            self._weights,
            command,
            clipped,
            integrators,
            theta_command,
        )
        self.integrators, self.command = integrators, command
        return command, clipped, theta_command[0]


def _law_with_gains(law, gain):
    """``law`` (a control_law.BoundLaw) with each gain value replaced by gain(value)."""
    augmentation = tuple((gain(g), y, c) for g, y, c in law.augmentation)
    steps = tuple(
        (*step[:6], tuple((gain(g), negative, source) for g, negative, source in step[6]))
        for step in law.steps
    )
    return law._replace(augmentation=augmentation, steps=steps)


def _law_gains(law):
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
        self.last_outside[outside if isinstance(index, slice) else index[outside]] = k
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

    The trim is the nominal one for all samples, as in ``simulate``.
    """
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
        # The samples still flying, in order: while none has stopped, a slice (a view,
        # cheaper than gathering and scattering every array every step).
        index = plant.index if plant.index.size < count else slice(None)
        if plant.index.size == 0:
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
            kept = plant.step(u)
            if not kept.all():
                controller.select(kept)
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
