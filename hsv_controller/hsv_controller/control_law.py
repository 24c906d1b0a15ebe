"""The cascaded longitudinal control law, unsaturated (docs/control_law.md, paper Eq. 28, Fig. 5).

This is the one definition of the law's algebra; the loops it runs are those of the
gains' law (``gains.law``, a :class:`hsv_controller.loops.LawDefinition`). The discrete
controller adds sampling, limits and anti-windup around it; the guardian-map tuner and the
linear analysis obtain the law's matrices from it (:func:`law_matrices`), so there is no
second copy. All signals are deviations from trim, SI and radians. With the paper's loops:

    d_de    = -Ka_alpha d_alpha - Ka_q d_q + Kp_theta e_theta + Ki_theta z_theta
    e_theta = d_theta_d - d_theta
    d_theta_d = r_theta                                       (pitch mode)
    d_theta_d = Kp_h e_h + Kd_h (r_h' - h') + Ki_h z_h,  e_h = r_h - d_h    (altitude mode)
    d_beta_c  = Kp_V e_V + Kd_V (r_V' - V') + Ki_V z_V,  e_V = r_V - d_V    (altitude mode;
                                                                 0 in pitch mode)
    z' = [e_theta, e_h, e_V]   (e_h, e_V integrated only in altitude mode)

r' is the rate of the reference (the shaped reference of :mod:`hsv_controller.reference_model`,
zero for a step): the derivative term acts on the rate error, so that a ramp is followed
without the type-1 lag Kd r' / Kp that the measured rate alone would leave. It enters for
followed loops only (an inner loop's reference is an outer loop's output, whose rate the law
does not know). With r' = 0 the terms are exactly the paper's -Kd y'.

In general each channel and each driven reference is the sum of the terms of the loops (and
augmentation) that drive it, added in evaluation order; a loop that is off in the mode
contributes nothing and its error is zero.
"""

import dataclasses
import functools
import math
import operator
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from hsv_controller import loops
from hsv_controller.gains import Gains, check_gain
from hsv_controller.loops import OUTPUTS, LawDefinition


def check_mode(mode: str, law: LawDefinition = loops.LAW) -> None:
    law.mode(mode)


def followed_loops(mode: str, law: LawDefinition = loops.LAW) -> tuple[str, ...]:
    """The loops whose reference the law follows in ``mode`` (in pitch mode the altitude and
    velocity references are kept but unused; in altitude mode the outer loops command pitch)."""
    return law.mode(mode).follows


class LawOutput(NamedTuple):
    """One evaluation of the law: the commands, the references in force, and the integrands.

    commands: deviations of OUTPUTS (delta_e rad, beta_c -); references: per loop (the law's
    loop order) the reference it tracks, a setpoint or an outer loop's output; errors: per loop
    the integrator rate z' (zero for a loop that is off). A named tuple: immutable, and made
    every sample of every run at a fraction of a frozen dataclass's cost.
    """

    commands: tuple
    references: tuple
    errors: tuple
    loop_names: tuple  # the law's loops, the order of references and errors

    @property
    def delta_e(self) -> float:
        return self.commands[0]

    @property
    def beta_c(self) -> float:
        return self.commands[1]

    @property
    def theta_command(self) -> float:
        """The pitch command of the cascade (rad, deviation)."""
        return self.references[self.loop_names.index('theta')]

    def value(self, target: str) -> float:
        """A channel of OUTPUTS or the reference of a loop, by name."""
        if target in OUTPUTS:
            return self.commands[OUTPUTS.index(target)]
        return self.references[self.loop_names.index(target)]


@dataclasses.dataclass(frozen=True)
class _LoopStep:
    index: int  # position in the law's loops
    followed: bool
    measured: tuple  # (y index, weight)
    state: int | None  # the y index when the loop measures one state with unit weight
    target: tuple  # ('command', i) or ('reference', i)
    # (gain, negative, source): +Kp e (source None), -Kd y[source], +Ki z; in this order.
    terms: tuple


