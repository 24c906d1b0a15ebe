"""Closed-loop structures of the four loops, for tuning one gain at a time (docs/tuning.md).

Every stage matrix comes from :class:`hsv_controller.closed_loop.Plant` (the state matrix of
:func:`hsv_controller.closed_loop.closed_loop`), the one definition of the control law that
the controller also uses; nothing here restates the law's algebra. A stage only chooses the
plant model, the mode, the integrators and which states to keep, and then reads the affine
structure along one gain numerically:

    A(r) = A0 + r A1,  A0 = Acl(gain = 0),  A1 = Acl(gain = 1) - A0

checked against Acl(gain = r0) and Acl(gain = 2) (:func:`affine_in_gain`).

Stages (the paper's section 5, inner to outer; one per augmentation gain, then one per mode of
:mod:`hsv_controller.loops`, :func:`stage_for`):

- ``k_a_alpha``, ``k_a_q``: augmentation on the short-period model (alpha, q): the
  (alpha, q) block of the 5-state pitch-mode closed loop without integrator, which is the
  short-period plant with d_de = -Ka_alpha d_alpha - Ka_q d_q.
- ``pitch``: Kp_theta, Ki_theta on the 5-state model (engine left out, beta = trim) with
  the augmentation closed and the theta integrator, structural zero root deflated.
- ``outer``: altitude and velocity gains on the 7-state model with the engine, altitude
  mode, theta integrator, and the h and V integrators when their integral gains are tuned.
"""

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.closed_loop import Plant
from hsv_controller.gains import Gains
from hsv_controller.loops import LawDefinition

from hsv_controller import loops

from .deflation import common_null_vector, deflate_zero_root
from .norms import frobenius_norm

SHORT_PERIOD_STATES = (1, 2)  # alpha, q in X = [V, alpha, q, h, theta]
# Relative mismatch above which A(gain) is declared not affine in the gain.
AFFINE_TOL = 1e-9
RECENT_MATRICES = 32  # closed-loop matrices a stage remembers (by gains)


class NotAffineError(ValueError):
    """The stage's closed-loop matrix is not affine in the gain being tuned."""


@dataclasses.dataclass(frozen=True)
class Stage:
    """One tuning stage: which gains it tunes and the closed-loop matrix it tunes them on.

    Attributes
    ----------
    name : str
        Stage key (``k_a_alpha``, ``k_a_q``, ``pitch``, ``outer``).
    model : str
        The model used, in words (reported).
    gain_names : tuple of str
        Gains tuned here, in sweep order (names of :class:`hsv_controller.gains.Gains`).
    matrix : callable Gains -> ndarray
        Closed-loop state matrix of the stage model at the given gains (rad/s entries for
        the angle rows; SI).
    matrices_along : callable (Gains, name, values) -> ndarray, optional
        ``matrix(gains.replace(name=v))`` for each of the values, stacked (k, n, n), the
        same numbers from one pass (the stages of this module); None: one ``matrix`` call
        per value.
    """

    name: str
    model: str
    gain_names: tuple
    matrix: Callable
    matrices_along: Callable | None = None

    def poles(self, gains: Gains) -> np.ndarray:
        """Closed-loop poles of the stage model at ``gains`` (rad/s)."""
        return np.linalg.eigvals(self.matrix(gains))

    def along(self, gains: Gains, name: str, values: Sequence[float]) -> np.ndarray:
        """The stage matrix at ``gains`` with gain ``name`` set to each of ``values``:
        a stack (k, n, n)."""
        if self.matrices_along is not None:
            return self.matrices_along(gains, name, values)
        return np.array([self.matrix(gains.replace(**{name: value})) for value in values])


