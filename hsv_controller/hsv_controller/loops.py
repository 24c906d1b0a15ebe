"""The control loops and modes of the law, defined once (docs/control_law.md, docs/extending.md).

A reference loop is a PID on one measured quantity c x (a weighted sum of rigid-body state
deviations) that drives either a command channel (``delta_e``, ``beta_c``) or the reference of
an inner loop (the cascade)::

    e = r - c x,    out = Kp e - Kd c x' + Ki z,    z' = e

The stability augmentation (:data:`AUGMENTATION`) adds state feedback -K x_i on a channel. A
mode names the loops whose reference comes from the setpoints; a loop driven by a followed
loop is active too (its reference is the outer loop's output), every other loop is off (its
output and error are zero).

Everything else follows from these definitions: the law's algebra and matrices
(:mod:`hsv_controller.control_law`), the linear closed loop, the discrete controller and its
bumpless transfer, the gains and their units, the setpoint checks, the tuner's stages, the
controller node's setpoint topics and the command line. A law is a :class:`LawDefinition`
value, immutable: :data:`PAPER_LAW` is the paper's, :data:`LAW` the one the programs fly, and
``PAPER_LAW.with_loop(loop).with_mode(mode)`` a new one (the test suite defines one).
"""

import dataclasses
import functools
import math
from collections.abc import Mapping

from hsv_sim.contract import interface

# The law's outputs, in the order of the plant's input u = [delta_e, beta_c].
OUTPUTS = ('delta_e', 'beta_c')
# The states the law measures (deviations from trim), in the order of the plant state.
RIGID_BODY_STATES = ('V', 'alpha', 'q', 'h', 'theta')


@dataclasses.dataclass(frozen=True)
class Gain:
    """A gain of the law: its parameter name and unit (negative feedback with values > 0)."""

    name: str
    unit: str


@dataclasses.dataclass(frozen=True)
class StateFeedback:
    """Stability augmentation: ``drives`` += -gain * (deviation of ``state``)."""

    gain: Gain
    state: str
    drives: str


@dataclasses.dataclass(frozen=True)
class Loop:
    """One reference loop of the cascade.

    Attributes
    ----------
    name : str
        Key of its reference, setpoints and integrator (``'h'``).
    label : str
        Display name (``'altitude'``).
    measured : mapping state -> weight
        c of c x: the measured quantity as a weighted sum of RIGID_BODY_STATES (deviations);
        its trim value is the same sum of the trim states.
    unit : str
        SI unit of the reference (``'m'``).
    drives : str
        A channel of OUTPUTS, or the name of the inner loop whose reference it commands.
    proportional, derivative, integral : Gain or None
        Kp on e, Kd on the measured rate c x', Ki on the integrator z (z' = e).
    tuned : tuple of str
        The gains its tuning stage tunes by default, in sweep order.
    max_offset : float
        Largest accepted setpoint distance from trim, SI (a farther one is rejected).
    topic : str
        Setpoint topic (std_msgs/Float64, absolute values, SI), relative: the vehicle's,
        resolved in the node's namespace like those of :mod:`hsv_sim.contract.interface`.
    display_unit, display_factor : str, float
        The unit shown to people and its size in SI (``'deg'``, pi/180 for angles):
        SI value = shown value * display_factor.
    """

    name: str
    label: str
    measured: Mapping[str, float]
    unit: str
    drives: str
    proportional: Gain | None = None
    derivative: Gain | None = None
    integral: Gain | None = None
    tuned: tuple[str, ...] = ()
    max_offset: float = math.inf
    topic: str = ''
    display_unit: str = ''
    display_factor: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, 'measured', dict(self.measured))
        unknown = sorted(set(self.measured) - set(RIGID_BODY_STATES))
        if unknown or not self.measured:
            raise ValueError(
                f'loop {self.name}: measured states {unknown or "(none)"} are not among '
                f'{list(RIGID_BODY_STATES)}'
            )
        object.__setattr__(self, 'display_unit', self.display_unit or self.unit)
        if self.topic.startswith('/'):
            raise ValueError(
                f'loop {self.name}: setpoint topic {self.topic!r} must be relative (resolved in '
                "the vehicle's namespace), like 'hsv/cmd/pitch'"
            )

    def __hash__(self) -> int:  # measured is a dict: hash its items
        return hash((self.name, self.drives, tuple(self.measured.items()), self.gains))

    @functools.cached_property
    def gains(self) -> tuple[Gain, ...]:
        """Its gains, in the order proportional, derivative, integral."""
        return tuple(g for g in (self.proportional, self.derivative, self.integral) if g)

    @property
    def state(self) -> str | None:
        """The plant state it tracks when it measures one state with unit weight, else None."""
        if len(self.measured) == 1 and next(iter(self.measured.values())) == 1.0:
            return next(iter(self.measured))
        return None

    def trim_value(self, trim: Mapping[str, float]) -> float:
        """c x at the trim (absolute), from a mapping of the trim states."""
        total = 0.0
        for state, weight in self.measured.items():
            total += weight * trim[state]
        return total


