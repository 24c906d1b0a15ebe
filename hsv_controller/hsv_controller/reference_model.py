"""Reference shaping: the setpoint each loop follows, limited in rate and acceleration.

A flight controller does not hand a setpoint step to its loops: it moves the reference toward
the commanded target no faster than ``rate`` and accelerates it no harder than ``accel``
(docs/control_law.md, "Reference shaping"). Per followed loop the controller keeps

- the **target**: where the command says the reference should be, p (absolute, SI), with its
  rate w. A step sets p to its end value at once (w = 0); a ramp moves p toward its end value
  e at the commanded rate, p[k+1] = p[k] + w T, and stops exactly at e;
- the **shaped reference** r and its rate v, which the law follows (r in the errors, v in the
  derivative terms, Kd (v - y')).

Shaping off (``rate`` 0): r = p and v = w, so a step stays a step (the paper's behaviour) and
a ramp is flown as the ramp itself. Shaping on, every sample T (after the command of the
sample is computed, like the integrators)::

    d       = p - r,                     d_end = e - r
    v_des   = w + sign(d) min(sqrt(a |d|), k |d|)          follow the target
    v_des   = min(v_des, sign(d_end) min(sqrt(a |d_end|), k |d_end|))   brake before e
              (max(...) when d_end < 0)
    v_des   = clip(v_des, -rate, rate)
    v'      = v + clip(v_des - v, -a T, a T)
    r'      = r + T (v + v') / 2

The braking curve v = sqrt(a |d|) needs a deceleration of a / 2, half the acceleration
available, so the reference reaches its end value without overshoot; within a / k^2 of it
the approach is linear with k = 1 / (4 T) (a first-order decay that a sampled system follows
without chattering). A ramp slower than ``rate`` is followed without lag once the reference
has caught up; at its end the reference rounds the corner at the acceleration limit.
No ROS import.
"""

import dataclasses
import math
from collections.abc import Mapping

from hsv_controller import loops

# Units of the two limits of a loop whose reference has the unit u: u/s and u/s^2.
PARAMETER_SUFFIXES = ('rate_max', 'accel_max')

# Limits that a maneuver (docs/scheduling.md) is flown with: rates above the maneuvers' ramps
# (20 m/s, 5 m/s^2), accelerations that a pilot would not notice (0.2 g normal acceleration
# for the altitude loop: 2 m/s^2 at 4500 m/s turns the flight path by 0.025 deg/s).
RECOMMENDED = {
    'theta': (math.radians(5.0), math.radians(10.0)),
    'h': (50.0, 2.0),
    'V': (10.0, 1.0),
}
# The default accelerations, used when a loop's shaping is switched on by its rate alone.
DEFAULT_ACCELERATION = {loop: accel for loop, (_, accel) in RECOMMENDED.items()}


def parameter_names(loop: str) -> tuple[str, str]:
    """The controller parameters of ``loop``'s shaping: ('h_rate_max', 'h_accel_max')."""
    return tuple(f'{loop.lower()}_{suffix}' for suffix in PARAMETER_SUFFIXES)  # type: ignore[return-value]


def parameter_units(loop: str) -> tuple[str, str]:
    unit = loops.LAW.loop(loop).unit
    return f'{unit}/s', f'{unit}/s^2'


def _limit(name: str, value: object, positive: bool) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'{name} must be a number, not {value!r}')
    value = float(value)
    if not math.isfinite(value) or value < 0.0 or (positive and value == 0.0):
        relation = '> 0' if positive else '>= 0 (0: unshaped)'
        raise ValueError(f'{name} must be finite and {relation}, not {value:g}')
    return value


@dataclasses.dataclass(frozen=True)
class Shaping:
    """Per loop (by name) its (rate limit, acceleration limit), SI: u/s and u/s^2.

    A loop whose rate limit is 0 (or that is not listed) is unshaped: its reference is its
    target. The acceleration limit must be > 0.
    """

    limits: Mapping[str, tuple[float, float]] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        checked = {}
        for loop, pair in dict(self.limits).items():
            loops.LAW.loop(loop)  # ValueError for an unknown loop
            rate_name, accel_name = parameter_names(loop)
            rate, accel = pair
            checked[loop] = (_limit(rate_name, rate, False), _limit(accel_name, accel, True))
        object.__setattr__(self, 'limits', checked)

    def of(self, loop: str) -> tuple[float, float]:
        """(rate, accel) of ``loop``; rate 0 when unshaped."""
        return self.limits.get(loop, (0.0, DEFAULT_ACCELERATION.get(loop, 1.0)))

    @property
    def active(self) -> bool:
        return any(rate > 0.0 for rate, _ in self.limits.values())

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.limits.items())))


UNSHAPED = Shaping()


def recommended() -> Shaping:
    """The shaping that the maneuvers are flown with (:data:`RECOMMENDED`)."""
    return Shaping(RECOMMENDED)


def advance_target(value: float, rate: float, end: float, period: float) -> tuple[float, float]:
    """One sample of a target ramp: (next value, its rate), stopping exactly at ``end``."""
    if rate == 0.0:
        return value, 0.0
    following = value + rate * period
    if (end - following) * rate <= 0.0:  # reached (or passed) the end: stop on it
        return end, 0.0
    return following, rate


def _approach(distance: float, accel: float, gain: float) -> float:
    """The speed toward a point ``distance`` away: sqrt(a |d|), linear (k |d|) close to it."""
    size = abs(distance)
    speed = min(math.sqrt(accel * size), gain * size)
    # mutants: equivalent GtE -> Gt (at distance 0 the speed is 0.0 either way: -0.0 == 0.0)
    return speed if distance >= 0.0 else -speed


def shape(
    reference: float,
    speed: float,
    target: float,
    target_rate: float,
    end: float,
    limits: tuple[float, float],
    period: float,
) -> tuple[float, float]:
    """One sample of the shaped reference (module doc): (next reference, next rate)."""
    rate_max, accel = limits
    gain = 0.25 / period
    wanted = target_rate + _approach(target - reference, accel, gain)
    brake = _approach(end - reference, accel, gain)
    wanted = min(wanted, brake) if end >= reference else max(wanted, brake)
    wanted = min(max(wanted, -rate_max), rate_max)
    step = accel * period
    following = speed + min(max(wanted - speed, -step), step)
    return reference + period * 0.5 * (speed + following), following