@dataclasses.dataclass(frozen=True)
class _Plan:
    augmentation: tuple  # (gain, y index, command index)
    steps: tuple  # _LoopStep, in evaluation order
    loop_names: tuple

    @functools.cached_property
    def flat_steps(self) -> tuple[tuple[Any, ...], ...]:
        """The steps as tuples (index, followed, state, measured, on_command, slot, terms)."""
        return tuple(
            (
                step.index,
                step.followed,
                step.state,
                step.measured,
                step.target[0] == 'command',
                step.target[1],
                step.terms,
            )
            for step in self.steps
        )


@functools.cache
def _plan(law: LawDefinition, mode: str) -> _Plan:
    """The law of ``mode`` compiled to index operations."""
    measurements = law.measurement_names
    names = law.loop_names
    augmentation = tuple(
        (f.gain.name, measurements.index(f.state), OUTPUTS.index(f.drives))
        for f in law.augmentation
    )
    followed = set(law.mode(mode).follows)
    steps = []
    for loop in law.active_loops(mode):
        index = names.index(loop.name)
        terms: list[tuple[str, bool, int | str | None]] = []
        if loop.proportional:
            terms.append((loop.proportional.name, False, None))
        if loop.derivative:
            terms.append((loop.derivative.name, True, measurements.index(f'{loop.name}_dot')))
        if loop.integral:
            terms.append((loop.integral.name, False, 'z'))
        if loop.drives in OUTPUTS:
            target = ('command', OUTPUTS.index(loop.drives))
        else:
            target = ('reference', names.index(loop.drives))
        measured = tuple((measurements.index(s), w) for s, w in loop.measured.items())
        state = measurements.index(loop.state) if loop.state else None
        steps.append(_LoopStep(index, loop.name in followed, measured, state, target, tuple(terms)))
    return _Plan(augmentation, tuple(steps), names)


Vector = np.ndarray | Sequence[float]


class BoundLaw(NamedTuple):
    """The law of one mode with one set of gains, compiled to index operations on values.

    augmentation: (gain value, y index, command index); steps: per loop in evaluation order
    (index, followed, state, measured, on_command, slot, terms), terms (gain value,
    negative, source); loop_names: the law's loops (the order of z, r and the errors).
    """

    augmentation: tuple
    steps: tuple
    loop_names: tuple


@functools.lru_cache(maxsize=256)
def _bind(gains: Gains, mode: str) -> BoundLaw:
    return _bound(gains.law, mode, gains.values())


def _bound(law: LawDefinition, mode: str, g: Any) -> BoundLaw:
    """The BoundLaw of ``mode`` with the gain values ``g`` (name -> value; missing: 0)."""
    plan = _plan(law, mode)
    augmentation = tuple((g.get(gain, 0.0), y, c) for gain, y, c in plan.augmentation)
    steps = tuple(
        (*step[:6], tuple((g.get(gain, 0.0), negative, source) for gain, negative, source in terms))
        for *step, terms in plan.flat_steps
    )
    return BoundLaw(augmentation, steps, plan.loop_names)


def bind(gains: Gains, mode: str) -> BoundLaw:
    """The law of ``mode`` with ``gains`` for :func:`evaluate_bound` (the law of the gains,
    ``gains.law``)."""
    return _bind(gains, mode)


def evaluate(
    gains: Gains, mode: str, y: Vector, z: Vector, r: Vector, r_dot: Vector | None = None
) -> LawOutput:
    """The law at measurement y, integrator state z, references r and their rates r_dot
    (all deviations; r_dot None: zero, a step's reference)."""
    # Plain floats: indexing an array element by element costs more than the law itself. (A
    # batch passes one row per entry, arrays over the samples: those stay arrays.)
    y, z, r = (v.tolist() if isinstance(v, np.ndarray) and v.ndim == 1 else v for v in (y, z, r))
    if isinstance(r_dot, np.ndarray) and r_dot.ndim == 1:
        r_dot = r_dot.tolist()
    return evaluate_bound(bind(gains, mode), y, z, r, r_dot)


