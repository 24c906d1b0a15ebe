"""The range of every number a user gives, in one table: CLI options and node parameters
(at start-up and in every run-time set) check theirs here, where the number enters.

A number that parses but is absurd (1e308 m/s, a 1e12 s offline run, a real-time factor of
1e-300, a multiplier of 1e300) is refused with its name, the range and the unit, instead of
overflowing, exhausting memory or killing a node later. Each range says why it is what it
is; docs/ros_interface.md lists them for users.
"""

import dataclasses
import math

from hsv_sim.envelope import Envelope
from hsv_sim.trim import BETA_RANGE

_ENVELOPE = Envelope()


@dataclasses.dataclass(frozen=True)
class Range:
    """A closed interval [low, high] (low excluded if ``low_open``), in ``unit``.

    integer: the value must also be a whole number.
    """

    low: float
    high: float
    unit: str = ''
    why: str = ''
    low_open: bool = False
    integer: bool = False

    def describe(self):
        low = '(' if self.low_open else '['
        unit = f' {self.unit}' if self.unit else ''
        return f'{low}{self.low:g}, {self.high:g}]{unit}'

    def contains(self, value):
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high

    def check(self, name, value):
        """``value`` as a float (an int if ``integer``), else ValueError naming ``name``."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f'{name} must be a number, not {value!r}')
        if not math.isfinite(value) or not self.contains(value):
            raise ValueError(f'{name} must be in {self.describe()}, not {value:g}')
        if self.integer:
            if value != int(value):
                raise ValueError(f'{name} must be a whole number, not {value:g}')
            return int(value)
        return float(value)


RANGES = {
    # The flight condition: trim and linearization are trusted only inside the envelope.
    'speed': Range(
        _ENVELOPE.speed[0], _ENVELOPE.speed[1], 'm/s', 'the flight envelope (hsv_sim.envelope)'
    ),
    'altitude': Range(
        _ENVELOPE.altitude[0], _ENVELOPE.altitude[1], 'm', 'the flight envelope (hsv_sim.envelope)'
    ),
    # Model multipliers (cl_scale, ..., density_scale): a tenfold error is far beyond any
    # aerodynamic database's; negative drag, mass or density is not physics.
    'multiplier': Range(0.0, 10.0, '', 'tenfold beyond nominal is no longer this vehicle'),
    # Actuator limits of the controller: the elevator's travel and the engine's range.
    'elevator_deflection': Range(-math.pi / 2, math.pi / 2, 'rad', 'a quarter turn each way'),
    'elevator_rate': Range(0.0, 10.0, 'rad/s', 'beyond any surface actuator', low_open=True),
    'throttle': Range(*BETA_RANGE, '', 'the engine range of the trim (hsv_sim.trim)'),
    'real_time_factor': Range(
        1e-3, 1e3, 'x real time', 'the wall period of a step stays within 10 us .. 10 s'
    ),
    'max_real_time_factor': Range(0.0, 1e3, 'x real time', '0 = no cap'),
    # Simulation time of a ROS run (0: unlimited). Stamps are int64 nanoseconds (292 years).
    'run_duration': Range(0.0, 1e6, 's', '0 = unlimited; 11.6 days of simulation'),
    # An offline run keeps every sample in memory: 1e6 samples at 100 Hz, some 200 MB.
    'offline_duration': Range(0.0, 1e4, 's', 'memory for every sample', low_open=True),
    'control_period': Range(1e-4, 1.0, 's', 'the law is designed for 100 Hz'),
    'integration_step': Range(1e-5, 1.0, 's', 'RK4, at most the control period'),
    # How long a node waits for its input before it acts (holds the trim, freezes).
    'input_timeout': Range(0.01, 3600.0, 's', 'from one control period to an hour'),
    # How long a command-line client waits for the graph or for an answer.
    'wait': Range(0.0, 3600.0, 's', 'an hour at most', low_open=True),
    'replay_rate': Range(1e-3, 1e3, 'x recorded speed', 'the same pace bounds as a run'),
    'replay_start': Range(0.0, 1e6, 's', 'within the longest run'),
    'subscriber_count': Range(0, 1000, '', 'readers per topic', integer=True),
    'port': Range(0, 65535, '', 'a TCP port (0: any free one)', integer=True),
    # Points of an envelope or schedule grid: each is a trim (and guardian maps).
    # Pole regions of the tuner: beyond 1000 rad/s, far past the Nyquist frequency of the
    # 100 Hz law (314 rad/s), a region constrains nothing this vehicle can do.
    'region_abscissa': Range(-1e3, 1e3, 'rad/s', 'poles of a 100 Hz law'),
    'region_radius': Range(0.0, 1e3, 'rad/s', 'poles of a 100 Hz law', low_open=True),
    'grid_points': Range(1, 10_000, 'points', 'each point is a trim and its maps', integer=True),
    'refinement_rounds': Range(0, 10, '', 'each round at most doubles the checks', integer=True),
    'workers': Range(1, 256, '', 'local Dask worker processes', integer=True),
}


def check(quantity, value, name=None):
    """``value`` checked against the range of ``quantity`` (ValueError naming ``name``)."""
    return RANGES[quantity].check(name or quantity, value)