def affine_in_gain(stage: Stage, gains: Gains, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(A0, A1) with stage.matrix(gains with name = r) = A0 + r A1 (docs/tuning.md).

    Raises NotAffineError (naming stage and gain) if the stage matrix at the current value
    r0 (at r = 2 if r0 is 0 or 1) is not reproduced to AFFINE_TOL, e.g. a derivative gain closing an
    algebraic loop.
    """
    r0 = gains[name]
    # One check off the two points that define the line: the current value (or 2); the three
    # matrices from one pass (Stage.along).
    r = r0 if r0 not in (0.0, 1.0) else 2.0
    A0, unit, checked = stage.along(gains, name, (0.0, 1.0, r))
    A1 = unit - A0
    scale = frobenius_norm(A0) + frobenius_norm(A1) * max(1.0, abs(r0))
    mismatch = frobenius_norm(checked - (A0 + r * A1))
    if mismatch > AFFINE_TOL * scale:
        raise NotAffineError(
            f'stage {stage.name}: the closed loop is not affine in {name} '
            f'(relative mismatch {mismatch / scale:.2g} at {name} = {r:g})'
        )
    return A0, A1


class _Recent:
    """A stage's matrices remembered for the last RECENT_MATRICES gains (read-only).

    ``along(gains, name, values)`` computes the matrices along one gain in one pass (a
    stack). The iteration asks again for matrices it has just made: the poles after a sweep
    are at the gains where the next sweep starts, with the line of the stage's first gain
    ``first`` through them, and a gain left unchanged repeats its line. So a matrix asked
    for alone is computed with that line (the first gain at 0, 1 and its value: the next
    :func:`affine_in_gain` then computes nothing), and a line is only computed where one of
    its matrices is not remembered. The matrices are remembered by the gains' values (in
    the law's order; equal values, equal Gains) of gains of one law, the last one asked.
    """

    def __init__(self, along: Callable, first: str | None) -> None:
        self._along = along
        self._first = first
        self._matrices: dict = {}
        self._law: LawDefinition | None = None
        self._index: dict[str, int] = {}

    def _values(self, gains: Gains) -> list:
        """The values of ``gains``, after forgetting the matrices of another law."""
        if gains.law is not self._law:
            self._matrices.clear()
            self._law = gains.law
            self._index = {name: i for i, name in enumerate(gains.names)}
        return list(gains.values().values())

    def matrix(self, gains: Gains) -> npt.NDArray[np.float64]:
        key = tuple(self._values(gains))
        if key not in self._matrices:
            if self._first is None:  # a stage without gains of its own: the matrix alone
                name = gains.names[0]
                self.along(gains, name, (gains[name],))
            else:
                self.along(gains, self._first, (0.0, 1.0, gains[self._first]))
        return self._matrices[key]

    def along(self, gains: Gains, name: str, values: Sequence[float]) -> npt.NDArray[np.float64]:
        changed = self._values(gains)
        if name not in self._index:
            return self._along(gains, name, values)  # which names the unknown gain
        index = self._index[name]
        keys = []
        for value in values:
            changed[index] = value
            keys.append(tuple(changed))
        matrices = self._matrices
        if all(key in matrices for key in keys):
            return np.array([matrices[key] for key in keys])
        stack = self._along(gains, name, values)
        for key, value in zip(keys, stack, strict=True):
            matrices.pop(key, None)
            if len(matrices) >= RECENT_MATRICES:
                del matrices[next(iter(matrices))]
            value = value.copy()
            value.flags.writeable = False
            matrices[key] = value
        return stack


class SharedPlants:
    """The plants of one linear model, for stages evaluated at fixed gains (a check of a
    schedule, a guarded domain), shared by every stage built with it.

    Each model's :class:`hsv_controller.closed_loop.Plant` (the law's measurement) is made
    once, and a stage's matrix asked for alone is one closed loop at those gains (not its
    first gain's line, which the tuner reads next), remembered for the last gains: the two
    augmentation stages read the same closed loop (the short-period block of the 5-state
    model without integrator), the same numbers as the line's (closed_loop.Plant computes
    each matrix of a stack as it computes one alone).
    """

    def __init__(self, linear_model: Any) -> None:
        self._linear_model = linear_model
        self._plants: dict = {}
        self._matrices: dict = {}

    def plant(self, model: int, law: LawDefinition) -> Plant:
        """The Plant of the 5- or 7-state model (``model``) of ``law``."""
        key = (model, id(law))  # the law is kept alive with it
        if key not in self._plants:
            linear = self._linear_model
            A, B = (linear.A5, linear.B5) if model == 5 else (linear.A7, linear.B7)
            self._plants[key] = (law, Plant(A, B, law))
        return self._plants[key][1]

    def state_matrix(
        self, model: int, gains: Gains, mode: str, integrators: tuple
    ) -> npt.NDArray[np.float64]:
        """``plant(model, gains.law).state_matrix(gains, mode, integrators)``, read-only,
        computed once for the last gains."""
        key = (model, mode, integrators)
        known = self._matrices.get(key)
        if known is None or known[0] != gains:
            matrix = self.plant(model, gains.law).state_matrix(gains, mode, integrators)
            matrix.flags.writeable = False
            known = self._matrices[key] = (gains, matrix)
        return known[1]


def _alone(single: Callable) -> Callable:
    """A stage's matrix alone from ``single`` (gains -> matrix), remembered for the last
    gains, read-only (a check reads the poles and then the failing stages at the same)."""
    last: list = []

    def matrix(gains: Gains) -> npt.NDArray[np.float64]:
        if not last or last[0] != gains:
            value = single(gains)  # a new array, or one already read-only
            value.flags.writeable = False
            last[:] = [gains, value]
        return last[1]

    return matrix


def augmentation_stage(
    linear_model: Any,
    name: str,
    gain_names: Sequence[str],
    plants: SharedPlants | None = None,
) -> Stage:
    """A short-period (alpha, q) stage tuning ``gain_names`` (Ka_alpha and/or Ka_q).

    ``plants``: the stage is evaluated at fixed gains, with the plants of
    :class:`SharedPlants`."""
    keep = np.ix_(SHORT_PERIOD_STATES, SHORT_PERIOD_STATES)
    shared = SharedPlants(linear_model) if plants is None else plants

    def along(gains: Gains, name: str, values: Sequence[float]) -> npt.NDArray[np.float64]:
        stack = shared.plant(5, gains.law).state_matrices_along(gains, 'pitch', name, values, ())
        return stack[:, keep[0], keep[1]]

    recent = _Recent(along, next(iter(gain_names), None))
    matrix = recent.matrix
    if plants is not None:
        matrix = _alone(lambda gains: plants.state_matrix(5, gains, 'pitch', ())[keep])
    return Stage(
        name=name,
        model='short-period (alpha, q) of the 5-state model, d_de = -Ka_alpha alpha - Ka_q q',
        gain_names=tuple(gain_names),
        matrix=matrix,
        matrices_along=recent.along,
    )


_STRUCTURES: dict = {}  # (id(law), mode, gain names) -> (law, its mode_stage structure)


def _mode_structure(law: LawDefinition, mode: str, gain_names: tuple) -> tuple:
    """(definition, integrators, probe gains) of :func:`mode_stage`, functions of the law,
    the mode and the gains tuned, made once (a check builds the stages at every condition).

    The probes are the gains of the closed loops whose common null vector is deflated: zero,
    each of ``gain_names`` at 1, the augmentation at 1, and the mode's other gains (held
    upstream or fixed) at 1, since a root they move is not structural.
    """
    key = (id(law), mode, gain_names)  # the law is kept alive with it: its id stays its own
    if key not in _STRUCTURES:
        definition = law.mode(mode)
        followed = set(definition.follows)
        active = law.active_loops(mode)
        integrators = tuple(
            loop.name
            for loop in law.loops
            if loop in active
            and loop.integral
            and (loop.name not in followed or loop.integral.name in gain_names)
        )
        probes = [Gains(law)] + [Gains(law, **{name: 1.0}) for name in gain_names]
        probes += [Gains(law, **{f.gain.name: 1.0 for f in law.augmentation})]
        held = [g.name for loop in active for g in loop.gains]
        held = [name for name in held if name not in gain_names]
        if held:
            probes += [Gains(law, **{name: 1.0 for name in held})]
        _STRUCTURES[key] = (law, (definition, integrators, tuple(probes)))
    return _STRUCTURES[key][1]


def mode_stage(
    linear_model: Any,
    mode: str,
    gain_names: Sequence[str] | None = None,
    law: LawDefinition = loops.LAW,
    plants: SharedPlants | None = None,
) -> Stage:
    """The loops that ``mode`` of ``law`` follows, tuned on the mode's model
    (hsv_controller.loops.Mode).

    The integrators in the model: those of the inner loops the followed ones drive (their
    gains are upstream, nonzero), and of a followed loop only when its integral gain is tuned
    here (an integrator with zero gain is a pole at 0 that no other gain moves). On the
    5-state model the structural zero root is deflated (:mod:`gm_tuner.deflation`); its null
    vector is found once, from the closed loop at zero and at unit gains (it does not depend
    on them), so the deflated family stays affine in every gain.

    ``plants``: the stage is evaluated at fixed gains, with the plants of
    :class:`SharedPlants`.
    """
    if gain_names is None:
        gain_names = law.stage_gains(law.mode(mode).stage)
    gain_names = tuple(gain_names)
    definition, integrators, probe_gains = _mode_structure(law, mode, gain_names)
    shared = SharedPlants(linear_model) if plants is None else plants
    plant = shared.plant(definition.model, law)

    # A root that no gain moves (the 5-state model's family of level-flight equilibria, or
    # the altitude in a mode that does not control it) is deflated before tuning: the
    # closed loops at the probes' gains, in one pass.
    probes = list(plant.state_matrices(probe_gains, mode, integrators))

    def full_along(gains, name, values):
        return plant.state_matrices_along(gains, mode, name, values, integrators)

    def alone(gains: Gains) -> npt.NDArray[np.float64]:
        return shared.state_matrix(definition.model, gains, mode, integrators)

    try:
        vector, column_scale = common_null_vector(probes)
    except ValueError:
        along, single, deflated = full_along, alone, ''
    else:

        def along(gains, name, values):
            return deflate_zero_root(full_along(gains, name, values), vector, column_scale)

        def single(gains):
            return deflate_zero_root(alone(gains), vector, column_scale)

        deflated = ', structural zero root deflated'
    recent = _Recent(along, next(iter(gain_names), None))
    if definition.model == 5:
        plural = 's' if len(integrators) > 1 else ''
        model = (
            f'5-state (V, alpha, q, h, theta) + {", ".join(integrators)} integrator{plural}, '
            f'engine left out, augmentation closed{deflated}'
        )
    else:
        model = (
            f'7-state (V, alpha, q, h, theta, beta, beta_dot) with the engine, {mode} mode, '
            f'integrators {", ".join(integrators)}{deflated}'
        )
    return Stage(
        name=definition.stage,
        model=model,
        gain_names=gain_names,
        matrix=recent.matrix if plants is None else _alone(single),
        matrices_along=recent.along,
    )


def pitch_stage(linear_model: Any, gain_names: Sequence[str] | None = None) -> Stage:
    """Pitch loop on the 5-state model + theta integrator, structural zero root deflated."""
    return mode_stage(linear_model, 'pitch', gain_names)


def outer_stage(linear_model: Any, gain_names: Sequence[str] | None = None) -> Stage:
    """Altitude and velocity loops on the 7-state model with the engine (altitude mode)."""
    return mode_stage(linear_model, 'altitude', gain_names)


def stage_for(
    linear_model: Any,
    stage: str,
    gain_names: Sequence[str] | None = None,
    law: LawDefinition = loops.LAW,
    plants: SharedPlants | None = None,
) -> Stage:
    """The Stage of ``law`` called ``stage``: an augmentation gain's, or the stage of a mode
    (``plants``: evaluated at fixed gains, :class:`SharedPlants`)."""
    if stage in (f.gain.name for f in law.augmentation):
        return augmentation_stage(linear_model, stage, gain_names or (stage,), plants)
    for definition in law.modes:
        if definition.stage == stage:
            return mode_stage(linear_model, definition.name, gain_names, law, plants)
    raise ValueError(f'unknown stage {stage!r}; stages are {list(law.stage_names)}')


def paper_stages(
    linear_model: Any,
    outer_gains: Sequence[str] | None = None,
    law: LawDefinition = loops.LAW,
) -> tuple[Stage, ...]:
    """The stages of ``law`` in the paper's order: Ka_alpha, Ka_q, pitch, outer (and one per
    added mode)."""
    return tuple(
        stage_for(linear_model, name, outer_gains if name == 'outer' else None, law)
        for name in law.stage_names
    )
