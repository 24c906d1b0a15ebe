"""The linear closed loop of the law with a linear plant (docs/control_law.md).

For the plant x' = A x + B u_p (the 5- or 7-state model of :mod:`hsv_sim.linearize`) and the
law u = Dy y + Dz z + Dr r, z' = Ey y + Ez z + Er r of :mod:`hsv_controller.control_law`,
with the measurement y = C x + D u_p (five state deviations, then h' and V') and
u_p = M u (M maps the law's [delta_e, beta_c] onto the plant's input order):

    u = (I - Dy D M)^-1 (Dy C x + Dz z + Dr r + Dv r') = Kx x + Kz z + Kr r + Kv r'
    [x; z]' = [[A + B M Kx, B M Kz], [Ey (C + D M Kx), Ez + Ey D M Kz]] [x; z] + [...] r
              + [...] r'

(r' the references' rates, the law's feed-forward Kd r'; the poles do not depend on it.)

In the 7-state model h' and V' do not depend on u (D = 0), so the closed-loop matrix is affine
in every gain; in the 5-state model (engine neglected, beta = beta_c) V' depends on beta and
the velocity derivative gain closes an algebraic loop.
"""

import dataclasses
import functools
from collections.abc import Sequence

import numpy as np

from hsv_controller import control_law, loops
from hsv_controller.gains import Gains
from hsv_controller.loops import LawDefinition

# Plant input order: the 7-state model takes [delta_e, beta_c] (the law's order); the 5-state
# model takes [beta, delta_e] (the paper's order, with beta = beta_c).
INPUT_MAPS = {
    7: np.eye(2),
    5: np.array([[0.0, 1.0], [1.0, 0.0]]),
}


@dataclasses.dataclass(frozen=True)
class ClosedLoop:
    """[x; z]' = A [x; z] + B r + B_rate r', r the deviation setpoints (theta, h, V) and
    r' their rates."""

    A: np.ndarray
    B: np.ndarray
    states: tuple
    B_rate: np.ndarray | None = None

    @property
    def poles(self) -> np.ndarray:
        return np.linalg.eigvals(self.A)


def measurement_matrices(
    A: np.ndarray, B: np.ndarray, law: LawDefinition = loops.LAW
) -> tuple[np.ndarray, np.ndarray]:
    """C and D of y = C x + D u_p for the plant (A, B); y as in ``law.measurement_names``."""
    n = A.shape[0]
    C = np.zeros((len(law.measurement_names), n))
    D = np.zeros((len(law.measurement_names), B.shape[1]))
    rigid = len(loops.RIGID_BODY_STATES)  # the first states of both plant models
    C[:rigid, :rigid] = np.eye(rigid)
    row = rigid
    for loop in law.loops:
        if loop.derivative:  # the measured rate c x' = c (A x + B u_p)
            for state, weight in loop.measured.items():
                index = loops.RIGID_BODY_STATES.index(state)
                C[row] += weight * A[index]
                D[row] += weight * B[index]
            row += 1
    return C, D


def acting_integrators(gains: Gains, mode: str) -> tuple[str, ...]:
    """The integrators of ``mode`` that act (the law's loop order): every active loop's that has an
    integral gain, but a followed loop's only when that gain is nonzero (its integrator would
    be a pole at 0 that no gain or model parameter moves; an inner loop's integrator is fed
    by the nonzero gains of the loop driving it)."""
    law = gains.law
    followed = set(law.mode(mode).follows)
    active = law.active_loops(mode)
    return tuple(
        loop.name
        for loop in law.loops
        if loop in active
        and loop.integral
        and (loop.name not in followed or gains[loop.integral.name] != 0.0)
    )


