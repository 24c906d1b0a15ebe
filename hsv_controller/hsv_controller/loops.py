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
controller node's setpoint topics and the command line. :func:`registered` adds a loop (and
the mode that flies it) for as long as a ``with`` block lasts; the test suite defines one.
"""

import contextlib
import dataclasses
import math
from collections.abc import Iterator, Mapping, Sequence

from hsv_sim import interface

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
        Setpoint topic (std_msgs/Float64, absolute values, SI); a relative name is the
        vehicle's (resolved in the node's namespace), like those of :mod:`hsv_sim.interface`.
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

    def __post_init__(self):
        object.__setattr__(self, 'measured', dict(self.measured))
        unknown = sorted(set(self.measured) - set(RIGID_BODY_STATES))
        if unknown or not self.measured:
            raise ValueError(
                f'loop {self.name}: measured states {unknown or "(none)"} are not among '
                f'{list(RIGID_BODY_STATES)}'
            )
        object.__setattr__(self, 'display_unit', self.display_unit or self.unit)

    @property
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


class LiveNames(Sequence):
    """A read-only sequence of names computed from the definitions in force at each use, so
    that a module-level constant (``LOOPS``, ``GAIN_NAMES``) follows a registered loop."""

    def __init__(self, names):
        self._names = names

    def __getitem__(self, index):
        return self._names()[index]

    def __len__(self):
        return len(self._names())

    # One call of the source per use, not one per item (Sequence's defaults index each item).
    def __iter__(self):
        return iter(self._names())

    def __contains__(self, item):
        return item in self._names()

    def index(self, item, start=0, stop=None):
        names = self._names()
        return names.index(item, start, len(names) if stop is None else stop)

    def __eq__(self, other):
        return isinstance(other, Sequence) and tuple(self) == tuple(other)

    def __hash__(self):
        return hash(self._names())

    def __repr__(self):
        return repr(self._names())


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
        topic=interface.CMD_PITCH,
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
        topic=interface.CMD_ALTITUDE,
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
        topic=interface.CMD_VELOCITY,
    ),
)
PAPER_MODES = (
    Mode('pitch', ('theta',), stage='pitch', model=5, description='pitch loop, throttle at trim'),
    Mode('altitude', ('h', 'V'), stage='outer', description='altitude and velocity loops'),
)


class _Registry:
    """The loops and modes in force; ``version`` changes with every registration."""

    def __init__(self, loops: Sequence[Loop], modes: Sequence[Mode]):
        self.loops: list[Loop] = []
        self.modes: list[Mode] = []
        self.version = 0
        for loop in loops:
            self.add_loop(loop)
        for mode in modes:
            self.add_mode(mode)

    def add_loop(self, loop: Loop) -> None:
        names = [existing.name for existing in self.loops]
        if loop.name in names:
            raise ValueError(f'loop {loop.name!r} is already defined')
        if loop.drives not in (*OUTPUTS, *names):
            raise ValueError(
                f'loop {loop.name}: drives {loop.drives!r}, neither a channel {list(OUTPUTS)} '
                f'nor a loop defined before it {names}'
            )
        taken = {f.gain.name for f in AUGMENTATION}
        taken.update(gain.name for existing in self.loops for gain in existing.gains)
        clash = sorted(taken & {gain.name for gain in loop.gains})
        if clash:
            raise ValueError(f'loop {loop.name}: gain name(s) {clash} are already defined')
        self.loops.append(loop)
        self.version += 1

    def add_mode(self, mode: Mode) -> None:
        if mode.name in (existing.name for existing in self.modes):
            raise ValueError(f'mode {mode.name!r} is already defined')
        names = [loop.name for loop in self.loops]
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
        self.modes.append(mode)
        self.version += 1


_REGISTRY = _Registry(PAPER_LOOPS, PAPER_MODES)


def loops() -> tuple[Loop, ...]:
    """Every loop, in definition order (the order of references, integrators and errors)."""
    return tuple(_REGISTRY.loops)


def modes() -> tuple[Mode, ...]:
    return tuple(_REGISTRY.modes)


def version() -> int:
    """Changes whenever a loop or mode is added or removed (for caches of derived tables)."""
    return _REGISTRY.version


def loop_names() -> tuple[str, ...]:
    return tuple(loop.name for loop in _REGISTRY.loops)


def mode_names() -> tuple[str, ...]:
    return tuple(mode.name for mode in _REGISTRY.modes)


def setpoint_topics(namespace: str = '') -> dict[str, str]:
    """Setpoint topic -> loop name, for every loop (std_msgs/Float64, absolute, SI); full
    names, of the vehicle in ``namespace`` (default: the root, ``/hsv/cmd/pitch``)."""
    return {interface.qualified(each.topic, namespace): each.name for each in _REGISTRY.loops}


def loop(name: str) -> Loop:
    """The loop called ``name``, or ValueError listing the loops."""
    for candidate in _REGISTRY.loops:
        if candidate.name == name:
            return candidate
    raise ValueError(f'unknown loop {name!r}; choose one of {list(loop_names())}')


def mode(name: str) -> Mode:
    """The mode called ``name``, or ValueError listing the modes."""
    for candidate in _REGISTRY.modes:
        if candidate.name == name:
            return candidate
    raise ValueError(f'unknown mode {name!r}; choose one of {list(mode_names())}')


def all_gains() -> tuple[Gain, ...]:
    """Every gain: the augmentation's, then each loop's (proportional, derivative, integral)."""
    gains = [feedback.gain for feedback in AUGMENTATION]
    for each in _REGISTRY.loops:
        gains.extend(each.gains)
    return tuple(gains)


def active_loops(mode_name: str) -> tuple[Loop, ...]:
    """The loops that act in a mode: the followed ones and every loop they drive, in
    evaluation order (a loop before the loop it drives; otherwise definition order)."""
    chosen = mode(mode_name)
    active = set(chosen.follows)
    for each in reversed(_REGISTRY.loops):  # a loop drives only loops defined before it
        if each.name in active and each.drives not in OUTPUTS:
            active.add(each.drives)
    return tuple(each for each in evaluation_order() if each.name in active)


def evaluation_order() -> tuple[Loop, ...]:
    """Every loop, each before the loop it drives, ties in definition order (Kahn's order)."""
    drivers = {each.name: 0 for each in _REGISTRY.loops}
    for each in _REGISTRY.loops:
        if each.drives in drivers:
            drivers[each.drives] += 1
    ready = [each for each in _REGISTRY.loops if drivers[each.name] == 0]
    order = []
    while ready:
        current = ready.pop(0)
        order.append(current)
        if current.drives in drivers:
            drivers[current.drives] -= 1
            if drivers[current.drives] == 0:
                ready.append(loop(current.drives))
    return tuple(order)


def stage_gains(stage: str) -> tuple[str, ...]:
    """The gains a tuning stage tunes by default: the augmentation stages their own gain,
    a mode's stage the ``tuned`` gains of the loops that mode follows."""
    for feedback in AUGMENTATION:
        if feedback.gain.name == stage:
            return (stage,)
    for each in _REGISTRY.modes:
        if each.stage == stage:
            return tuple(gain for name in each.follows for gain in loop(name).tuned)
    raise ValueError(f'unknown stage {stage!r}; stages are {list(stage_names())}')


def stage_names() -> tuple[str, ...]:
    """The tuning stages, inner to outer: augmentation, then one per mode."""
    return tuple(f.gain.name for f in AUGMENTATION) + tuple(m.stage for m in _REGISTRY.modes)


@contextlib.contextmanager
def registered(new_loops: Sequence[Loop] = (), new_modes: Sequence[Mode] = ()) -> Iterator[None]:
    """Add loops and modes for the duration of a ``with`` block (then remove them)."""
    loop_count, mode_count = len(_REGISTRY.loops), len(_REGISTRY.modes)
    try:
        for new_loop in new_loops:
            _REGISTRY.add_loop(new_loop)
        for new_mode in new_modes:
            _REGISTRY.add_mode(new_mode)
        yield
    finally:
        del _REGISTRY.loops[loop_count:]
        del _REGISTRY.modes[mode_count:]
        _REGISTRY.version += 1