def evaluate_bound(
    law: BoundLaw, y: Vector, z: Vector, r: Vector, r_dot: Vector | None = None
) -> LawOutput:
    """:func:`evaluate` with the law bound once (:func:`bind`); y, z, r, r_dot sequences of
    floats (or of arrays over samples), deviations: the one definition of the law's algebra."""
    count = len(law.loop_names)
    if r_dot is None:
        r_dot = [0.0] * count
    commands = [0.0] * len(OUTPUTS)
    # A driven loop's reference is the sum of its drivers' outputs; a followed one's is r, and
    # a loop that is off keeps r (unused).
    references = list(r)
    driven = [0.0] * count
    errors = [0.0] * count
    for gain, index, channel in law.augmentation:
        commands[channel] -= gain * y[index]
    # The steps as plain tuples (attribute reads of the dataclasses cost more than the sums).
    for i, followed, state, measured_terms, on_command, slot, terms in law.steps:
        reference = r[i] if followed else driven[i]
        references[i] = reference
        if state is not None:  # one state with unit weight (the paper's loops)
            measured = y[state]
        else:
            measured = 0.0
            for index, weight in measured_terms:
                measured += weight * y[index]
        error = reference - measured
        errors[i] = error
        accumulator = commands if on_command else driven
        # The derivative acts on the rate error y' - r' (r' of a followed loop only; y' - 0.0
        # is y' exactly, so a step's run rounds as the paper's -Kd y').
        rate = r_dot[i] if followed else 0.0
        # Term by term, in a fixed order: the sums round the same way on every path.
        for gain, negative, source in terms:
            value = error if source is None else y[source] - rate if negative else z[i]
            if negative:
                accumulator[slot] -= gain * value
            else:
                accumulator[slot] += gain * value
    return LawOutput(tuple(commands), tuple(references), tuple(errors), law.loop_names)


@dataclasses.dataclass(frozen=True)
class LawMatrices:
    """u = Dy y + Dz z + Dr r + Dv r' and z' = Ey y + Ez z + Er r + Ev r': the law as a
    linear map (r' the references' rates)."""

    Dy: np.ndarray  # outputs x measurements
    Dz: np.ndarray  # outputs x loops
    Dr: np.ndarray  # outputs x loops
    Ey: np.ndarray  # loops x measurements
    Ez: np.ndarray  # loops x loops
    Er: np.ndarray  # loops x loops
    Dv: np.ndarray  # outputs x loops
    Ev: np.ndarray  # loops x loops


def law_matrices(gains: Gains, mode: str) -> LawMatrices:
    """The matrices of the (linear) law, read off :func:`evaluate` column by column.

    The law is linear in (y, z, r, r'), so evaluating it on unit vectors gives its matrices
    exactly; this keeps :func:`evaluate` the single definition of the algebra. They depend on
    (gains, mode) alone, both immutable, and every closed loop at every flight condition asks
    for them: they are computed once per pair and returned read-only (copy to change them).
    """
    return _law_matrices(gains, mode)


@functools.lru_cache(maxsize=256)
def _law_matrices(gains: Gains, mode: str) -> LawMatrices:
    matrices = _read_off(gains.law, _bind(gains, mode), ())
    for field in dataclasses.fields(matrices):
        getattr(matrices, field.name).flags.writeable = False
    return matrices