@dataclasses.dataclass(frozen=True)
class Mode:
    """A mode of the law: the loops whose reference follows the setpoints.

    stage: the tuner's stage that tunes the gains of these loops; model: the plant model it
    tunes them on, 5 (rigid body, engine left out) or 7 states (with the engine).
    """

    name: str
    follows: tuple[str, ...]
    stage: str
    model: int = 7
    description: str = ''


DEGREE = math.pi / 180.0  # rad


AUGMENTATION = (
    StateFeedback(Gain('k_a_alpha', 'rad/rad'), 'alpha', 'delta_e'),
    StateFeedback(Gain('k_a_q', 'rad/(rad/s)'), 'q', 'delta_e'),
)
PAPER_LOOPS = (
    Loop(
        'theta',
        'pitch',
        {'theta': 1.0},
        'rad',
        drives='delta_e',
        proportional=Gain('kp_theta', 'rad/rad'),
        integral=Gain('ki_theta', '1/s'),
        tuned=('kp_theta', 'ki_theta'),
        max_offset=math.radians(10.0),
        topic='hsv/cmd/pitch',
        display_unit='deg',
        display_factor=DEGREE,
    ),
    Loop(
        'h',
        'altitude',
        {'h': 1.0},
        'm',
        drives='theta',
        proportional=Gain('kp_h', 'rad/m'),
        derivative=Gain('kd_h', 'rad/(m/s)'),
        integral=Gain('ki_h', 'rad/(m s)'),
        tuned=('kp_h', 'kd_h'),
        max_offset=2000.0,
        topic='hsv/cmd/altitude',
    ),
    Loop(
        'V',
        'velocity',
        {'V': 1.0},
        'm/s',
        drives='beta_c',
        proportional=Gain('kp_v', '1/(m/s)'),
        derivative=Gain('kd_v', '1/(m/s^2)'),
        integral=Gain('ki_v', '1/m'),
        tuned=('kp_v', 'kd_v'),
        max_offset=300.0,
        topic='hsv/cmd/velocity',
    ),
)
PAPER_MODES = (
    Mode('pitch', ('theta',), stage='pitch', model=5, description='pitch loop, throttle at trim'),
    Mode('altitude', ('h', 'V'), stage='outer', description='altitude and velocity loops'),
)


