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
  ``Controller._advance_integrators``; with a schedule, the gains of each sample looked up
  at its measured V and h every step and the bumpless transfer of the scalar controller;
- the references: steps and ramps, shaped or not, those of the scalar controller's
  reference model (:func:`reference_run`; common to every sample).

Every sample's trajectory equals its scalar run to round-off (tests: relative 1e-9; with
fixed gains and steps bit for bit): the compiled code does the scalar run's floating-point
operations in its order, with the same C library's sin, cos and exp.

Per sample the run keeps step metrics streamed sample by sample (no N x 10 001 history):
overshoot, 2 % settling time and final error of each stepped loop exactly as
:func:`hsv_controller.simulation.step_metrics` defines them (scenarios without ramps), the
largest error of each followed loop to its reference, and how many samples each
actuator limit clipped. ``record=True`` also keeps the full histories (for small N).
"""

import dataclasses
import inspect
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_sim.dynamics import BETA_C, DELTA_E, STATE_NAMES
from hsv_sim.envelope import Envelope
from hsv_sim.plant import BatchPlant
from hsv_sim.trim import TrimPoint
from hsv_sim.vehicle import Uncertainty

from hsv_controller import control_law
from hsv_controller import schedule as schedule_module
from hsv_controller.control_law import OUTPUTS, BoundLaw
from hsv_controller.controller import (
    DEFAULT_PERIOD,
    RIGID_BODY_STATES,
    ActuatorLimits,
    Controller,
    transfer_integrators,
    trim_values,
)
from hsv_controller.gains import PAPER_GAINS, Gains
from hsv_controller.loops import LawDefinition
from hsv_controller.reference_model import Shaping
from hsv_controller.scenarios import Scenario
from hsv_controller.schedule import Schedule
from hsv_controller.simulation import LIMIT_NAMES, SETTLING_BAND, start_trim
from hsv_sim import compiled


class BatchController:
    """The discrete controller for N samples (same gains or schedule, mode, limits, trim),
    compiled.

    Built from a scalar :class:`hsv_controller.controller.Controller` (which validates the
    configuration and defines the law's weights). Its update of one sample is
    :meth:`update_rows`, compiled (:mod:`hsv_sim.compiled` traces it, and through it the
    law's one definition, ``control_law.evaluate_bound``) into ``kernels._update_point``;
    the gains (:attr:`gains`) and the anti-windup weights (:attr:`weights`) enter as values,
    so other gains reuse the compiled code. References and their rates are common to all
    samples (deviations from trim, in the law's loop order, per step: :func:`reference_run`).

    With a schedule on the scalar controller, every sample's gains are looked up at its own
    measured V and h every step (:attr:`tables`, the schedule's node tables (n_gains, N) in
    the order the law reads its gains, weighted by :func:`hsv_controller.schedule.locate`:
    plain and triangulated cells alike), and the update
    first moves the integrators bumplessly from the previous step's gains
    (:func:`hsv_controller.controller.transfer_integrators` at the previous measurement, as
    ``Controller.update`` does) and takes the anti-windup weights of the new gains.
    """

    def __init__(self, controller: Controller) -> None:
        self.scalar = controller
        self.period = controller.period
        self.limits = controller.limits
        trim = controller.trim
        self._trim_state = [trim[k] for k in STATE_NAMES[:RIGID_BODY_STATES]]
        self._trim_command = [trim[channel] for channel in OUTPUTS]
        self.loop_names = controller.law_definition.loop_names
        law = control_law.bind(controller.gains, controller.mode)
        self.gains = np.array(_law_gains(law), dtype=float)
        self.weights = np.array(
            [w for _, weights in controller._integrator_weights for w in weights]
        )
        self.schedule = controller.schedule
        self.tables = np.zeros((self.gains.size, 1))
        if self.schedule is not None:
            names = _law_gain_names(controller.law_definition, controller.mode)
            self.tables = np.array([self.schedule.node_tables[name] for name in names])
        loops_count, states = len(self.loop_names), len(STATE_NAMES)
        inputs = [('x', states, True), ('x_dot', states, True)]
        if self.schedule is not None:
            inputs += [('x_prev', states, True), ('x_dot_prev', states, True)]
        inputs += [
            ('z', loops_count, True),
            ('previous', len(OUTPUTS), True),
            ('reference', loops_count, False),
            ('reference_rate', loops_count, False),
            ('gains', self.gains.size, self.schedule is not None),
        ]
        if self.schedule is not None:
            inputs.append(('gains_prev', self.gains.size, True))
        else:
            inputs.append(('weights', self.weights.size, False))
        self.kernels = compiled.module(
            [
                compiled.point_function(
                    '_update_point', lambda s: self._traced_update(law, s), inputs
                )
            ],
            'controller',
        )

    def measure_rows(self, x: Sequence[Any], x_dot: Sequence[Any]) -> list[Any]:
        """y of ``Controller.measurement`` on rows: state deviations, then the measured rates."""
        y = [value - trim for value, trim in zip(x, self._trim_state, strict=False)]
        return y + [_weighted_sum(terms, x_dot) for terms in self.scalar._rates]

    def update_rows(
        self,
        law: BoundLaw,
        x: Sequence[Any],
        x_dot: Sequence[Any],
        z: Sequence[Any],
        previous: Sequence[Any],
        reference: Sequence[Any],
        reference_rate: Sequence[Any],
        weights: Sequence[tuple[float, float]],
    ) -> tuple[list[Any], list[Any], list[Any], Any]:
        """One update on rows (sequences over the state's entries, each a value or symbol).

        The scalar controller's update, in its order of operations: the measurement of
        ``Controller.measurement``, the law, the limits of :meth:`ActuatorLimits.apply`,
        the anti-windup test of ``Controller._advance_integrators`` (``weights``: per
        integrator its (delta_e, beta_c) weights, Dz's columns). Returns (command,
        clipped in LIMIT_NAMES order, next integrators, theta command).
        """
        y = self.measure_rows(x, x_dot)
        output = control_law.evaluate_bound(law, y, z, reference, reference_rate)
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

        def with_gains(name: str) -> BoundLaw:
            gains = iter(rows(name, self.gains.size))
            return _law_with_gains(law, lambda _: next(gains))

        states, count = len(STATE_NAMES), len(self.loop_names)
        symbolic = with_gains('gains')
        z = rows('z', count)
        reference, rate = rows('reference', count), rows('reference_rate', count)
        if self.schedule is None:
            weights = rows('weights', self.weights.size)
        else:
            # Controller.update: a change of the gains moves the integrators bumplessly at
            # the previous measurement, then the new gains' anti-windup weights hold.
            previous_law = with_gains('gains_prev')
            y_prev = self.measure_rows(rows('x_prev', states), rows('x_dot_prev', states))
            moved = transfer_integrators(
                previous_law,
                symbolic,
                self.scalar._transfer_order,
                y_prev,
                z,
                reference,
                rate,
                choose=np.where,
            )
            changed = False
            for old, new in zip(
                rows('gains_prev', self.gains.size), rows('gains', self.gains.size), strict=True
            ):
                changed = changed | (old != new)
            z = [np.where(changed, a, b) for a, b in zip(moved, z, strict=True)]
            weights = _integrator_weights(
                symbolic, len(self.scalar.law_definition.measurement_names), count
            )
        command, clipped, integrators, theta = self.update_rows(
            symbolic,
            rows('x', states),
            rows('x_dot', states),
            z,
            rows('previous', len(OUTPUTS)),
            reference,
            rate,
            list(zip(weights[0::2], weights[1::2], strict=True)),
        )
        return [*command, *clipped, *integrators, theta]


def _lookup_arrays(schedule: Schedule | None) -> tuple[np.ndarray, ...]:
    """The arguments of :func:`hsv_controller.schedule.locate` before (V, h) for
    ``schedule``: its axes, all its nodes, triangles and cells' triangles (for fixed gains,
    a one-node grid the kernel never reads)."""
    if schedule is None:
        point, none = np.zeros(1), np.zeros(0, dtype=np.int64)
        return point, point, point, point, np.zeros((0, 3), dtype=np.int64), none, none
    return (
        schedule.speeds,
        schedule.altitudes,
        schedule.node_speeds,
        schedule.node_altitudes,
        schedule.mesh_triangles,
        schedule.cell_start,
        schedule.cell_triangles,
    )


def _integrator_weights(law: BoundLaw, measurements: int, loops_count: int) -> list[Any]:
    """Dz of ``law`` (a bound law, values or symbols) column by column, flattened as
    ``BatchController.weights``: the law at y = 0, r = r' = 0 and z a unit vector, as
    ``control_law.law_matrices`` reads Dz off it."""
    weights = []
    for i in range(loops_count):
        unit = [1.0 if j == i else 0.0 for j in range(loops_count)]
        zeros = [0.0] * loops_count
        weights += list(
            control_law.evaluate_bound(law, [0.0] * measurements, unit, zeros, zeros).commands
        )
    return weights


def _law_gain_names(law_definition: LawDefinition, mode: str) -> list[str]:
    """The gain names of the law of ``mode``, in the order :func:`_law_with_gains` visits
    them (the slots of :attr:`BatchController.gains`)."""
    plan = control_law._plan(law_definition, mode)
    names = [gain for gain, _, _ in plan.augmentation]
    return names + [gain for *_, terms in plan.flat_steps for gain, _, _ in terms]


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
    samples with any limit active; max_error: dict loop -> (N,), the largest |error| of
    each followed loop to its reference over the samples flown; history: dict of arrays
    (N, n, ...) when recorded.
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
    max_error: dict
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


# nogil: a run can take longer than a Dask worker may go without answering the scheduler
# (distributed.scheduler.worker-ttl, 5 min; the envelope tour's 3650 s take that for a few
# hundred samples); released, the worker's heartbeat runs beside the kernel.
# _nrt=False: the loop allocates nothing, and without numba's reference counting the schedule
# lookup inlined into it (locate's seven array arguments) costs no incref and decref a step
# (benchmarks/bench_batch_schedule.py).
_FLY = """
@numba.njit(cache=True, error_model='numpy', nogil=True, _nrt=False)
def fly(k, x0, u0, references, rates, followed, gains, weights, tables, speeds, altitudes,
        node_speeds, node_altitudes, triangles, cell_start, cell_triangles, trim_hv, low, high,
        step_sample, sign, band, record, limited, limited_any, end_sample, stop_step, stop_x,
        stop_d, peak, last_outside, last_error, max_error, history_x, history_u):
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
{remember_start}
        for s in range(steps):
{lookup}
            c = _update_point({controller_arguments})
{remember}
            clipped = False
{count}
            if clipped:
                limited_any[j] += 1
{advance}
            end_sample[j] = s
            e = _track_point({states})
{track}
            f = _follow_point({follow_arguments})
{follow}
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
    plant: BatchPlant,
    controller: BatchController,
    trackers: Sequence[_StepTracker],
    followed: Sequence[Sequence[tuple[int, float]]],
) -> Callable[..., None]:
    """The whole run of every sample in one compiled loop over samples and steps.

    Per sample: the derivative at the start (a refused start stops at step 0), then per step
    the schedule's gains at the sample's V and h (with a schedule), the controller's point
    function (:meth:`BatchController.update_rows`), the limit counts, the step metrics of
    each tracker (:class:`_StepTracker`), the largest error of each ``followed`` loop to its
    reference, the recorded history, and the plant's point function (RK4, the envelope and
    derivative checks) until the run ends or a step is refused: the loop of
    :func:`simulate_batch`, one sample at a time.
    """
    n, outputs = len(STATE_NAMES), len(OUTPUTS)
    states = [f'x_{i}' for i in range(n)]
    rates = [f'd_{i}' for i in range(n)]
    integrators = [f'z_{i}' for i in range(len(controller.loop_names))]
    previous = [f'p_{i}' for i in range(outputs)]
    multipliers = [f'k[{i}, j]' for i in range(plant.multipliers.shape[0])]
    bounds = [f'low[{i}]' for i in range(n)] + [f'high[{i}]' for i in range(n)]
    loops_count, gain_count = len(controller.loop_names), controller.gains.size
    shared = [f'references[s, {i}]' for i in range(loops_count)]
    shared += [f'rates[s, {i}]' for i in range(loops_count)]
    scheduled = controller.schedule is not None
    if scheduled:
        gains = [f'g_{i}' for i in range(gain_count)]
        gains_prev = [f'o_{i}' for i in range(gain_count)]
        states_prev, rates_prev = [f'xp_{i}' for i in range(n)], [f'dp_{i}' for i in range(n)]
        arguments = [*states, *rates, *states_prev, *rates_prev, *integrators, *previous]
        arguments += [*shared, *gains, *gains_prev]
    else:
        arguments = [*states, *rates, *integrators, *previous, *shared]
        arguments += [f'gains[{i}]' for i in range(gain_count)]
        arguments += [f'weights[{i}]' for i in range(controller.weights.size)]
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

    lookup, remember, remember_start = [], [], []
    if scheduled:
        # Controller.update looks the gains up at trim + (x - trim), the measured V and h.
        speed, altitude = STATE_NAMES.index('V'), STATE_NAMES.index('h')
        lookup = [
            'n0, n1, n2, n3, c0, c1, c2, c3 = _locate(speeds, altitudes, node_speeds, '
            'node_altitudes, triangles, cell_start, cell_triangles, '
            f'trim_hv[0] + (x_{speed} - trim_hv[0]), trim_hv[1] + (x_{altitude} - trim_hv[1]))',
        ]
        # Schedule.gains' sum, in its order: 0 + c0 g[n0] + ... + c3 g[n3].
        lookup += [
            f'g_{i} = 0.0 + c0 * tables[{i}, n0] + c1 * tables[{i}, n1] '
            f'+ c2 * tables[{i}, n2] + c3 * tables[{i}, n3]'
            for i in range(gain_count)
        ]
        # At the first step there is no previous measurement: no transfer (same gains).
        lookup += ['if s == 0:'] + [f'    o_{i} = g_{i}' for i in range(gain_count)]
        states_kept = [f'xp_{i} = x_{i}' for i in range(n)] + [f'dp_{i} = d_{i}' for i in range(n)]
        remember = [f'o_{i} = g_{i}' for i in range(gain_count)] + states_kept
        remember_start = [f'o_{i} = 0.0' for i in range(gain_count)] + states_kept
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
    follow = []
    for i in range(len(followed)):
        follow += [f'if abs(f[{i}]) > max_error[{i}, j]:', f'    max_error[{i}, j] = abs(f[{i}])']
    text = _FLY.format(
        start=block(8, [f'{states[i]} = x0[{i}]' for i in range(n)]),
        plant_arguments=', '.join([*states, 'u0[0]', 'u0[1]', *multipliers, *bounds]),
        good=2 * n,
        stop=stop(12),
        accept=accept(8),
        integrators=block(8, [f'{z} = 0.0' for z in integrators]),
        previous=block(8, [f'{p} = u0[{i}]' for i, p in enumerate(previous)]),
        lookup=block(12, lookup),
        controller_arguments=', '.join(arguments),
        remember=block(12, remember),
        remember_start=block(8, remember_start),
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
        track=block(12, track),
        follow_arguments=', '.join(
            [*states, *(f'followed[s, {i}]' for i in range(max(1, len(followed))))]
        ),
        follow=block(12, follow),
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

    def follow_errors(symbols: Mapping[str, Any]) -> list[Any]:
        # The error to the reference the law follows, as the scalar run's
        # measured(loop) - reference(loop).
        x = [symbols[f'x_{i}'] for i in range(n)]
        return [
            _weighted_sum(terms, x) - symbols[f'r_{i}'] for i, terms in enumerate(followed)
        ] or [0.0]

    reference_inputs = tuple(f'r_{i}' for i in range(max(1, len(followed))))
    lines = [
        f'from {plant.kernels.__name__} import _rates_point, _step_point',
        f'from {controller.kernels.__name__} import _update_point',
        '',
        "@numba.njit(cache=True, error_model='numpy')",
        *compiled.source(compiled.trace(errors, tuple(states)), '_track_point'),
        '',
        "@numba.njit(cache=True, error_model='numpy')",
        *compiled.source(
            compiled.trace(follow_errors, (*states, *reference_inputs)), '_follow_point'
        ),
    ]
    if scheduled:
        # The schedule's own lookup (hsv_controller.schedule), compiled as it is.
        lines += ['', 'import numpy as np']
        for function, inline in (
            (schedule_module.cell, True),
            (schedule_module.barycentric, False),
            (schedule_module.triangle_weights, False),
            (schedule_module.locate, True),
        ):
            option = ", inline='always'" if inline else ''
            lines += ['', '', f"@numba.njit(cache=True, error_model='numpy'{option})"]
            lines += inspect.getsource(function).splitlines()
        lines += ['', '_locate = locate']
    lines += text.splitlines()
    return compiled.module([lines], 'fly').fly


def reference_run(
    controller: Controller, scenario: Scenario, steps_total: int
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """The references the law follows at each step of ``scenario`` (deviations, the law's
    loop order) and their rates, (steps_total, loops) each, and the absolute references:
    the targets and shaping of the scalar ``controller`` (no plant: they depend on the
    commands alone), stepped as :func:`hsv_controller.simulation.simulate` steps them."""
    loops_count = len(controller.law_definition.loop_names)
    references = np.empty((steps_total, loops_count))
    rates = np.empty((steps_total, loops_count))
    absolute = np.empty((steps_total, loops_count))
    trim_references = controller.references
    due = scenario.steps_by_sample(controller.period)
    for k in range(steps_total):
        for step in due.get(k, ()):
            controller.set_target(step.loop, trim_references[step.loop] + step.delta, step.rate)
        references[k] = controller._reference
        rates[k] = controller._reference_rate
        absolute[k] = controller.reference_values()
        controller.advance_references()
    return references, rates, absolute


def simulate_batch(
    scenario: Scenario,
    uncertainties: Sequence[Uncertainty],
    gains: Gains = PAPER_GAINS,
    limits: ActuatorLimits | None = None,
    period: float = DEFAULT_PERIOD,
    trim_point: TrimPoint | None = None,
    envelope: Envelope | None = None,
    record: bool = False,
    schedule: Schedule | None = None,
    shaping: Shaping | None = None,
) -> BatchResult:
    """Run ``scenario`` for every Uncertainty in ``uncertainties`` at once (module doc).

    As :func:`hsv_controller.simulation.simulate`: the trim is the nominal one at the
    scenario's start (else the paper's flight condition) for all samples; steps and ramps;
    ``schedule`` (:class:`hsv_controller.schedule.Schedule`): each sample's gains follow its
    measured V and h (``gains`` serve at no step); ``shaping``
    (:class:`hsv_controller.reference_model.Shaping`): the references the law follows.
    """
    if trim_point is None:
        trim_point = start_trim(scenario)
    plant = BatchPlant(
        trim_point.model, uncertainties, trim_point.x, trim_point.u, period, envelope=envelope
    )
    count = len(plant.stops)
    scalar = Controller(
        trim_values(trim_point), gains, scenario.mode, limits, period, schedule, shaping
    )
    controller = BatchController(scalar)
    trim_references = scalar.references
    steps_total = scenario.sample_count(period) + 1
    ramps = any(step.rate for step in scenario.steps)
    # Step metrics need a step to measure; a ramp's error is the largest error below.
    trackers = {
        loop: _StepTracker(
            scenario, loop, period, trim_references[loop], count, scalar.law_definition
        )
        for loop in ([] if ramps else scenario.tracked_loops())
    }
    law = scalar.law_definition
    follows = law.mode(scenario.mode).follows
    followed_terms = [
        [(STATE_NAMES.index(s), w) for s, w in law.loop(loop).measured.items()] for loop in follows
    ]
    references, rates, absolute = reference_run(
        Controller(trim_values(trim_point), gains, scenario.mode, limits, period, None, shaping),
        scenario,
        steps_total,
    )
    followed = absolute[:, [law.loop_names.index(loop) for loop in follows]]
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
    # mutants: equivalent 1 -> 2 (a row beyond the followed loops' is never written nor read)
    max_error = np.zeros((max(1, len(follows)), count))
    shape = (count, steps_total) if record else (0, 0)
    history = {
        'x': np.full((*shape, len(STATE_NAMES)), np.nan),
        'u': np.full((*shape, len(OUTPUTS)), np.nan),
    }
    trim_state = scalar.trim
    _fly_kernel(plant, controller, tracked, followed_terms)(
        compiled.multiplier_rows(plant.uncertainty),
        np.asarray(trim_point.x, dtype=float),
        np.asarray(trim_point.u, dtype=float),
        references,
        rates,
        followed if follows else np.zeros((steps_total, 1)),
        controller.gains,
        controller.weights,
        controller.tables,
        *_lookup_arrays(schedule),
        np.array([trim_state['V'], trim_state['h']]),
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
        max_error,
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
        max_error={loop: max_error[i] for i, loop in enumerate(follows)},
        limited_samples=limited,
        limited_any=limited_any,
        period=period,
        history=history if record else None,
    )