def law_matrices_along(gains: Gains, mode: str, name: str, values: Sequence[float]) -> LawMatrices:
    """:func:`law_matrices` of ``gains`` with gain ``name`` set to each of ``values``, stacked
    along a leading axis (one entry per value): the same numbers as one call per value. For
    the tuner, which reads the closed loop at three values of one gain at a time.

    They come from the law's recipe (:func:`_recipe`): the operations :func:`evaluate_bound`
    makes on each unit vector, recorded once per (law, mode), so each value meets the
    floating-point operations it meets alone, in the same order; the operations that do not
    involve ``name`` are made once for all the values."""
    if name not in gains.names:
        raise ValueError(f'unknown gain name {name!r}; known: {list(gains.names)}')
    for value in values:
        check_gain(name, value)
    recipe = _recipe(gains.law, mode)
    fixed, swept = recipe.split(name)
    slots = list(recipe.slots)
    given = gains.values()
    for gain, slot in recipe.gain_slots:
        slots[slot] = float(given[gain])
    for operation, out, a, b in fixed:
        slots[out] = operation(slots[a], slots[b])
    swept_slot = recipe.gain_slot[name]
    entries: tuple[list[float], list[float]] = ([], [])  # of u, of z, value after value
    for value in values:
        slots[swept_slot] = float(value)
        for operation, out, a, b in swept:
            slots[out] = operation(slots[a], slots[b])
        for part, outputs in zip(entries, recipe.outputs, strict=True):
            part.extend([slots[slot] for slot in outputs])
    return recipe.matrices(len(values), entries)


class _Traced:
    """A value of the law's algebra made from the gains, traced through :func:`evaluate_bound`
    (a slot of the :class:`_Recipe` being recorded).

    zero: the value is +0.0 or -0.0 whatever the (finite) gains; negative_zero: it may be
    -0.0. These make the recorded operations the ones that change a value: x + z and x - z
    for a zero z are x when x cannot be -0.0 (IEEE 754, round to nearest), and x * 1.0 is x.
    """

    __slots__ = ('recorder', 'slot', 'zero', 'negative_zero')

    def __init__(self, recorder: '_Recorder', slot: int, zero: bool, negative_zero: bool) -> None:
        self.recorder = recorder
        self.slot = slot
        self.zero = zero
        self.negative_zero = negative_zero

    def __mul__(self, other: Any) -> Any:
        return self.recorder.product(self, other)

    __rmul__ = __mul__  # x * y is y * x, bit for bit

    def __add__(self, other: Any) -> Any:
        return self.recorder.sum(self, other)

    __radd__ = __add__

    def __sub__(self, other: Any) -> Any:
        return self.recorder.difference(self, other)

    def __rsub__(self, other: Any) -> Any:
        return self.recorder.difference(other, self)


def _is_zero(x: Any) -> bool:
    return x.zero if isinstance(x, _Traced) else x == 0.0


def _may_be_negative_zero(x: Any) -> bool:
    if isinstance(x, _Traced):
        return x.negative_zero
    return x == 0.0 and math.copysign(1.0, x) < 0.0


class _Recorder:
    """Records the operations of one evaluation on traced gains (:class:`_Traced`), each once
    (an operation met again on other operands' unit vectors is the same slot)."""

    def __init__(self) -> None:
        self.slots: list[float] = []
        self.program: list[tuple[Any, int, int, int]] = []
        self._made: dict = {}

    def _slot(self, key: Any, value: float) -> int:
        if key not in self._made:
            self._made[key] = len(self.slots)
            self.slots.append(value)
        return self._made[key]

    def operand(self, x: Any) -> int:
        if isinstance(x, _Traced):
            return x.slot
        return self._slot(('constant', float(x).hex()), float(x))

    def gain(self, name: str) -> _Traced:
        # A gain may be 0.0 or -0.0: it is no zero whatever the gains, and may be -0.0.
        return _Traced(self, self._slot(('gain', name), 0.0), False, True)

    def _made_by(self, operation: Any, a: Any, b: Any, zero: bool, negative_zero: bool) -> _Traced:
        key = (operation, self.operand(a), self.operand(b))
        made = key in self._made
        slot = self._slot(key, 0.0)
        if not made:
            self.program.append((operation, slot, key[1], key[2]))
        return _Traced(self, slot, zero, negative_zero)

    def product(self, a: Any, b: Any) -> Any:
        if not isinstance(b, _Traced) and b == 1.0:
            return a
        # A product may be -0.0 (a zero factor of either sign, or an underflow).
        return self._made_by(operator.mul, a, b, _is_zero(a) or _is_zero(b), True)

    def sum(self, a: Any, b: Any) -> Any:
        for x, z in ((a, b), (b, a)):
            if _is_zero(z) and not _may_be_negative_zero(x):
                return x
        # x + y is -0.0 only when both are (an exact cancellation is +0.0).
        negative_zero = _may_be_negative_zero(a) and _may_be_negative_zero(b)
        return self._made_by(operator.add, a, b, _is_zero(a) and _is_zero(b), negative_zero)

    def difference(self, a: Any, b: Any) -> Any:
        # a - (+0.0) is a for every a; a - (-0.0) is a unless a is -0.0.
        if isinstance(b, float) and b == 0.0 and math.copysign(1.0, b) > 0.0:
            return a
        if _is_zero(b) and not _may_be_negative_zero(a):
            return a
        # a - b is -0.0 only when a is -0.0 (and b +0.0).
        zero = _is_zero(a) and _is_zero(b)
        return self._made_by(operator.sub, a, b, zero, _may_be_negative_zero(a))


