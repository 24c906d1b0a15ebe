"""The plant as a discrete-time system: state, held command, one period of RK4, the envelope.

One control period of the simulated vehicle, with no ROS and no clock, so that every loop that
flies the model (the ``hsv_plant`` node, the offline closed loop of
:mod:`hsv_controller.simulation`, batch and gain-scheduled runs) steps it the same way and they
agree to the last bit. With T the control period and k the sample index (t_k = k T):

    x_(k+1) = propagate(f, x_k, u_k, T)       (RK4 in equal substeps, u_k held: zero-order hold)
    x'_(k+1) = f(x_(k+1), u_k)                (the derivative published with the state)

and the step is refused (the plant keeps x_k and says why) if x_(k+1) is not finite, leaves the
flight envelope, or its derivative is not finite, or if the model raises an arithmetic error
on the way: a diverging run stops cleanly and never yields NaN.

:class:`BatchPlant` is the same step for N vehicles that differ in their uncertainty
multipliers (the batch simulation of :mod:`hsv_controller.batch`): the state is (7, N), each
column propagated with its own held command by the same RK4 and model code, compiled
(:mod:`hsv_sim.compiled` traces ``rk4_floats`` and ``Model.rates`` and compiles what they
do: each column steps as its :class:`Plant`, bit for bit), and checked against the same
envelope; a column whose step is refused stops there with the :class:`Stop` its
:class:`Plant` would give and leaves the arrays, so it never touches the others.
"""

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from hsv_sim import compiled
from hsv_sim.dynamics import Model
from hsv_sim.envelope import Envelope
from hsv_sim.integrate import DEFAULT_STEP, rk4_floats, substeps
from hsv_sim.vehicle import Uncertainty


@dataclasses.dataclass(frozen=True)
class Stop:
    """Why a run ended before its duration: the first state that left the envelope."""

    time: float  # s, the simulation time of the refused state
    reason: str  # one line, with the offending state and bound


def _check_period(period: float) -> None:
    if not (period > 0.0 and math.isfinite(period)):
        raise ValueError(f'period must be finite and > 0, not {period}')


def _derivative_violation(x_dot: Sequence[float] | np.ndarray) -> str | None:
    """None if every entry of x_dot (an array or a sequence of floats) is finite, else why."""
    # A finite sum has finite terms (inf and NaN propagate); only an overflowing sum of
    # finite terms needs the second look.
    if math.isfinite(sum(x_dot)) or all(map(math.isfinite, x_dot)):
        return None
    return f'state derivative is not finite ({[float(v) for v in x_dot]})'


