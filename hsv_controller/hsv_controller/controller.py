"""The discrete cascaded controller: the law of docs/control_law.md at a fixed sample period.

Around :func:`hsv_controller.control_law.evaluate` (the one definition of the law's algebra)
this module adds what a flight controller needs and the linear law does not have:

- sampling: one :meth:`Controller.update` per period T (default 0.01 s, 100 Hz); the command
  is held until the next update (zero-order hold). The integrators advance by forward Euler,
  z[k+1] = z[k] + T e[k], after the command of sample k has been computed;
- actuator limits (:class:`ActuatorLimits`): elevator deflection and rate, throttle range;
- anti-windup on every integrator (conditional integration): an integrator holds while a
  limit clips a command channel it drives in the direction that would deepen the clipping;
- bumpless change of gains and mode: the integrators are re-initialized so that the new law's
  unsaturated command equals the old one at the last measurement;
- reference shaping (:class:`hsv_controller.reference_model.Shaping`, optional): a setpoint is a
  target, stepped or ramped; each followed loop's reference moves toward it within rate and
  acceleration limits, and the law gets the reference and its rate (the derivative terms act
  on the rate error); unshaped (the default) the reference is the target itself;
- gain scheduling (:class:`hsv_controller.schedule.Schedule`, optional): every sample the gains
  are looked up at the measured V and h and changed bumplessly, as above, before the law runs;
- explicit state (:attr:`Controller.state`, :meth:`Controller.restore`).

Inputs are the absolute plant state x = [V, alpha, q, h, theta, beta, beta_dot] and its time
derivative; the derivative terms of the outer loops act on the measured rates h' = x'[3] and
V' = x'[0] (the trim is level flight, so their trim values are zero). Commands are absolute
[delta_e, beta_c] (rad, -). No ROS import: the controller node wraps exactly this class.
"""

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from hsv_sim.dynamics import BETA_C, DELTA_E, STATE_NAMES
from hsv_sim.trim import BETA_RANGE, TrimPoint

from hsv_controller import control_law, loops, reference_model
from hsv_controller.control_law import OUTPUTS
from hsv_controller.gains import Gains
from hsv_controller.reference_model import UNSHAPED, Shaping

if TYPE_CHECKING:
    from hsv_controller.schedule import Schedule

DEFAULT_PERIOD = 0.01  # s (100 Hz)
TRIM_KEYS = (*STATE_NAMES[:6], *OUTPUTS)  # V, alpha, q, h, theta, beta, delta_e, beta_c
# The scheduling variables, V and h: their index in x (and in y, whose first entries follow x).
_SPEED, _ALTITUDE = STATE_NAMES.index('V'), STATE_NAMES.index('h')
RIGID_BODY_STATES = len(loops.RIGID_BODY_STATES)  # V, alpha, q, h, theta: the law measures these


def _finite_pair(name: str, value: Sequence[float]) -> tuple[float, float]:
    low, high = (float(v) for v in value)
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise ValueError(f'{name} limits must be finite with low < high, not {value!r}')
    return low, high