class _Recipe:
    """The law's matrices of one (law, mode) as operations on the gains: ``program``, steps
    (operation, out, a, b) on the slot list ``slots`` (constants filled in; a gain's slot in
    ``gain_slot``), after which, for u and for z, the slots ``outputs`` hold the entries that
    are not +0.0 whatever the gains, at the flat ``positions`` of the matrix [Dy Dz Dr Dv]
    (u) and [Ey Ez Er Ev] (z)."""

    def __init__(self, recorder: _Recorder, gain_slot: dict, entries: list, sizes: tuple) -> None:
        self.program = tuple(recorder.program)
        self.gain_slot = gain_slot
        self.gain_slots = tuple(gain_slot.items())
        columns = sum(sizes)
        self.shapes = tuple((len(rows), columns) for rows in entries)
        ends = np.cumsum((0, *sizes)).tolist()
        self.blocks = tuple(slice(s, e) for s, e in zip(ends[:-1], ends[1:], strict=True))
        outputs, positions = [], []
        for rows in entries:
            slots, places = [], []
            for row, values in enumerate(rows):
                for column, value in enumerate(values):
                    # +0.0, what the matrices start from, where nothing reaches the entry.
                    if isinstance(value, _Traced) or _may_be_negative_zero(value) or value:
                        slots.append(recorder.operand(value))
                        places.append(row * columns + column)
            outputs.append(slots)
            positions.append(np.array(places, dtype=np.intp))
        self.slots = tuple(recorder.slots)  # with the constants the outputs added
        self.outputs = tuple(outputs)
        self.positions = tuple(positions)
        self._splits: dict[str, tuple[tuple, tuple]] = {}
        self._places: dict[int, tuple[np.ndarray, ...]] = {}

    def split(self, name: str) -> tuple[tuple, tuple]:
        """(the steps that do not involve gain ``name``, those that do), each in order."""
        if name not in self._splits:
            swept = {self.gain_slot[name]}
            fixed, along = [], []
            for step in self.program:
                if step[2] in swept or step[3] in swept:
                    swept.add(step[1])
                    along.append(step)
                else:
                    fixed.append(step)
            self._splits[name] = (tuple(fixed), tuple(along))
        return self._splits[name]

    def matrices(self, count: int, entries: tuple) -> LawMatrices:
        """The LawMatrices of ``count`` sets of gains, stacked along a leading axis, from the
        values of the ``outputs`` of u and of z (set after set)."""
        if count not in self._places:
            self._places[count] = tuple(
                (np.arange(count)[:, None] * (rows * columns) + positions).ravel()
                for (rows, columns), positions in zip(self.shapes, self.positions, strict=True)
            )
        u, z = (np.zeros((count, *shape)) for shape in self.shapes)
        for matrix, places, values in zip((u, z), self._places[count], entries, strict=True):
            matrix.put(places, values)
        (dy, ey), (dz, ez), (dr, er), (dv, ev) = ((u[..., b], z[..., b]) for b in self.blocks)
        return LawMatrices(Dy=dy, Dz=dz, Dr=dr, Ey=ey, Ez=ez, Er=er, Dv=dv, Ev=ev)