class Plant:
    """The vehicle stepped one control period at a time (see the module docstring).

    Parameters
    ----------
    model : hsv_sim.dynamics.Model
        The model flown (the true one, with its uncertainty); may be replaced between steps.
    x0 : array_like, shape (7,)
        Initial state [V, alpha, q, h, theta, beta, beta_dot] (SI, rad), usually the trim.
    u0 : array_like, shape (2,)
        Command [delta_e, beta_c] (rad, -) held before the first step (the trim command).
    period : float
        Control period T, s: the simulation time of one :meth:`step`.
    integration_step : float
        Largest RK4 step, s (the period is split into equal substeps).
    envelope : hsv_sim.envelope.Envelope, optional
        Bounds the state must stay in (default: :class:`~hsv_sim.envelope.Envelope()`).
    propagator : callable, optional
        ``propagator(model, x, u, duration) -> x`` replaces RK4 (e.g. a reference integrator).

    Attributes
    ----------
    x : numpy.ndarray, shape (7,)
        The state at :attr:`time`; read-only by convention (a new array after every step).
    u : sequence of 2 floats
        The command held over the last period (``u0`` before the first step).
    step_index : int
        k, the number of accepted steps.
    stop : Stop or None
        Set once a step has been refused; later steps are refused with the same stop.
    """

    def __init__(
        self,
        model: Model,
        x0: ArrayLike,
        u0: Sequence[float] | np.ndarray,
        period: float,
        integration_step: float = DEFAULT_STEP,
        envelope: Envelope | None = None,
        propagator: Callable[..., Any] | None = None,
    ) -> None:
        _check_period(period)
        self._model = model
        self.period = float(period)
        self.envelope = envelope or Envelope()
        self._propagator = propagator
        self._substeps = substeps(self.period, integration_step)
        self._state = np.array(x0, dtype=float).tolist()
        self._x: np.ndarray | None = None
        self.u = [float(v) for v in u0]
        self.step_index = 0
        self._rates: tuple | None = None
        self._x_dot: np.ndarray | None = None
        self.stop: Stop | None = None
        reason = self.envelope.violation(self._state) or _derivative_violation(
            self.derivative_values
        )
        if reason is not None:
            self.stop = Stop(time=0.0, reason=reason)

    @property
    def model(self) -> Model:
        return self._model

    @model.setter
    def model(self, model: Model) -> None:
        """A new model (uncertainty set at run time) acts from the next step on."""
        self._model = model
        self._rates = self._x_dot = None

    @property
    def time(self) -> float:
        """t_k = k T, s."""
        return self.step_index * self.period

    @property
    def x(self) -> np.ndarray:
        """x_k, the state at :attr:`time` (an array made once per step)."""
        if self._x is None:
            self._x = np.array(self._state)
        return self._x

    @property
    def x_values(self) -> list:
        """x_k as a list of 7 floats, the same numbers as :attr:`x` without an array.

        Read-only by convention: the plant steps from it.
        """
        return self._state

    @property
    def derivative(self) -> np.ndarray:
        """x'_k = f(x_k, u_(k-1)), the derivative of the current state under the held command."""
        if self._x_dot is None:
            self._x_dot = np.array(self.derivative_values)
        return self._x_dot

    @property
    def derivative_values(self) -> tuple:
        """:attr:`derivative` as a tuple of 7 floats (no array made)."""
        if self._rates is None:
            self._rates = tuple(map(float, self._model.rates(self._state, self.u)))
        return self._rates

    def step(self, u: Sequence[float] | np.ndarray) -> Stop | None:
        """Advance one period with ``u`` held; None, or the :class:`Stop` if refused.

        A refused step changes nothing but :attr:`stop`: x, u and the time stay those of the
        last good state.
        """
        if self.stop is not None:
            return self.stop
        # Plain floats through RK4, the check and the derivative (the same arithmetic as on
        # arrays, at a fraction of the cost); the arrays only when someone reads them.
        u = u.tolist() if type(u) is np.ndarray and u.dtype == np.float64 else list(map(float, u))
        x_dot = None
        try:
            if self._propagator is None:
                x_next = rk4_floats(self._model, self._state, u, *self._substeps)
            else:
                x_next = [float(v) for v in self._propagator(self._model, self.x, u, self.period)]
            reason = self.envelope.violation(x_next)
            if reason is None:
                x_dot = self._model.rates(x_next, u)
                reason = _derivative_violation(x_dot)
        except (ArithmeticError, ValueError) as exc:  # the model failed at an extreme state
            reason = f'numerical failure of the model: {type(exc).__name__}: {exc}'
        if reason is not None:
            self.stop = Stop(time=(self.step_index + 1) * self.period, reason=reason)
            return self.stop
        self._state, self.u, self._rates = x_next, u, x_dot
        self._x = self._x_dot = None
        self.step_index += 1
        return None