class Plant:
    """A linear plant (A, B) with the measurement of ``law`` (:func:`measurement_matrices`)
    made once, for the closed loops of many gains and modes (:meth:`closed_loop`); the tuner
    closes a dozen loops on each plant."""

    def __init__(self, A: np.ndarray, B: np.ndarray, law: LawDefinition = loops.LAW) -> None:
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        n = self.A.shape[0]
        if n not in INPUT_MAPS:
            raise ValueError(f'plant must have 5 or 7 states, not {n}')
        self.law = law
        self.M = INPUT_MAPS[n]
        self.C, self.D = measurement_matrices(self.A, self.B, law)
        self.BM = self.B @ self.M
        self.DM = self.D @ self.M
        # The measurements that depend on the input (rows of D that are not zero): with none
        # (the 7-state model), or none read by the law (Dy zero there), Dy D M is zero.
        self._direct = np.flatnonzero(self.D.any(axis=-1))
        self._eye = np.eye(len(loops.OUTPUTS))
        self._eye.flags.writeable = False
        self._kept: dict[tuple[str, ...], tuple[list[int], tuple[np.ndarray, ...]]] = {}
        self._checked: set[tuple[str, ...]] = set()  # integrator sets of known loops

    def state_matrix(
        self, gains: Gains, mode: str, integrators: Sequence[str] | None = None
    ) -> np.ndarray:
        """``closed_loop(gains, mode, integrators).A`` alone (the same operations), for the
        tuner, which closes thousands of loops and reads only their state matrix."""
        return self._state_matrix(gains, mode, self._integrators(gains, mode, integrators))

    def _integrators(self, gains, mode, integrators):
        if gains.law is not self.law and gains.law != self.law:
            raise ValueError('the gains are of another law than the plant was made for')
        names = self.law.loop_names
        if integrators is None:
            active = {loop.name for loop in self.law.active_loops(mode)}
            return tuple(name for name in names if name in active)
        integrators = tuple(integrators)
        if integrators not in self._checked:
            unknown = sorted(set(integrators) - set(names))
            if unknown:
                raise ValueError(f'unknown integrator(s) {unknown}; choose from {list(names)}')
            self._checked.add(integrators)
        return integrators

    def state_matrices_along(
        self,
        gains: Gains,
        mode: str,
        name: str,
        values: Sequence[float],
        integrators: Sequence[str] | None = None,
    ) -> np.ndarray:
        """``state_matrix(gains.replace(name=v), mode, integrators)`` for each of ``values``,
        stacked (k, n, n): the same numbers, from one pass over the stack
        (:func:`control_law.law_matrices_along`; every operation here works per matrix)."""
        law = control_law.law_matrices_along(gains, mode, name, values)
        return self._closed(law, self._integrators(gains, mode, integrators))

    def state_matrices(
        self, gains: Sequence[Gains], mode: str, integrators: Sequence[str] | None = None
    ) -> np.ndarray:
        """``state_matrix(g, mode, integrators)`` for each ``g`` of ``gains``, stacked
        (k, n, n): the same numbers, from one pass over the stack of their law matrices
        (every operation here works per matrix)."""
        gains = tuple(gains)
        kept = {self._integrators(g, mode, integrators) for g in gains}
        if len(kept) != 1:
            raise ValueError('state_matrices needs gains whose integrators are the same')
        return self._closed(_stacked_law_matrices(gains, mode), kept.pop())

    def _state_matrix(self, gains, mode, integrators):
        return self._closed(control_law.law_matrices(gains, mode), integrators)

    def _keep(self, integrators):
        """The kept integrators' indices in the law's loops, and the index of their block of
        a loops x loops matrix."""
        integrators = tuple(integrators)
        if integrators not in self._kept:
            names = self.law.loop_names
            keep = [names.index(name) for name in integrators]
            self._kept[integrators] = (keep, np.ix_(keep, keep))
        return self._kept[integrators]

    def _loop(self, law):
        """(I - Dy D M)^-1 of the law's matrices (a stack of them along a leading axis: a
        stack), or None when Dy D M is zero: then it is I to the bit."""
        direct = self._direct
        if not direct.size or not law.Dy[..., direct].any():
            # Every product in Dy D is a zero times a finite number: I - Dy D M is I and its
            # inverse I exactly, and I @ X is X (the law's matrices hold no -0.0).
            return None
        return np.linalg.inv(self._eye - law.Dy @ self.D @ self.M)

    def _closed(self, law, integrators):
        """The closed-loop state matrix from the law's matrices (of one set of gains, or
        stacks of them along a leading axis: then a stack).

        The operations are those of the algebra in the module docstring, each association
        as written there; the ones whose result is known to the bit are skipped: the
        inverse when it is I (:meth:`_loop`), and with D = 0 the terms D M (...), which are
        zeros that leave what they are added to as it is (C and Ez hold no -0.0)."""
        keep, block = self._keep(integrators)
        A, C, D, M, BM = self.A, self.C, self.D, self.M, self.BM
        loop = self._loop(law)
        if loop is None:
            Kx = law.Dy @ C
            # The layout of a product, as I @ Dz[..., keep] had: the same BLAS call below.
            Kz = np.ascontiguousarray(law.Dz[..., keep])
        else:
            Kx = loop @ law.Dy @ C
            Kz = loop @ law.Dz[..., keep]
        Ey = law.Ey[..., keep, :]
        n = A.shape[0]
        size = n + len(keep)
        a = np.empty((*Kx.shape[:-2], size, size))
        a[..., :n, :n] = A + BM @ Kx
        a[..., :n, n:] = BM @ Kz
        Ez = law.Ez[(..., *block)]
        if self._direct.size:
            EyDM = Ey @ D @ M
            a[..., n:, :n] = Ey @ (C + self.DM @ Kx)
            a[..., n:, n:] = Ez + EyDM @ Kz
        else:
            a[..., n:, :n] = Ey @ C
            a[..., n:, n:] = Ez
        return a

    def closed_loop(
        self,
        gains: Gains,
        mode: str,
        integrators: Sequence[str] | None = None,
        state_names: Sequence[str] | None = None,
    ) -> ClosedLoop:
        """:func:`closed_loop` of this plant (``gains`` of the plant's law)."""
        integrators = self._integrators(gains, mode, integrators)
        a = self._state_matrix(gains, mode, integrators)
        law = control_law.law_matrices(gains, mode)
        keep = self._keep(integrators)[0]
        loop = np.linalg.inv(self._eye - law.Dy @ self.D @ self.M)
        EyDM = law.Ey[..., keep, :] @ self.D @ self.M
        Kr = loop @ law.Dr
        Kv = loop @ law.Dv
        BM = self.BM
        n = self.A.shape[0]
        b = np.vstack([BM @ Kr, law.Er[keep] + EyDM @ Kr])
        b_rate = np.vstack([BM @ Kv, law.Ev[keep] + EyDM @ Kv])
        names = tuple(state_names or ()) or tuple(f'x{i}' for i in range(n))
        states = names + tuple(f'int_e_{name}' for name in integrators)
        return ClosedLoop(A=a, B=b, states=states, B_rate=b_rate)


@functools.lru_cache(maxsize=64)
def _stacked_law_matrices(gains: tuple[Gains, ...], mode: str) -> control_law.LawMatrices:
    """The law matrices of each of ``gains`` stacked along a leading axis (read-only, made
    once: the tuner's deflation probes ask for the same gains at every flight condition)."""
    laws = [control_law.law_matrices(g, mode) for g in gains]
    stack = {}
    for field in dataclasses.fields(control_law.LawMatrices):
        stack[field.name] = np.stack([getattr(law, field.name) for law in laws])
        stack[field.name].flags.writeable = False
    return control_law.LawMatrices(**stack)


def closed_loop(
    A: np.ndarray,
    B: np.ndarray,
    gains: Gains,
    mode: str,
    integrators: Sequence[str] | None = None,
    state_names: Sequence[str] | None = None,
) -> ClosedLoop:
    """The closed loop of ``gains`` in ``mode`` with the plant (A, B).

    integrators: which of the loops' integrator states (loop names of ``gains.law``) to keep;
    default: those that integrate in the mode. An integrator left out is held at zero.
    """
    return Plant(A, B, gains.law).closed_loop(gains, mode, integrators, state_names)
