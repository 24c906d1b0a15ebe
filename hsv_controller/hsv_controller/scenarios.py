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

A step with a ``rate`` > 0 is a ramp: from its time the target moves from where it is toward
trim + delta at that rate (unit of the loop per s), and the controller's reference follows
it (:mod:`hsv_controller.reference_model`). The maneuvers across the envelope are files of
timed targets with rates (:mod:`hsv_controller.maneuver_files`), shipped in
``hsv_controller/maneuvers/`` and named by their file: 'envelope-transit', 'envelope-corner',
'envelope-tour' (docs/scenarios.md). :func:`scenario` takes a name or a maneuver file.
"""

import dataclasses
import math
import pathlib

from hsv_sim.dynamics import Model
from hsv_sim.vehicle import plant_options

from hsv_controller import loops, maneuver_files
from hsv_controller.control_law import check_mode
from hsv_controller.loops import LawDefinition
from hsv_controller.maneuver_files import Maneuver

# Steps whose time lies within this fraction of a period below a sample belong to that sample
# (so that 0.3 s is sample 30 at T = 0.01 s although 0.3 / 0.01 = 29.999999999999996).
_SAMPLE_TOLERANCE = 1e-9


@dataclasses.dataclass(frozen=True)
class SetpointStep:
    """At ``time`` (s) the target of ``loop`` becomes trim + ``delta`` (rad, m or m/s): at
    once (``rate`` 0) or by a ramp at ``rate`` (rad/s, m/s, m/s^2) from where it is."""

    time: float
    loop: str
    delta: float
    rate: float = 0.0

    def __post_init__(self) -> None:
        for name in ('time', 'delta', 'rate'):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f'step {name} must be finite, not {getattr(self, name)}')
        if self.time < 0.0:
            raise ValueError(f'step time must be >= 0, not {self.time}')
        if self.rate < 0.0:
            raise ValueError(f'step rate must be >= 0, not {self.rate}')

    def sample(self, period: float) -> int:
        """Index of the first sample k with k period >= time."""
        return math.ceil(self.time / period - _SAMPLE_TOLERANCE)


@dataclasses.dataclass(frozen=True)
class Scenario:
    name: str
    mode: str
    duration: float  # s
    steps: tuple  # SetpointStep, in time order
    description: str = ''
    # The trim it starts from (V m/s, h m); None: the paper's flight condition.
    start: tuple | None = None
    # The plant's thrust law (hsv_sim.vehicle.THRUST_LAWS); '': the model variant's own.
    thrust: str = ''
    # The law whose loops and modes it names (its steps' loops are checked against it).
    law: LawDefinition = dataclasses.field(default=loops.LAW, repr=False, compare=False)

    def __post_init__(self) -> None:
        check_mode(self.mode, self.law)
        for step in self.steps:
            self.law.loop(step.loop)  # ValueError naming the loops
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise ValueError(f'duration must be finite and > 0, not {self.duration}')
        object.__setattr__(self, 'steps', tuple(sorted(self.steps, key=lambda s: s.time)))
        plant_options(thrust=self.thrust)  # ValueError naming the thrust laws

    def with_duration(self, duration: float) -> 'Scenario':
        return dataclasses.replace(self, duration=float(duration))

    def with_thrust(self, thrust: str) -> 'Scenario':
        """The scenario flown on the plant of thrust law ``thrust`` (ValueError if unknown)."""
        return dataclasses.replace(self, thrust=thrust)

    def model(self, variant: str = 'paper') -> Model:
        """The nominal model the scenario is flown on: ``variant`` with its thrust law."""
        return Model(options=plant_options(variant, self.thrust))

    def sample_count(self, period: float) -> int:
        """Number of control periods in the run; samples k = 0 .. sample_count inclusive."""
        return max(1, round(self.duration / period))

    def steps_between(self, previous_sample: int, sample: int, period: float) -> list[SetpointStep]:
        """The steps due at samples previous_sample < k <= sample, in time order.

        Start with previous_sample = -1; a step at time 0 is then due at sample 0.
        """
        return [s for s in self.steps if previous_sample < s.sample(period) <= sample]

    def steps_by_sample(self, period: float) -> dict[int, list[SetpointStep]]:
        """{k: the steps due at sample k, in time order}: :meth:`steps_between` (k - 1, k)
        for every k at once (a run looks its sample up instead of scanning every step)."""
        due: dict[int, list] = {}
        for step in self.steps:
            due.setdefault(step.sample(period), []).append(step)
        return due

    def tracked_loops(self) -> tuple[str, ...]:
        """The loops whose setpoint the scenario steps, in the law's loop order."""
        stepped = {s.loop for s in self.steps}
        return tuple(loop for loop in self.law.loop_names if loop in stepped)


def from_maneuver(maneuver: Maneuver) -> Scenario:
    """The scenario of a :class:`hsv_controller.maneuver_files.Maneuver` (altitude mode;
    targets as deltas from its start)."""
    start = dict(zip(maneuver_files.QUANTITIES, maneuver.start, strict=True))
    return Scenario(
        name=maneuver.name,
        mode='altitude',
        duration=maneuver.duration,
        steps=tuple(
            SetpointStep(time, loop, value - start[loop], rate)
            for time, loop, value, rate in maneuver.targets
        ),
        description=maneuver.description,
        start=maneuver.start,
        thrust=maneuver.thrust,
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
}
MANEUVERS = maneuver_files.shipped()
SCENARIOS.update((name, from_maneuver(maneuver)) for name, maneuver in MANEUVERS.items())


def is_file(name: str) -> bool:
    """True if ``name`` names a maneuver file rather than a scenario (a path to YAML)."""
    return name not in SCENARIOS and (pathlib.Path(name).suffix in ('.yaml', '.yml') or '/' in name)


def scenario(name: str, thrust: str = '') -> Scenario:
    """The named scenario or the maneuver of a file (checked against the envelope), else
    ValueError naming the choices or the file's fault. ``thrust``: fly it on that thrust law
    instead (a maneuver's target path checked against that plant's envelope again)."""
    if thrust:  # an unknown law: ValueError naming the laws (the Scenario's or the envelope's)
        maneuver = MANEUVERS.get(name) or (maneuver_files.load(name) if is_file(name) else None)
        if maneuver is None:
            return scenario(name).with_thrust(thrust)
        maneuver = dataclasses.replace(maneuver, thrust=thrust)
        maneuver_files.check_envelope(maneuver)
        return from_maneuver(maneuver)
    if name in SCENARIOS:
        return SCENARIOS[name]
    if is_file(name):
        return from_maneuver(maneuver_files.load(name))
    raise ValueError(
        f'unknown scenario {name!r}; choose one of {sorted(SCENARIOS)} or a maneuver file'
    )
