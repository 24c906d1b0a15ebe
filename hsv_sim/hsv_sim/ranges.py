"""The range of every number a user gives, in one table: CLI options and node parameters
(at start-up and in every run-time set) check theirs here, where the number enters.

A number that parses but is absurd (1e308 m/s, a 1e12 s offline run, a real-time factor of
1e-300, a multiplier of 1e300) is refused with its name, the range and the unit, instead of
overflowing, exhausting memory or killing a node later. Each range says why it is what it
is; docs/ros_interface.md lists them for users.
"""

import dataclasses
import math
from collections.abc import Mapping, Sequence

import numpy as np

from hsv_sim.envelope import Envelope
from hsv_sim.trim import ALPHA_TRIM_RANGE, BETA_RANGE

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

    def describe(self) -> str:
        low = '(' if self.low_open else '['
        unit = f' {self.unit}' if self.unit else ''
        if self.integer:
            return f'{low}{int(self.low)}, {int(self.high)}]{unit}'
        return f'{low}{self.low:g}, {self.high:g}]{unit}'

    def contains(self, value: float) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        return above and value <= self.high

    def check(self, name: str, value: object) -> float:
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
    # The whole grid (speeds x altitudes): a trim and its poles take some 10 ms a point (more
    # on a loaded core), the guardian maps along every line as much again, and a schedule
    # checks a grid twice as fine (4x the points): 40 000 points are some 15 min of trims.
    'grid_product': Range(
        1, 40_000, 'points', 'speeds x altitudes, some 10 ms of trim each', integer=True
    ),
    # Multipliers searched by the robustness analyses (their --range and --box): within a
    # hundredfold below and tenfold above nominal; farther, the closed-loop matrices (1 / k for
    # mass and inertia) lose every digit and the vehicle is another one.
    'multiplier_search': Range(
        0.01, 10.0, '', 'beyond, no longer this vehicle, and the matrices lose precision'
    ),
    # Dense eigenvalue scan of one multiplier: one closed-loop matrix (8x8, 512 bytes) per
    # point in one stacked eigenvalue call: 1e6 points hold ~0.5 GB at once.
    'scan_points': Range(0, 1_000_000, 'points', 'a 512-byte matrix in memory each', integer=True),
    # Monte Carlo samples: each is a nonlinear closed-loop run (~0.3 s of one core); the draws
    # and outcomes kept are ~100 bytes a sample. 1e6 samples: 3 days of one core, 100 MB.
    'samples': Range(1, 1_000_000, 'samples', 'a closed-loop run each', integer=True),
    'batch_size': Range(1, 100_000, 'samples', 'the samples of one task', integer=True),
    # Seeds of numpy's generator: non-negative; 32 bits, as every tool that prints them.
    'seed': Range(0, 2**32 - 1, '', "numpy's generator takes non-negative seeds", integer=True),
    'refinement_rounds': Range(0, 10, '', 'each round at most doubles the checks', integer=True),
    # Local refinement of a schedule: each round bisects the failing triangles (a synthesis,
    # ~1 CPU s, per new node); 5000 mesh nodes is ~30 times the default grid's syntheses.
    'mesh_rounds': Range(0, 30, '', 'each round designs its new nodes', integer=True),
    'mesh_nodes': Range(0, 5000, 'nodes', 'a synthesis each', integer=True),
    'workers': Range(1, 256, '', 'local Dask worker processes', integer=True),
}


def check(quantity: str, value: object, name: str | None = None) -> float:
    """``value`` checked against the range of ``quantity`` (ValueError naming ``name``)."""
    return RANGES[quantity].check(name or quantity, value)


# -- input messages ----------------------------------------------------------------------------
# What a node takes from a topic is checked as a parameter is: for shape (hsv_sim.ros.runtime),
# finiteness and range, here, with no ROS import.

# The actuators of the plant, in command order (hsv_sim.contract.interface.ACTUATOR_NAMES): the
# physical travel of the elevator and the engine range. The controller's limits are parameters
# within these same ranges, so that a command of our own controller is never clamped.
ACTUATOR_RANGES = ('elevator_deflection', 'throttle')
# A command farther than this many times the limit's magnitude is not a saturating actuator
# but garbage (1e5 rad, 1e200, a unit mistake): refused, not clamped.
ABSURD_FACTOR = 10.0


def saturate_command(
    names: Sequence[str], values: Sequence[float]
) -> tuple[list[float], list[str]]:
    """A command clamped to the actuators' physical ranges, as a real actuator saturates.

    Parameters
    ----------
    names : sequence of str
        The actuator names (``delta_e``, ``beta_c``), for the messages.
    values : sequence of float
        The commanded values, rad and -, in :data:`ACTUATOR_RANGES` order.

    Returns
    -------
    command : list of float
        ``min(max(value, low), high)`` per actuator (unchanged when inside its range).
    clamped : list of str
        One line per clamped value, ``delta_e = 3 rad clamped to 1.5708`` (empty if none).

    Raises
    ------
    ValueError
        A value is not finite or beyond :data:`ABSURD_FACTOR` times its limit's magnitude.
    """
    command, clamped = [], []
    for name, quantity, value in zip(names, ACTUATOR_RANGES, values, strict=True):
        allowed = RANGES[quantity]
        value = float(value)
        absurd = ABSURD_FACTOR * max(abs(allowed.low), abs(allowed.high))
        if not math.isfinite(value) or abs(value) > absurd:
            raise ValueError(
                f'{name} = {value:g} is not a command for the range {allowed.describe()} '
                f'(refused beyond {absurd:g})'
            )
        saturated = min(max(value, allowed.low), allowed.high)
        if saturated != value:
            clamped.append(f'{name} = {value:g} clamped to {saturated:g}')
        command.append(saturated)
    return command, clamped


def state_violation(x: Sequence[float] | np.ndarray) -> str | None:
    """None if the state x (7, SI/rad) is one a plant may publish, else the reason.

    A plant never publishes a state outside the flight envelope (it stops first), so a state
    outside it did not come from a plant: it is implausible, not a flight to follow.
    """
    reason = _ENVELOPE.violation(x)
    return None if reason is None else f'implausible state: {reason}'


# A trim is a level equilibrium (hsv_sim.trim): q = 0, theta = alpha, beta_c = beta exactly as
# the plant publishes it; this tolerance only absorbs a re-encoding of the numbers.
TRIM_TOLERANCE = 1e-9


def trim_violation(values: Mapping[str, float]) -> str | None:
    """None if ``values`` ({V, alpha, q, h, theta, beta, delta_e, beta_c}, SI/rad) is a level
    trim inside the envelope, else the reason (the first failed check)."""
    for name, quantity in (('V', 'speed'), ('h', 'altitude'), ('delta_e', 'elevator_deflection')):
        allowed = RANGES[quantity]
        if not allowed.contains(values[name]):
            return f'trim {name} = {values[name]:g} outside {allowed.describe()}'
    low, high = ALPHA_TRIM_RANGE
    if not low <= values['alpha'] <= high:
        return (
            f'trim alpha = {math.degrees(values["alpha"]):g} deg outside '
            f'[{math.degrees(low):g}, {math.degrees(high):g}] deg'
        )
    if not BETA_RANGE[0] <= values['beta'] <= BETA_RANGE[1]:
        return f'trim beta = {values["beta"]:g} outside {list(BETA_RANGE)}'
    for name, expected in (('q', 0.0), ('theta', values['alpha']), ('beta_c', values['beta'])):
        if abs(values[name] - expected) > TRIM_TOLERANCE:
            return f'not a level trim: {name} = {values[name]:g}, level flight has {expected:g}'
    return None