@dataclasses.dataclass(frozen=True)
class ActuatorLimits:
    """Actuator limits, absolute, SI and radians.

    delta_e: elevator deflection range, rad. Default +/-20 deg: the paper's runs need at most
        about 11 deg (the 50 m altitude step through Kp_h Kp_theta), and the Wang-Stengel
        aerodynamic fit is not trusted far beyond that.
    delta_e_rate: elevator rate limit, rad/s. Default 60 deg/s, a typical electro-hydraulic
        surface actuator. The paper's steps demand a jump of the elevator in one sample
        (Kp_theta times the step in the pitch command), so this limit is active for a few
        samples after every setpoint step; anti-windup holds the integrators meanwhile.
    beta_c: throttle (fuel-air ratio command) range, -. Default the engine range of the trim,
        hsv_sim.trim.BETA_RANGE = (0, 2).
    """

    delta_e: tuple = (math.radians(-20.0), math.radians(20.0))
    delta_e_rate: float = math.radians(60.0)
    beta_c: tuple = BETA_RANGE

    def __post_init__(self) -> None:
        object.__setattr__(self, 'delta_e', _finite_pair('delta_e', self.delta_e))
        object.__setattr__(self, 'beta_c', _finite_pair('beta_c', self.beta_c))
        rate = self.delta_e_rate
        if isinstance(rate, bool) or not isinstance(rate, int | float):
            raise ValueError(f'delta_e_rate must be a number, not {rate!r}')
        if not (math.isfinite(rate) and rate > 0.0):
            raise ValueError(f'delta_e_rate must be finite and > 0, not {rate}')

    def contains(self, command: Sequence[float] | np.ndarray) -> bool:
        """True if the absolute command [delta_e, beta_c] lies inside the deflection ranges."""
        return (
            self.delta_e[0] <= command[DELTA_E] <= self.delta_e[1]
            and self.beta_c[0] <= command[BETA_C] <= self.beta_c[1]
        )

    def apply(
        self,
        command: Sequence[float] | np.ndarray,
        previous: Sequence[float] | np.ndarray,
        period: float,
    ) -> tuple[np.ndarray, tuple[str, ...]]:
        """Clip ``command`` (absolute) to the ranges, then the elevator to the rate limit.

        previous: the command applied one period (s) earlier. Returns (applied, active): the
        applied command and the names of the limits that clipped it ('delta_e',
        'delta_e_rate', 'beta_c'). Clipping the range first keeps the result inside the range
        whenever ``previous`` is.
        """
        applied, active = self.apply_values(command, previous, period)
        return np.array(applied), active

    def apply_values(
        self,
        command: Sequence[float] | np.ndarray,
        previous: Sequence[float] | np.ndarray,
        period: float,
    ) -> tuple[list[float], tuple[str, ...]]:
        """:meth:`apply` on plain floats: (applied as a list [delta_e, beta_c], active)."""
        delta_e = min(max(command[DELTA_E], self.delta_e[0]), self.delta_e[1])
        active: tuple[str, ...] = () if delta_e == command[DELTA_E] else ('delta_e',)
        step = self.delta_e_rate * period
        rate_limited = min(max(delta_e, previous[DELTA_E] - step), previous[DELTA_E] + step)
        if rate_limited != delta_e:
            active += ('delta_e_rate',)
        beta_c = min(max(command[BETA_C], self.beta_c[0]), self.beta_c[1])
        if beta_c != command[BETA_C]:
            active += ('beta_c',)
        applied = [0.0, 0.0]
        applied[DELTA_E], applied[BETA_C] = rate_limited, beta_c
        return applied, active


@dataclasses.dataclass(frozen=True)
class ControllerState:
    """Everything that determines the controller's future commands (absolute, SI/rad).

    integrators: (int e_theta, int e_h, int e_V), rad s, m s, m.
    command: the last applied [delta_e, beta_c] (the rate limit starts from it).
    references: absolute references the law follows (theta, h, V), rad, m, m/s.
    measurement: the last measurement y (deviations, the law's measurement_names) or None before
        the first update; bumpless transfer evaluates the old and new law at it.
    reference_rates: the references' rates (rad/s, m/s, m/s^2); None: zero.
    targets: per loop (value, rate, end) of the commanded target (absolute); None: each at
        its reference, at rest.
    """

    integrators: tuple
    command: tuple
    references: tuple
    measurement: tuple | None
    gains: Gains
    mode: str
    freeze_integrators: bool = False
    reference_rates: tuple | None = None
    targets: tuple | None = None


class UpdateRecord(NamedTuple):
    """What one update computed, for recording and diagnostics (absolute, SI/rad).

    A named tuple: immutable like a frozen dataclass, and made every sample at a tenth of
    its cost.
    """

    unsaturated: np.ndarray  # the law's command [delta_e, beta_c] before the limits
    command: np.ndarray  # the applied command
    theta_command: float  # rad, the pitch command of the cascade
    errors: tuple  # (e_theta, e_h, e_V): rad, m, m/s
    limited: tuple  # names of the limits that clipped the command
    held: tuple  # names of the integrators that anti-windup (or a freeze) held
    clamped: tuple = ()  # schedule axes ('V', 'h') clamped at the edge gains this sample


def _check_trim(trim_values: Mapping[str, float]) -> dict[str, float]:
    missing = [key for key in TRIM_KEYS if key not in trim_values]
    if missing:
        raise ValueError(f'trim values lack {missing}; need {list(TRIM_KEYS)}')
    values = {key: float(trim_values[key]) for key in TRIM_KEYS}
    bad = [key for key, value in values.items() if not math.isfinite(value)]
    if bad:
        raise ValueError(f'trim values {bad} are not finite')
    return values