@dataclasses.dataclass(frozen=True)
class LawDefinition:
    """A law: its stability augmentation, its loops (in definition order, the order of
    references, integrators and errors) and its modes. Immutable and checked when made;
    :meth:`with_loop` and :meth:`with_mode` return a new definition. Every table of the law
    (gains, integrators, setpoint topics, schedule keys, tuning stages, recorded topics,
    plotted series, the Foxglove layout, the step command) is derived from one of these."""

    loops: tuple[Loop, ...]
    modes: tuple[Mode, ...]
    augmentation: tuple[StateFeedback, ...] = ()

    def __post_init__(self) -> None:
        names: list[str] = []
        taken = [f.gain.name for f in self.augmentation]
        for each in self.loops:
            if each.name in names:
                raise ValueError(f'loop {each.name!r} is already defined')
            if each.drives not in (*OUTPUTS, *names):
                raise ValueError(
                    f'loop {each.name}: drives {each.drives!r}, neither a channel '
                    f'{list(OUTPUTS)} nor a loop defined before it {names}'
                )
            clash = sorted(set(taken) & {gain.name for gain in each.gains})
            if clash:
                raise ValueError(f'loop {each.name}: gain name(s) {clash} are already defined')
            names.append(each.name)
            taken.extend(gain.name for gain in each.gains)
        mode_names: list[str] = []
        for mode in self.modes:
            if mode.name in mode_names:
                raise ValueError(f'mode {mode.name!r} is already defined')
            unknown = sorted(set(mode.follows) - set(names))
            if unknown or not mode.follows:
                raise ValueError(f'mode {mode.name}: unknown loop(s) {unknown}; loops are {names}')
            driven = {loop.drives for loop in self.loops if loop.name in mode.follows}
            if driven & set(mode.follows):
                raise ValueError(
                    f'mode {mode.name}: follows {sorted(driven & set(mode.follows))}, which a '
                    'followed loop drives'
                )
            if mode.model not in (5, 7):
                raise ValueError(f'mode {mode.name}: model must have 5 or 7 states')
            mode_names.append(mode.name)

    def with_loop(self, loop: Loop) -> 'LawDefinition':
        """This law with ``loop`` added after its loops (a new value; this one is unchanged)."""
        return dataclasses.replace(self, loops=(*self.loops, loop))

    def with_mode(self, mode: Mode) -> 'LawDefinition':
        """This law with ``mode`` added after its modes."""
        return dataclasses.replace(self, modes=(*self.modes, mode))

    @functools.cached_property
    def loop_names(self) -> tuple[str, ...]:
        """The loops' names, in definition order (integrator states z and references r)."""
        return tuple(each.name for each in self.loops)

    @functools.cached_property
    def mode_names(self) -> tuple[str, ...]:
        return tuple(each.name for each in self.modes)

    def loop(self, name: str) -> Loop:
        """The loop called ``name``, or ValueError listing the loops."""
        for candidate in self.loops:
            if candidate.name == name:
                return candidate
        raise ValueError(f'unknown loop {name!r}; choose one of {list(self.loop_names)}')

    def mode(self, name: str) -> Mode:
        """The mode called ``name``, or ValueError listing the modes."""
        for candidate in self.modes:
            if candidate.name == name:
                return candidate
        raise ValueError(f'unknown mode {name!r}; choose one of {list(self.mode_names)}')

    @functools.cached_property
    def gains(self) -> tuple[Gain, ...]:
        """Every gain: the augmentation's, then each loop's (proportional, derivative,
        integral)."""
        return tuple(f.gain for f in self.augmentation) + tuple(
            gain for each in self.loops for gain in each.gains
        )

    @functools.cached_property
    def gain_names(self) -> tuple[str, ...]:
        return tuple(gain.name for gain in self.gains)

    @property
    def gain_units(self) -> dict[str, str]:
        """{gain name: unit}."""
        return {gain.name: gain.unit for gain in self.gains}

    @functools.cached_property
    def measurement_names(self) -> tuple[str, ...]:
        """The measurement vector y: deviations of the rigid-body states, then the measured
        rate c x' of every loop with a derivative gain (the derivative terms act on measured
        rates, not on differentiated errors): ('V', 'alpha', 'q', 'h', 'theta', 'h_dot',
        'V_dot') for the paper's law."""
        rates = tuple(f'{each.name}_dot' for each in self.loops if each.derivative)
        return RIGID_BODY_STATES + rates

    def setpoint_topics(self, namespace: str = '') -> dict[str, str]:
        """Setpoint topic -> loop name, for every loop (std_msgs/Float64, absolute values,
        SI); full names, of the vehicle in ``namespace`` (default the root: ``/hsv/cmd/pitch``)."""
        return {interface.qualified(each.topic, namespace): each.name for each in self.loops}

    @functools.cached_property
    def setpoint_names(self) -> tuple[str, ...]:
        """The loops' setpoint topics as defined (relative: resolved in a node's namespace)."""
        return tuple(each.topic for each in self.loops)

    def active_loops(self, mode_name: str) -> tuple[Loop, ...]:
        """The loops that act in a mode: the followed ones and every loop they drive, in
        evaluation order (a loop before the loop it drives; otherwise definition order)."""
        active = set(self.mode(mode_name).follows)
        for each in reversed(self.loops):  # a loop drives only loops defined before it
            if each.name in active and each.drives not in OUTPUTS:
                active.add(each.drives)
        return tuple(each for each in self.evaluation_order() if each.name in active)

    def evaluation_order(self) -> tuple[Loop, ...]:
        """Every loop, each before the loop it drives, ties in definition order (Kahn's
        order)."""
        drivers = {each.name: 0 for each in self.loops}
        for each in self.loops:
            if each.drives in drivers:
                drivers[each.drives] += 1
        ready = [each for each in self.loops if drivers[each.name] == 0]
        order = []
        while ready:
            current = ready.pop(0)
            order.append(current)
            if current.drives in drivers:
                drivers[current.drives] -= 1
                if drivers[current.drives] == 0:
                    ready.append(self.loop(current.drives))
        return tuple(order)

    def stage_gains(self, stage: str) -> tuple[str, ...]:
        """The gains a tuning stage tunes by default: the augmentation stages their own gain,
        a mode's stage the ``tuned`` gains of the loops that mode follows."""
        for feedback in self.augmentation:
            if feedback.gain.name == stage:
                return (stage,)
        for each in self.modes:
            if each.stage == stage:
                return tuple(gain for name in each.follows for gain in self.loop(name).tuned)
        raise ValueError(f'unknown stage {stage!r}; stages are {list(self.stage_names)}')

    @functools.cached_property
    def stage_names(self) -> tuple[str, ...]:
        """The tuning stages, inner to outer: augmentation, then one per mode."""
        return tuple(f.gain.name for f in self.augmentation) + tuple(m.stage for m in self.modes)


# The paper's law (Liu, Liu, Sun 2014, Eq. 28): what the tests that pin the paper's numbers fly.
PAPER_LAW = LawDefinition(PAPER_LOOPS, PAPER_MODES, AUGMENTATION)
# The law the programs fly and every table defaults to (docs/extending.md: a new loop is added
# here, ``LAW = PAPER_LAW.with_loop(...).with_mode(...)``).
LAW = PAPER_LAW