class BatchPlant:
    """N vehicles stepped one control period at a time, as N :class:`Plant` (module docstring).

    Parameters
    ----------
    model : hsv_sim.dynamics.Model
        The model flown; its uncertainty is replaced by each sample's.
    uncertainties : sequence of hsv_sim.vehicle.Uncertainty
        The N samples' multipliers.
    x0 : array_like, shape (7,)
        Initial state of every sample (SI, rad), usually the trim.
    u0 : array_like, shape (2,)
        Command held before the first step, every sample.
    period, integration_step, envelope
        As for :class:`Plant`.

    Attributes
    ----------
    kernels : module
        The compiled plant (:func:`hsv_sim.compiled.plant_kernels`): ``rates``, ``step`` and
        their per-sample point functions ``_rates_point``, ``_step_point``.
    multipliers : numpy.ndarray, shape (9, n)
        The flying samples' multipliers, rows in :func:`hsv_sim.compiled.multiplier_inputs` order.
    low, high : numpy.ndarray, shape (7,)
        The envelope's bounds.
    index : numpy.ndarray of int, shape (n,)
        The samples still flying, in order; the columns of :attr:`x`, :attr:`u` and
        :attr:`derivative` are theirs.
    x : numpy.ndarray, shape (7, n)
        Their states at :attr:`time`.
    u : numpy.ndarray, shape (2, n)
        Their commands held over the last period.
    stops : list of Stop or None, length N
        Per sample: None while it flies (or completed), else when and why it stopped.
    step_index : int
        k, the number of steps.
    """

    def __init__(
        self,
        model: Model,
        uncertainties: Sequence[Uncertainty],
        x0: ArrayLike,
        u0: Sequence[float] | np.ndarray,
        period: float,
        integration_step: float = DEFAULT_STEP,
        envelope: Envelope | None = None,
    ) -> None:
        samples = list(uncertainties)
        if not samples:
            raise ValueError('a batch plant needs at least one sample')
        _check_period(period)
        self.period = float(period)
        self.integration_step = integration_step
        self.envelope = envelope or Envelope()
        self.uncertainty = Uncertainty.stacked(samples)
        # The compiled plant (hsv_sim.compiled): the model's own code, traced and compiled.
        self.kernels = compiled.plant_kernels(model, *substeps(self.period, integration_step))
        self.multipliers = compiled.multiplier_rows(self.uncertainty)
        self.low, self.high = (np.array(b) for b in zip(*self.envelope.bounds(), strict=True))
        count = len(samples)
        self.index = np.arange(count)
        self.u = np.repeat(np.asarray(u0, dtype=float)[:, None], count, axis=1)
        self.stops: list[Stop | None] = [None] * count
        self.step_index = 0
        x = np.repeat(np.asarray(x0, dtype=float)[:, None], count, axis=1)
        self._run(self.kernels.rates, x, self.u)

    @property
    def time(self) -> float:
        """t_k = k T, s."""
        return self.step_index * self.period

    def _run(self, kernel: Callable[..., None], x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x, derivative = kernel(x, u) for the flying samples; drop the refused ones."""
        self.x, self.derivative = np.empty_like(x), np.empty_like(x)
        good = np.empty((1, x.shape[1]), dtype=bool)
        kernel(x, u, self.multipliers, self.low, self.high, self.x, self.derivative, good)
        return self._drop_refused(good[0])

    def step(self, u: ArrayLike) -> np.ndarray:
        """Advance the flying samples one period with ``u`` (2, n) held.

        Returns the mask (n,) of the samples that go on; the refused ones have their
        :attr:`stops` and leave the arrays (callers holding per-sample state select with
        the mask).
        """
        self.u = np.ascontiguousarray(u, dtype=float)
        self.step_index += 1
        return self._run(self.kernels.step, self.x, self.u)

    def refusal(
        self, x: npt.NDArray[np.float64], derivative: npt.NDArray[np.float64], step_index: int
    ) -> Stop:
        """The :class:`Stop` of a sample refused at step ``step_index`` with state x and
        derivative (those of the refused step), with :class:`Plant`'s reason."""
        reason = self.envelope.violation(x) or _derivative_violation(derivative)
        # A refused sample fails one of the two checks (the kernel's flag is their conjunction).
        assert reason is not None
        return Stop(time=step_index * self.period, reason=reason)

    def _drop_refused(self, good: np.ndarray) -> np.ndarray:
        """Stop the samples whose state leaves the envelope or whose derivative is not finite
        (with :class:`Plant`'s reasons); the mask of those kept."""
        if good.all():
            return good
        for column in np.flatnonzero(~good):
            self.stops[self.index[column]] = self.refusal(
                self.x[:, column], self.derivative[:, column], self.step_index
            )
        self.index = self.index[good]
        self.x, self.u, self.derivative = self.x[:, good], self.u[:, good], self.derivative[:, good]
        self.multipliers = self.multipliers[:, good]
        return good
