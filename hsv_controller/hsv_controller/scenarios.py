"""Named setpoint scenarios of the paper (docs/scenarios.md), as data.

A scenario is a mode, a duration and a list of setpoint steps (time, loop, delta), where
delta is the new setpoint minus its trim value (rad for theta, m for h, m/s for V). A step
is applied at the first control sample k with k T >= time (T the control period), before
the command of that sample is computed. The offline simulation and the ROS controller node
both apply steps through :meth:`Scenario.steps_between`, with the sample index
k = round(t / T) of the state's time stamp, so the two runs see the same setpoints on the
same samples.

- 'pitch-step': theta_d = trim + 2 deg at t = 2 s, pitch mode (augmentation and pitch loop),
  throttle held at trim; 10 s, as in Fig. 6. With the throttle at trim there is no level
  equilibrium: V and h drift.
- 'altitude-velocity': h_d = trim + 50 m and V_d = trim + 30 m/s at t = 0 s, all loops, 100 s,
  as in Figs. 7-8 (the paper shows the response from the command on).
- 'envelope-transit': a maneuver across the envelope (docs/scheduling.md), altitude mode,
  400 s: V_d ramps +1000 m/s (4500 -> 5500 m/s) over 20..220 s at constant altitude, then
  h_d ramps +3 km (33.5 -> 36.5 km) over 220..370 s; ramps are staircases of steps every
  RAMP_INTERVAL s (5 m/s and 100 m each).
"""

import dataclasses
import math

from hsv_controller import loops
from hsv_controller.control_law import check_mode
from hsv_controller.loops import LawDefinition

# Steps whose time lies within this fraction of a period below a sample belong to that sample
# (so that 0.3 s is sample 30 at T = 0.01 s although 0.3 / 0.01 = 29.999999999999996).
_SAMPLE_TOLERANCE = 1e-9


@dataclasses.dataclass(frozen=True)
class SetpointStep:
    """At ``time`` (s) the setpoint of ``loop`` becomes trim + ``delta`` (rad, m or m/s)."""

    time: float
    loop: str
    delta: float

    def __post_init__(self):
        for name in ('time', 'delta'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'step {name} must be finite, not {getattr(self, name)}')
        if self.time < 0.0:
            raise ValueError(f'step time must be >= 0, not {self.time}')

    def sample(self, period):
        """Index of the first sample k with k period >= time."""
        return math.ceil(self.time / period - _SAMPLE_TOLERANCE)


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str
    mode: str
    duration: float  # s
    steps: tuple  # SetpointStep, in time order
    description: str = ''
    # The law whose loops and modes it names (its steps' loops are checked against it).
    law: LawDefinition = dataclasses.field(default=loops.LAW, repr=False, compare=False)

    def __post_init__(self):
        check_mode(self.mode, self.law)
        for step in self.steps:
            self.law.loop(step.loop)  # ValueError naming the loops
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f'duration must be finite and > 0, not {self.duration}')
        object.__setattr__(self, 'steps', tuple(sorted(self.steps, key=lambda s: s.time)))

    def with_duration(self, duration):
        return dataclasses.replace(self, duration=float(duration))

    def sample_count(self, period):
        """Number of control periods in the run; samples k = 0 .. sample_count inclusive."""
        return max(1, round(self.duration / period))

    def steps_between(self, previous_sample, sample, period):
        """The steps due at samples previous_sample < k <= sample, in time order.

        Start with previous_sample = -1; a step at time 0 is then due at sample 0.
        """
        return [s for s in self.steps if previous_sample < s.sample(period) <= sample]

    def steps_by_sample(self, period):
        """{k: the steps due at sample k, in time order}: :meth:`steps_between` (k - 1, k)
        for every k at once (a run looks its sample up instead of scanning every step)."""
        due: dict[int, list] = {}
        for step in self.steps:
            due.setdefault(step.sample(period), []).append(step)
        return due

    def tracked_loops(self):
        """The loops whose setpoint the scenario steps, in the law's loop order."""
        stepped = {s.loop for s in self.steps}
        return tuple(loop for loop in self.law.loop_names if loop in stepped)


RAMP_INTERVAL = 1.0  # s between the steps of a ramp


def ramp(loop, start, end, delta_from, delta_to, interval=RAMP_INTERVAL):
    """Setpoint steps that take ``loop`` from trim + delta_from to trim + delta_to linearly
    between ``start`` and ``end`` (s), one step every ``interval`` s (the last at ``end``)."""
    count = max(1, round((end - start) / interval))
    return tuple(
        SetpointStep(
            start + k * (end - start) / count,
            loop,
            delta_from + k * (delta_to - delta_from) / count,
        )
        for k in range(1, count + 1)
    )


SCENARIOS = {
    'pitch-step': Scenario(
        name='pitch-step',
        mode='pitch',
        duration=10.0,
        steps=(SetpointStep(2.0, 'theta', math.radians(2.0)),),
        description='pitch setpoint +2 deg at t = 2 s, throttle at trim (paper Fig. 6)',
    ),
    'altitude-velocity': Scenario(
        name='altitude-velocity',
        mode='altitude',
        duration=100.0,
        steps=(SetpointStep(0.0, 'h', 50.0), SetpointStep(0.0, 'V', 30.0)),
        description='altitude +50 m and speed +30 m/s at t = 0 s, all loops (paper Figs. 7-9)',
    ),
    'envelope-transit': Scenario(
        name='envelope-transit',
        mode='altitude',
        duration=400.0,
        steps=ramp('V', 20.0, 220.0, 0.0, 1000.0) + ramp('h', 220.0, 370.0, 0.0, 3000.0),
        description='across the envelope: V +1000 m/s over 20-220 s at constant h, then '
        'h +3 km over 220-370 s (ramps as 1 s staircases)',
    ),
}


def scenario(name):
    """The named scenario, or ValueError naming the choices."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f'unknown scenario {name!r}; choose one of {sorted(SCENARIOS)}') from None
