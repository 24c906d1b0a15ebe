"""Offline closed loop: the discrete controller and the nonlinear model, no ROS (docs/scenarios.md).

The plant is :class:`hsv_sim.plant.Plant`, the same object the ROS lockstep plant node steps,
and the controller is the node's, so the two runs agree bit for bit. With the plant at the
trim (x = trim.x, held command trim.u), for each sample k = 0 .. N at t_k = k T (T the
control period):

    1. apply the scenario's setpoint steps due at sample k (steps or ramps of the targets);
    2. u = controller.update(x, x'), x' = f(x, u_prev) (what the plant node publishes);
       record t_k, x, u, the references;
    3. plant.step(u): RK4 over T with u held; the run ends at the first state that is not
       finite or leaves the flight envelope (:class:`hsv_sim.plant.Stop`: when and why).

The trim is computed on the nominal model the scenario is flown on (at its start, else the
paper's flight condition, with its thrust law: :func:`start_trim`) and the run uses the model
with the uncertainty multipliers (the controller does not know the true CL and CD).
"""

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any, Protocol

import numpy as np
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.envelope import Envelope
from hsv_sim.plant import Plant, Stop
from hsv_sim.trim import TrimPoint, trim
from hsv_sim.vehicle import Uncertainty

from hsv_controller.control_law import OUTPUTS
from hsv_controller.controller import DEFAULT_PERIOD, ActuatorLimits, Controller, trim_values
from hsv_controller.gains import PAPER_GAINS, Gains
from hsv_controller.reference_model import Shaping
from hsv_controller.scenarios import Scenario
from hsv_controller.schedule import Schedule
from hsv_sim import paper_values

SETTLING_BAND = 0.02  # settling time: within 2 % of the step size for good
LIMIT_NAMES = ('delta_e', 'delta_e_rate', 'beta_c')


def paper_trim() -> TrimPoint:
    """Nominal trim at the paper's flight condition, V0 = 4500 m/s, h0 = 33 500 m."""
    return trim(paper_values.FLIGHT_CONDITION['speed'], paper_values.FLIGHT_CONDITION['altitude'])


def start_trim(scenario: Scenario) -> TrimPoint:
    """The nominal trim a scenario starts from: at its start (else the paper's flight
    condition), on the plant it is flown on (:meth:`Scenario.model`, its thrust law)."""
    start = getattr(scenario, 'start', None) or (
        paper_values.FLIGHT_CONDITION['speed'],
        paper_values.FLIGHT_CONDITION['altitude'],
    )
    speed, altitude = start
    return trim(speed, altitude, scenario.model())


class TrimCommand(Protocol):
    """What a result reads of its trim (a TrimPoint, or a view of a /hsv/trim message)."""

    @property
    def u(self) -> np.ndarray:
        """The trim command [delta_e, beta_c] (rad, -)."""
        ...


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """Samples k = 0 .. n-1 of a run, absolute values, SI and radians.

    t (n,) s; x (n, 7) the state at t_k; u (n, 2) the command applied on [t_k, t_k + T);
    unsaturated (n, 2) the law's command before the limits; references (n, 3) the absolute
    references the law follows (theta, h, V) at t_k (shaped, or the setpoints unshaped);
    targets (n, 3) the commanded targets there; theta_command (n,) the cascade's pitch
    command; limited (n, 3) bool, which of LIMIT_NAMES clipped the command at t_k.
    """

    scenario: Scenario
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    unsaturated: np.ndarray
    references: np.ndarray
    theta_command: np.ndarray
    limited: np.ndarray
    stop: Stop | None
    trim_point: TrimCommand
    gains: Gains
    uncertainty: Uncertainty
    controller: Controller
    targets: np.ndarray | None = None

    @property
    def completed(self) -> bool:
        return self.stop is None

    def state(self, name: str) -> np.ndarray:
        """The time history of one state, by name (STATE_NAMES)."""
        return self.x[:, STATE_NAMES.index(name)]

    def reference(self, loop: str) -> np.ndarray:
        """The absolute reference of a loop (what the law follows) at each sample."""
        return self.references[:, self.controller.law_definition.loop_names.index(loop)]

    def target(self, loop: str) -> np.ndarray:
        """The absolute commanded target of a loop at each sample (the reference if none)."""
        if self.targets is None:
            return self.reference(loop)
        return self.targets[:, self.controller.law_definition.loop_names.index(loop)]

    def measured(self, loop: str) -> np.ndarray:
        """The quantity a loop tracks (its c x, absolute), e.g. h, or theta - alpha."""
        total = np.zeros(self.t.size)
        for state, weight in self.controller.law_definition.loop(loop).measured.items():
            total += weight * self.state(state)
        return total

    def table(self) -> tuple[tuple[str, ...], np.ndarray]:
        """(column names, (n, 13) array): t, the states, the commands, the setpoints (SI/rad)."""
        names = (
            't',
            *STATE_NAMES,
            *OUTPUTS,
            *(f'{loop}_ref' for loop in self.controller.law_definition.loop_names),
        )
        return names, np.column_stack([self.t, self.x, self.u, self.references])