# The recipes by law (identity: a law's hash walks its whole definition) and mode.
_RECIPES: dict[int, tuple[LawDefinition, dict[str, _Recipe]]] = {}


def _recipe(law: LawDefinition, mode: str) -> _Recipe:
    """:func:`_recorded_recipe`, made once per law and mode."""
    known = _RECIPES.get(id(law))
    if known is None or known[0] is not law:
        known = _RECIPES[id(law)] = (law, {})  # the law is kept: its id is not reused
    if mode not in known[1]:
        known[1][mode] = _recorded_recipe(law, mode)
    return known[1][mode]


def _recorded_recipe(law: LawDefinition, mode: str) -> _Recipe:
    """The law of ``mode`` evaluated (:func:`evaluate_bound`) on every unit vector of
    (y, z, r, r') with traced gains: the operations that make each entry of its matrices.
    Exact for finite gains (the tuner's are bounded by GAIN_LIMIT, so no product of a few of
    them overflows)."""
    recorder = _Recorder()
    traced = {name: recorder.gain(name) for name in law.gain_names}
    bound = _bound(law, mode, traced)
    loop_count = len(law.loops)
    sizes = (len(law.measurement_names), loop_count, loop_count, loop_count)
    ends = np.cumsum((0, *sizes)).tolist()
    columns = []
    for column in range(sum(sizes)):
        unit = [0.0] * sum(sizes)
        unit[column] = 1.0
        y, z, r, r_dot = (unit[s:e] for s, e in zip(ends[:-1], ends[1:], strict=True))
        result = evaluate_bound(bound, y, z, r, r_dot)
        columns.append((result.commands, result.errors))
    # Rows of u (commands) and of z (errors), entry by entry.
    entries = [
        [[column[part][row] for column in columns] for row in range(len(columns[0][part]))]
        for part in (0, 1)
    ]
    return _Recipe(recorder, {name: traced[name].slot for name in law.gain_names}, entries, sizes)


def _read_off(law: LawDefinition, bound: BoundLaw, batch: tuple) -> LawMatrices:
    """The law's matrices read off :func:`evaluate_bound` on every unit vector at once
    (``batch``: the leading shape of the gain values, () for floats)."""
    loop_count = len(law.loops)
    sizes = (len(law.measurement_names), loop_count, loop_count, loop_count)
    # Every unit vector of (y, z, r, r') at once: column k of the batch is the k-th unit
    # vector, so one evaluation (element-wise over the batch, the same floating-point
    # operations as one evaluation per column) gives every column of the matrices.
    columns = sum(sizes)
    unit = np.eye(columns)
    ends = np.cumsum((0, *sizes))
    # With gain values in a batch, each entry is the same row for every value (every sum
    # then has the batch's shape from its first term).
    rows = unit[:, None, :] if batch else unit
    args = [
        np.broadcast_to(rows[start:end], (end - start, *batch, columns))
        for start, end in zip(ends[:-1], ends[1:], strict=True)
    ]
    result = evaluate_bound(bound, *args)
    u = np.zeros((*batch, len(result.commands), columns))
    z = np.zeros((*batch, len(result.errors), columns))
    for rows, values in ((u, result.commands), (z, result.errors)):
        for row, value in enumerate(values):
            rows[..., row, :] = value  # a float 0.0 where nothing reaches that output
    (dy, ey), (dz, ez), (dr, er), (dv, ev) = (
        (u[..., start:end], z[..., start:end])
        for start, end in zip(ends[:-1], ends[1:], strict=True)
    )
    return LawMatrices(Dy=dy, Dz=dz, Dr=dr, Ey=ey, Ez=ez, Er=er, Dv=dv, Ev=ev)