def _check_values(name: str, value: Sequence[float] | np.ndarray, size: int) -> list[float]:
    """``value`` as a list of ``size`` finite floats, else ValueError saying why."""
    # Plain floats: on the controller's hot path (twice per sample) numpy's checks cost more
    # than the law itself.
    if type(value) is np.ndarray and value.dtype == np.float64 and value.ndim == 1:
        values = value.tolist()  # the plant's arrays: floats already, converted at once
    else:
        try:
            values = list(map(float, value))
        except (TypeError, ValueError):
            raise ValueError(
                f'{name} must have {size} elements, not shape {np.shape(value)}'
            ) from None
    if len(values) != size:
        raise ValueError(f'{name} must have {size} elements, not shape ({len(values)},)')
    if not all(map(math.isfinite, values)):
        raise ValueError(f'{name} is not finite: {values}')
    return values


def _check_vector(name: str, value: Sequence[float] | np.ndarray, size: int) -> np.ndarray:
    """:func:`_check_values` as a float array."""
    return np.array(_check_values(name, value, size))


class Controller:
    """The cascaded law of docs/control_law.md, sampled every ``period`` s, with limits.

    trim_values: mapping with keys V, alpha, q, h, theta, beta, delta_e, beta_c (absolute
    trim, SI/rad); gains: :class:`hsv_controller.gains.Gains`; mode: 'pitch' or 'altitude'.
    The references start at the trim. Set ``freeze_integrators`` to hold every integrator
    (for example while the plant state is stale). With a ``schedule`` the gains follow the
    measured V and h every sample (``gains`` serve until the first measurement). ``shaping``
    (:class:`hsv_controller.reference_model.Shaping`) limits the references' rate and
    acceleration; default unshaped.
    """

    _bound_law: control_law.BoundLaw  # the law of (gains, mode), bound by _set_law
    last_update: 'UpdateRecord | None'  # what the last update computed (None: no update yet)

    def __init__(
        self,
        trim_values: Mapping[str, float],
        gains: Gains,
        mode: str = 'altitude',
        limits: ActuatorLimits | None = None,
        period: float = DEFAULT_PERIOD,
        schedule: 'Schedule | None' = None,
        shaping: Shaping | None = None,
    ) -> None:
        self._trim = _check_trim(trim_values)
        if isinstance(period, bool) or not isinstance(period, int | float):
            raise ValueError(f'period must be a number, not {period!r}')
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f'period must be finite and > 0, not {period}')
        self.period = float(period)
        self.limits = ActuatorLimits() if limits is None else limits
        self._trim_state = np.array([self._trim[k] for k in STATE_NAMES[:RIGID_BODY_STATES]])
        self._trim_state_values = self._trim_state.tolist()
        # The trim value of each loop's measured quantity, and the rates the law measures:
        # per loop with a derivative gain, the (index into x', weight) of c x'.
        self.law_definition = (
            gains.law if isinstance(gains, Gains) else loops.LAW
        )  # the law it flies
        self._loop_names = self.law_definition.loop_names
        self._trim_references = np.array(
            [loop.trim_value(self._trim) for loop in self.law_definition.loops]
        )
        self._trim_reference_values = self._trim_references.tolist()
        self._rates = [
            [(STATE_NAMES.index(state), weight) for state, weight in loop.measured.items()]
            for loop in self.law_definition.loops
            if loop.derivative
        ]
        self._transfer_order = transfer_order(self.law_definition)
        self._trim_command = np.array([self._trim[k] for k in OUTPUTS])
        self._trim_command_values = self._trim_command.tolist()
        if not self.limits.contains(self._trim_command):
            raise ValueError(
                f'trim command {self._trim_command.tolist()} lies outside the actuator limits'
            )
        self._check_gains(gains)
        control_law.check_mode(mode, self.law_definition)
        self._set_law(gains, mode)
        self.schedule = schedule
        self.shaping = shaping
        self.freeze_integrators = False
        self.reset()

    # -- configuration -------------------------------------------------------------------

    @property
    def gains(self) -> Gains:
        return self._gains

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def trim(self) -> dict[str, float]:
        """The absolute trim values (a copy of the mapping given at construction)."""
        return dict(self._trim)

    @property
    def shaping(self) -> Shaping:
        """The reference shaping in force (:class:`hsv_controller.reference_model.Shaping`)."""
        return self._shaping

    @shaping.setter
    def shaping(self, shaping: Shaping | None) -> None:
        shaping = UNSHAPED if shaping is None else shaping
        if not isinstance(shaping, Shaping):
            raise ValueError(f'shaping must be a Shaping, not {type(shaping).__name__}')
        self._shaping = shaping
        # Per loop its limits, or None when unshaped (read every sample).
        self._shaping_limits = [
            limits if limits[0] > 0.0 else None for limits in map(shaping.of, self._loop_names)
        ]
        if hasattr(self, '_targets'):  # while running: an unshaped reference joins its target
            for i, limits in enumerate(self._shaping_limits):
                if limits is None:
                    self._reference[i], self._reference_rate[i] = self._targets[i][:2]

    @property
    def references(self) -> dict[str, float]:
        """Absolute references the law follows {'theta': rad, 'h': m, 'V': m/s}."""
        return dict(zip(self._loop_names, self.reference_values(), strict=True))

    def reference_values(self) -> list[float]:
        """The absolute references as a list of floats, in the law's loop order (rad, m, m/s)."""
        return [
            trim + r for trim, r in zip(self._trim_reference_values, self._reference, strict=True)
        ]

    def reference_rates(self) -> list[float]:
        """The references' rates as a list of floats, in the law's loop order (rad/s, m/s,
        m/s^2)."""
        return list(self._reference_rate)

    def target_values(self) -> list[float]:
        """The commanded targets (absolute, in the law's loop order): where the references are
        going."""
        return [
            trim + value
            for trim, (value, _, _) in zip(self._trim_reference_values, self._targets, strict=True)
        ]

    def trim_reference(self, loop: str) -> float:
        """The trim value of what ``loop`` tracks (absolute; e.g. trim h, or trim theta - alpha)."""
        names = self._loop_names
        if loop not in names:
            raise ValueError(f'unknown reference loop {loop!r}; choose one of {list(names)}')
        return float(self._trim_references[names.index(loop)])

    def set_reference(self, loop: str, absolute_value: float) -> None:
        """Set the absolute setpoint of ``loop`` ('theta', 'h' or 'V'): a step of its target
        (unshaped, of its reference at once)."""
        self.set_target(loop, absolute_value)

    def set_target(self, loop: str, absolute_value: float, rate: float = 0.0) -> None:
        """Command ``loop``'s target to ``absolute_value``: a step (``rate`` 0) or a ramp
        from where the target is now, at ``rate`` > 0 (unit of the loop per s)."""
        names = self._loop_names
        if loop not in names:
            raise ValueError(f'unknown reference loop {loop!r}; choose one of {list(names)}')
        value = float(absolute_value)
        if not math.isfinite(value):
            raise ValueError(f'reference {loop} must be finite, not {absolute_value!r}')
        rate = float(rate)
        if not (math.isfinite(rate) and rate >= 0.0):
            raise ValueError(f'reference {loop} rate must be finite and >= 0, not {rate!r}')
        index = names.index(loop)
        end = value - self._trim_reference_values[index]
        current = self._targets[index][0]
        if rate == 0.0 or current == end:
            self._targets[index] = (end, 0.0, end)
        else:
            self._targets[index] = (current, math.copysign(rate, end - current), end)
        if self._shaping_limits[index] is None:  # unshaped: the reference is the target
            self._reference[index], self._reference_rate[index] = self._targets[index][:2]

    def set_gains(self, gains: Gains) -> None:
        """Change the gains while running, bumplessly (see :meth:`_transfer`)."""
        self._check_gains(gains)
        self._transfer(gains, self._mode)

    def set_mode(self, mode: str) -> None:
        """Change the mode ('pitch' or 'altitude') while running, bumplessly."""
        control_law.check_mode(mode, self.law_definition)
        self._transfer(self._gains, mode)

    def _check_gains(self, gains: Gains) -> None:
        if not isinstance(gains, Gains):
            raise ValueError(f'gains must be a Gains, not {type(gains).__name__}')
        if hasattr(self, 'law_definition') and gains.law != self.law_definition:
            raise ValueError(
                f'gains of another law (loops {list(gains.law.loop_names)}); this controller '
                f'flies loops {list(self.law_definition.loop_names)}'
            )

    # -- state ---------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to trim: integrators zero, references and last command at trim."""
        # Plain floats (read and written element by element every sample).
        self._integrators = [0.0] * len(self._loop_names)
        self._reference = [0.0] * len(self._loop_names)
        self._reference_rate = [0.0] * len(self._loop_names)
        self._targets = [(0.0, 0.0, 0.0)] * len(self._loop_names)  # (value, rate, end), deviations
        self._command = self._trim_command_values.copy()
        self._measurement: list[float] | np.ndarray | None = None
        self.last_update = None

    @property
    def integrators(self) -> tuple[float, ...]:
        """(int e_theta, int e_h, int e_V): rad s, m s, m."""
        return tuple(float(v) for v in self._integrators)

    @property
    def state(self) -> ControllerState:
        return ControllerState(
            integrators=self.integrators,
            command=tuple(float(v) for v in self._command),
            references=tuple(self.references[loop] for loop in self._loop_names),
            measurement=None
            if self._measurement is None
            else tuple(float(v) for v in self._measurement),
            gains=self._gains,
            mode=self._mode,
            freeze_integrators=bool(self.freeze_integrators),
            reference_rates=tuple(self._reference_rate),
            targets=tuple(
                (trim + value, rate, trim + end)
                for trim, (value, rate, end) in zip(
                    self._trim_reference_values, self._targets, strict=True
                )
            ),
        )

    def restore(self, state: ControllerState) -> None:
        """Continue from a :class:`ControllerState` saved by :attr:`state`."""
        self._check_gains(state.gains)
        control_law.check_mode(state.mode, self.law_definition)
        count = len(self._loop_names)
        integrators = _check_values('integrators', state.integrators, count)
        command = _check_values('command', state.command, len(OUTPUTS))
        references = _check_values('references', state.references, len(self._loop_names))
        rates = (
            [0.0] * len(self._loop_names)
            if state.reference_rates is None
            else _check_values('reference rates', state.reference_rates, len(self._loop_names))
        )
        targets: list[tuple[float, ...]]
        if state.targets is None:
            targets = [(r, 0.0, r) for r in references]
        else:
            if len(state.targets) != len(self._loop_names):
                raise ValueError(f'targets must have {len(self._loop_names)} entries')
            targets = [tuple(_check_values('target', t, 3)) for t in state.targets]
        measurement = (
            None
            if state.measurement is None
            else _check_vector(
                'measurement', state.measurement, len(self.law_definition.measurement_names)
            )
        )
        self._set_law(state.gains, state.mode)
        self._integrators = integrators
        self._command = command
        self._reference = [
            r - trim for r, trim in zip(references, self._trim_reference_values, strict=True)
        ]
        self._reference_rate = rates
        self._targets = [
            (value - trim, rate, end - trim)
            for (value, rate, end), trim in zip(targets, self._trim_reference_values, strict=True)
        ]
        self._measurement = measurement
        self.freeze_integrators = bool(state.freeze_integrators)

    # -- the law -------------------------------------------------------------------------

    def measurement(
        self, x: Sequence[float] | np.ndarray, x_dot: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """y of the law's measurement_names: rigid-body state deviations, then h' and V'."""
        return np.array(self._measure(x, x_dot))

    def _measure(
        self, x: Sequence[float] | np.ndarray, x_dot: Sequence[float] | np.ndarray
    ) -> list[float]:
        """:meth:`measurement` as a list of floats (the update's hot path)."""
        x = _check_values('state x', x, len(STATE_NAMES))
        x_dot = _check_values('state derivative x_dot', x_dot, len(STATE_NAMES))
        # x has 7 entries, the trim the 5 rigid-body states: zip stops at those.
        y = [value - trim for value, trim in zip(x, self._trim_state_values, strict=False)]
        for terms in self._rates:
            if len(terms) == 1 and terms[0][1] == 1.0:
                y.append(x_dot[terms[0][0]])
                continue
            rate = 0.0
            for index, weight in terms:
                rate += weight * x_dot[index]
            y.append(rate)
        return y

    def law(
        self,
        y: Sequence[float] | np.ndarray,
        integrators: Sequence[float] | np.ndarray | None = None,
    ) -> control_law.LawOutput:
        """The unsaturated law at measurement y (control_law.evaluate, deviations)."""
        if integrators is not None:
            return control_law.evaluate(
                self._gains, self._mode, y, integrators, self._reference, self._reference_rate
            )
        return control_law.evaluate_bound(
            self._bound_law, y, self._integrators, self._reference, self._reference_rate
        )

    def update(
        self, x: Sequence[float] | np.ndarray, x_dot: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """The absolute command [delta_e, beta_c] for state x (absolute) and its derivative.

        Computes the law, applies the limits, then advances the integrators by one period
        (those not held by anti-windup or ``freeze_integrators``).
        """
        y = self._measure(x, x_dot)
        clamped: tuple[str, ...] = ()
        if self.schedule is not None:
            # V and h as measured (y is relative to the trim); the change is bumpless at
            # the previous measurement, where the old gains made the last command.
            speed = self._trim_state_values[_SPEED] + y[_SPEED]
            altitude = self._trim_state_values[_ALTITUDE] + y[_ALTITUDE]
            scheduled, clamped = self.schedule.gains(speed, altitude)
            if scheduled != self._gains:
                self._transfer(scheduled, self._mode)
        commands, references, errors, _ = self.law(y)
        unsaturated = self._trim_command_values.copy()
        unsaturated[DELTA_E] += commands[DELTA_E]
        unsaturated[BETA_C] += commands[BETA_C]
        applied, limited = self.limits.apply_values(unsaturated, self._command, self.period)
        held = self._advance_integrators(
            errors, [u - c for u, c in zip(unsaturated, applied, strict=True)]
        )
        self._command = applied
        self._measurement = y
        self.advance_references()
        command = np.array(applied)
        self.last_update = UpdateRecord(
            np.array(unsaturated),
            command,
            self._trim['theta'] + references[self._theta_index],
            errors,  # floats: the law on the floats of y, z and r
            limited,
            held,
            clamped,
        )
        return command.copy()

    def advance_references(self) -> None:
        """Targets and shaped references one period on (reference_model): :meth:`update`
        calls it after the command of the sample, like the integrators; a replay of the
        references without a plant calls it alone."""
        period = self.period
        for i, (value, rate, end) in enumerate(self._targets):
            limits = self._shaping_limits[i]
            if limits is None:
                if rate == 0.0:
                    continue  # a step target at rest: its reference is already on it
                value, rate = reference_model.advance_target(value, rate, end, period)
                self._targets[i] = (value, rate, end)
                self._reference[i], self._reference_rate[i] = value, rate
                continue
            self._reference[i], self._reference_rate[i] = reference_model.shape(
                self._reference[i], self._reference_rate[i], value, rate, end, limits, period
            )
            if rate != 0.0:
                self._targets[i] = (*reference_model.advance_target(value, rate, end, period), end)

    def _advance_integrators(
        self, errors: Sequence[float], excess: Sequence[float]
    ) -> tuple[str, ...]:
        """z += T e, except where held; returns the names of the held integrators.

        Integrator i drives command channel c with the weight Dz[c, i] (the law's matrix).
        It holds when it drives no channel (its gain is zero: running it would only store a
        number that a later gain change must undo), when the controller is frozen, or when a
        limit clips a channel it drives (excess = unsaturated - applied != 0) and its
        integrand pushes that channel further the same way.
        """
        frozen, period, integrators = self.freeze_integrators, self.period, self._integrators
        if not frozen and not any(excess):
            # No limit clipped (the usual sample): only the integrators that drive nothing hold.
            for i in self._driving_integrators:
                integrators[i] += period * errors[i]
            return self._idle_integrators
        held = []
        for i, (loop, weights) in enumerate(self._integrator_weights):
            error = errors[i]
            if (
                frozen
                or not any(weights)
                or any(
                    weight * error * channel_excess > 0.0
                    for weight, channel_excess in zip(weights, excess, strict=True)
                )
            ):
                held.append(loop)
            else:
                integrators[i] += period * error
        return tuple(held)

    def _transfer(self, gains: Gains, mode: str) -> None:
        """Switch to (gains, mode) keeping the unsaturated command continuous (bumpless).

        At the last measurement y the old law gives a pitch command and commands; the new
        law is made to give the same by re-initializing, in turn, each loop's integrator so that
        what the loop drives stays continuous, outer loops first (law.evaluation_order(): int
        e_h the pitch command, int e_V the throttle, int e_theta the elevator, which absorbs
        the rest). The law is affine in each integrator,
        so one evaluation at z and one at z + unit vector give the exact correction. An
        output whose integrator has zero weight in the new law cannot be kept continuous:
        it steps (the elevator then moves at its rate limit, the engine lags the throttle).
        """
        if self._measurement is not None:
            self._integrators = transfer_integrators(
                self._bound_law,
                control_law.bind(gains, mode),
                self._transfer_order,
                self._measurement,
                self._integrators,
                self._reference,
                self._reference_rate,
            )
        self._set_law(gains, mode)

    def _set_law(self, gains: Gains, mode: str) -> None:
        self._gains, self._mode = gains, mode
        self._law = control_law.law_matrices(gains, mode)
        self._bound_law = control_law.bind(gains, mode)
        # Per loop, column i of Dz as plain floats: the weights with which integrator i drives
        # the command channels, read every sample by the anti-windup test.
        self._theta_index = self._loop_names.index('theta')
        self._integrator_weights = [
            (loop, tuple(self._law.Dz[:, i].tolist())) for i, loop in enumerate(self._loop_names)
        ]
        self._driving_integrators = [
            i for i, (_, weights) in enumerate(self._integrator_weights) if any(weights)
        ]
        self._idle_integrators = tuple(
            loop for loop, weights in self._integrator_weights if not any(weights)
        )


def transfer_order(law: loops.LawDefinition) -> tuple[tuple[int, str], ...]:
    """(integrator index, what it keeps continuous) per loop, in the order of a bumpless
    transfer (:func:`transfer_integrators`): ``law.evaluation_order()``, outer loops first."""
    names = law.loop_names
    return tuple((names.index(loop.name), loop.drives) for loop in law.evaluation_order())


def _choose(condition: Any, if_true: Any, if_false: Any) -> Any:
    return if_true if condition else if_false


def transfer_integrators(
    old_law: control_law.BoundLaw,
    new_law: control_law.BoundLaw,
    order: Sequence[tuple[int, str]],
    y: control_law.Vector,
    z: control_law.Vector,
    r: control_law.Vector,
    v: control_law.Vector,
    choose: Callable[[Any, Any, Any], Any] = _choose,
) -> list[Any]:
    """The integrators with which ``new_law`` gives the unsaturated outputs ``old_law`` gives
    at (y, z, r, v) (bound laws, deviations): bumpless transfer (``Controller._transfer``).

    Per (index, target) of ``order`` (:func:`transfer_order`) the law is affine in z[index],
    so one evaluation at z and one at z + unit vector give the exact correction; a target
    whose integrator has zero weight (slope 0) keeps z[index]. ``choose(condition, a, b)``
    selects (numpy.where where the values are traced for the batch simulator, which runs
    this same code).
    """
    old = control_law.evaluate_bound(old_law, y, z, r, v)
    z = list(z)
    for index, target in order:
        new = control_law.evaluate_bound(new_law, y, z, r, v)
        shifted = list(z)
        shifted[index] = z[index] + 1.0
        slope = control_law.evaluate_bound(new_law, y, shifted, r, v).value(target)
        slope -= new.value(target)
        moves = slope != 0.0
        correction = (old.value(target) - new.value(target)) / choose(moves, slope, 1.0)
        z[index] = choose(moves, z[index] + correction, z[index])
    return z


def trim_values(trim_point: TrimPoint) -> dict[str, float]:
    """The trim mapping :class:`Controller` takes, from a :class:`hsv_sim.trim.TrimPoint`."""
    values = dict(zip(STATE_NAMES[:6], (float(v) for v in trim_point.x[:6]), strict=True))
    values['delta_e'] = float(trim_point.u[DELTA_E])
    values['beta_c'] = float(trim_point.u[BETA_C])
    return values


__all__ = [
    'ActuatorLimits',
    'Controller',
    'ControllerState',
    'UpdateRecord',
    'transfer_integrators',
    'transfer_order',
    'trim_values',
]