def simulate(
    scenario: Scenario,
    gains: Gains = PAPER_GAINS,
    uncertainty: Uncertainty | None = None,
    limits: ActuatorLimits | None = None,
    period: float = DEFAULT_PERIOD,
    trim_point: TrimPoint | None = None,
    envelope: Envelope | None = None,
    propagator: Callable[..., Any] | None = None,
    schedule: Schedule | None = None,
    shaping: Shaping | None = None,
) -> SimulationResult:
    """Run ``scenario`` (hsv_controller.scenarios.Scenario) in closed loop; see module doc.

    schedule: an :class:`hsv_controller.schedule.Schedule` the controller follows (the
    gains then change every sample with the measured V and h; ``gains`` serve at sample 0).
    shaping: the controller's :class:`hsv_controller.reference_model.Shaping` (None: unshaped).

    propagator(model, x, u, duration) -> x advances the plant over one period with u held;
    default RK4 with step hsv_sim.integrate.DEFAULT_STEP (one step per 0.01 s period).
    """
    if trim_point is None:
        trim_point = start_trim(scenario)
    uncertainty = uncertainty or Uncertainty()
    plant = Plant(
        trim_point.model.with_uncertainty(uncertainty),
        trim_point.x,
        trim_point.u,
        period,
        envelope=envelope,
        propagator=propagator,
    )
    controller = Controller(
        trim_values(trim_point),
        gains,
        scenario.mode,
        limits,
        period,
        schedule=schedule,
        shaping=shaping,
    )
    trim_references = controller.references

    count = scenario.sample_count(period) + 1
    # Rows as Python lists, made arrays once at the end: per sample, this loop is the offline
    # run's overhead beside the model and the law. Without ramps or shaping the references
    # change only at the scenario's steps.
    x_rows: list[Sequence[float]]
    u_rows: list[np.ndarray]
    unsaturated_rows: list[np.ndarray]
    theta_commands: list[float]
    reference_rows: list[list[float]]
    target_rows: list[list[float]]
    limited_rows: dict[int, list[bool]]
    x_rows, u_rows, unsaturated_rows, theta_commands = [], [], [], []
    reference_rows, target_rows, limited_rows = [], [], {}
    references = controller.reference_values()
    targets = references
    moving = controller.shaping.active or any(step.rate for step in scenario.steps)
    steps = scenario.steps_by_sample(period)
    for k in range(count):
        if plant.stop is not None:
            break
        due = steps.get(k)
        if due:
            for step in due:
                controller.set_target(step.loop, trim_references[step.loop] + step.delta, step.rate)
        if due or moving:
            references = controller.reference_values()
            targets = controller.target_values()
        x = plant.x_values
        u = controller.update(x, plant.derivative_values)
        record = controller.last_update
        assert record is not None  # update() has just set it
        x_rows.append(x)
        u_rows.append(u)
        unsaturated_rows.append(record.unsaturated)
        reference_rows.append(references)
        target_rows.append(targets)
        theta_commands.append(record.theta_command)
        if record.limited:
            limited_rows[k] = [name in record.limited for name in LIMIT_NAMES]
        if k + 1 < count:
            plant.step(u)
    recorded = len(x_rows)
    limited = np.zeros((recorded, len(LIMIT_NAMES)), dtype=bool)
    for k, row in limited_rows.items():
        limited[k] = row
    columns = {
        't': np.arange(recorded) * plant.period,
        'x': np.array(x_rows, dtype=float).reshape(recorded, len(STATE_NAMES)),
        'u': np.array(u_rows, dtype=float).reshape(recorded, 2),
        'unsaturated': np.array(unsaturated_rows, dtype=float).reshape(recorded, 2),
        'references': np.array(reference_rows, dtype=float).reshape(
            recorded, len(controller.law_definition.loops)
        ),
        'targets': np.array(target_rows, dtype=float).reshape(
            recorded, len(controller.law_definition.loops)
        ),
        'theta_command': np.array(theta_commands, dtype=float),
        'limited': limited,
    }
    return SimulationResult(
        scenario=scenario,
        **columns,
        stop=plant.stop,
        trim_point=trim_point,
        gains=gains,
        uncertainty=uncertainty,
        controller=controller,
    )


@dataclasses.dataclass(frozen=True)
class StepMetrics:
    """Step response of one output. Times in s, errors in the output's unit (rad, m, m/s).

    overshoot_pct: largest excursion beyond the final setpoint, in % of the step size.
    settling_s: time from the step until the output stays within 2 % of the step size of the
        setpoint for the rest of the run; None if it never does (or the run stopped).
    final_error: output minus setpoint at the last sample.
    """

    output: str
    step_time: float
    step_size: float
    overshoot_pct: float
    settling_s: float | None
    final_error: float

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def step_metrics(
    t: np.ndarray,
    output: np.ndarray,
    setpoint: np.ndarray,
    step_time: float,
    initial: float,
    name: str = '',
    completed: bool = True,
) -> StepMetrics:
    """Overshoot, 2 % settling time and final error of ``output`` for a step at ``step_time``.

    t, output, setpoint: arrays over the run; the step goes from ``initial`` to the setpoint
    at the last sample. Only samples at t >= step_time count.
    """
    t = np.asarray(t, dtype=float)
    after = t >= step_time
    target = float(setpoint[-1])
    size = target - initial
    error = np.asarray(output, dtype=float)[after] - target
    times = t[after]
    if size == 0.0 or times.size == 0:
        raise ValueError(f'no step to measure for {name or "output"}')
    overshoot = max(0.0, float(np.max(error * math.copysign(1.0, size)))) / abs(size) * 100.0
    outside = np.flatnonzero(np.abs(error) > SETTLING_BAND * abs(size))
    if not completed or (outside.size and outside[-1] == times.size - 1):
        settling = None
    elif outside.size == 0:
        settling = 0.0
    else:
        settling = float(times[outside[-1] + 1] - step_time)
    return StepMetrics(
        output=name,
        step_time=float(step_time),
        step_size=float(size),
        overshoot_pct=overshoot,
        settling_s=settling,
        final_error=float(error[-1]),
    )


def run_metrics(result: SimulationResult) -> dict[str, StepMetrics]:
    """Step metrics of every loop the scenario steps, keyed by loop ('theta', 'h', 'V')."""
    metrics = {}
    period = result.controller.period
    for loop in result.scenario.tracked_loops():
        steps = [s for s in result.scenario.steps if s.loop == loop]
        last = steps[-1]
        step_time = last.sample(period) * period
        before = result.t < step_time
        initial = (
            float(result.reference(loop)[before][-1])
            if np.any(before)
            else result.controller.trim_reference(loop)
        )
        if result.t.size == 0 or result.t[-1] < step_time:
            continue
        metrics[loop] = step_metrics(
            result.t,
            result.measured(loop),
            result.reference(loop),
            step_time,
            initial,
            name=loop,
            completed=result.completed,
        )
    return metrics


def actuator_summary(result: SimulationResult) -> dict[str, Any]:
    """Ranges of the commands and of alpha, and how often each limit clipped (SI/rad)."""
    delta_e, beta_c = result.u[:, 0], result.u[:, 1]
    alpha = result.state('alpha')
    trim_u = result.trim_point.u
    return {
        'delta_e_range': (float(np.min(delta_e)), float(np.max(delta_e))),
        'delta_e_peak_deviation': float(np.max(np.abs(delta_e - trim_u[0]))),
        'beta_c_range': (float(np.min(beta_c)), float(np.max(beta_c))),
        'beta_c_peak_deviation': float(np.max(np.abs(beta_c - trim_u[1]))),
        'alpha_range': (float(np.min(alpha)), float(np.max(alpha))),
        'limited_samples': {
            name: int(np.count_nonzero(result.limited[:, i])) for i, name in enumerate(LIMIT_NAMES)
        },
    }
