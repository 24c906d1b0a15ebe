"""The paper's tuning iteration (Fig. 4, Eqs. 8-12; docs/tuning.md).

For one stage with target region Omega_t, sweep over its gains; for each gain, with the
others fixed:

1. compute the current poles Lambda and the iterative region Omega_U (Eqs. 8-11), which
   contains Lambda and shrinks to Omega_t as the poles improve:
   - all poles with Re < 0: alpha_U = alpha_t if alpha_L < alpha_t else alpha_L + d,
     xi_U = xi_t if xi_L > xi_t else xi_L - d_xi, omega_U = omega_t if omega_L < omega_t
     else omega_L + d (Eq. 8: max{alpha_t, alpha_L}, min{xi_t, xi_L}, max{omega_t, omega_L})
   - a pole with Re >= 0 (Fig. 3, Eq. 10): alpha_U = alpha_L + d, omega_U as above, no
     damping cone;
   alpha_L = max Re(l), xi_L = min damping, omega_L = max |l|. The margins d, d_xi are
   needed because Eqs. 8-11 as printed put the current poles on the region's boundary;
2. take the guarded interval (r-, r+) of the gain in Omega_U (exact, from the map's zeros);
3. set the gain to the midpoint (r- + r+) / 2.

Adopted reading (docs/tuning.md; the paper leaves the transient open): while the poles are outside
Omega_t but some value of the gain meets Omega_t (exact :func:`feasible_intervals`), the
gain goes to the midpoint of the nearest such interval - Eq. 12 applied in Omega_t itself.
It does not change the fixed point (there Omega_U = Omega_t), and it meets targets that the
iterative region alone approaches without entering (e.g. the pitch stage of the
Wang-Stengel variant).

Sweeps repeat until no gain moves by more than ``tolerance * |gain|`` in a sweep (relative:
the outer gains are ~1e-3; default 1e-8): with the poles in Omega_t that is the answer; with a
pole still outside, the iteration has settled where Omega_t is not met (further sweeps repeat
the same gains) and the stage fails, reporting the poles it settled at; so it does, sooner,
when the worst margin stops growing (STALL_SWEEPS sweeps without a relative gain of
STALL_IMPROVEMENT).

Acceleration. Near its fixed point the sweep map S (one pass of Eq. 12 over the stage's
gains) converges only linearly (measured contraction 0.4-0.6 per sweep for the paper's
pitch and outer stages: 25 and 39 sweeps to settle the ninth digit). Once a sweep is
*settled* - the poles inside Omega_t and every update the midpoint of a guarded interval in
Omega_t itself, so that S is the smooth map whose fixed point the paper defines - the next
point is Anderson's extrapolation (type II, memory ``ANDERSON_MEMORY``) of the settled
sweeps, in gains relative to their size:

    x_(k+1) = S(x_k) - dG gamma,   gamma = argmin || f_k - dF gamma ||,   f = S(x) - x

(dF, dG: differences of the last residuals and sweep results). An extrapolated point whose
poles leave Omega_t is not taken (the plain sweep result is, and the memory restarts). The
fixed point is unchanged: the iteration still stops only after a plain sweep that moves no
gain by more than the tolerance, so the final gains are midpoints of their guarded
intervals to that tolerance. With the contraction above, the gains then lie within about
2.5 tolerances of the fixed point. Where S is not that contraction, the extrapolation may
not settle: it can take the gains where plain sweeps move away again (it solves S(x) = x,
attracting or not), and extrapolated and plain sweeps then alternate with moves of 3-50 %
for all the sweeps allowed; or it keeps the moves at 1e-8 to 3e-7, just above the tolerance
(both measured at mesh nodes of the gain schedule, whose plain iteration settles in 25-32
sweeps). With ``restart_sweeps`` set (RESTART_SWEEPS), a run that has extrapolated and not
stopped after that many sweeps is made again from its start without extrapolation, the
plain iteration of Fig. 4, which takes its updates up to the first extrapolated point from
the abandoned run (the same inputs). An interval open on one side
has no midpoint: the gain stays put if the poles already meet the target, else it steps
away from the finite end by its current distance to it (and stays put if both ends are
infinite); the report records it. A region with a disk bounds the intervals (all of the
paper's do); without one the gains may grow until they leave the controller's bounds,
which ends the stage with InfeasibleRegionError.

Reuse. A schedule's continuation and bisection tune one stage from the same start gains in
several regions of its family (gm_tuner.scheduling.design_point). While a target is not met,
an update depends on it only through the iterative region (Omega_U relaxes each unmet part
to the poles, whatever its value) and through the 'reach' rule. So a run in another region
takes update k of an earlier run (:class:`Trajectories`) when it has the same gains there,
the update used the iterative region ('guarded'), Omega_U of the new target is the same
region, and, with the poles outside the new target, no gain on the line meets it: exactly
:func:`feasible_intervals` of the new target's half plane is empty (the target lies inside
it). update_gain would then compute the same line and return the same; the margins, the
stopping and the error are the new target's, as always. From the first update that does
not qualify, the run computes its own. Members that differ in alpha only, none of whose
half planes the failed run's lines reach, thus cost one half-plane map per update instead
of the whole update.
"""

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.gains import Gains
from numpy.typing import ArrayLike

from .intervals import gain_line, guarded_interval_with_limits
from .region import Region
from .stages import Stage, affine_in_gain

# Margins of the iterative region, relative to the size of the current poles (see above).
RELATIVE_MARGIN = 1e-3
DAMPING_MARGIN = 1e-3
# Below this pole magnitude (rad/s) the margins are taken absolute.
MARGIN_FLOOR = 1e-4
DEFAULT_TOLERANCE = 1e-8
# Settled sweeps that Anderson's extrapolation combines (see above).
ANDERSON_MEMORY = 3
# A run that has extrapolated and not stopped after this many sweeps is made again from its
# start without extrapolation (see above); None: never.
RESTART_SWEEPS: int | None = None
# Gains smaller than this count as this large in the convergence test.
GAIN_FLOOR = 1e-12
DEFAULT_MAX_SWEEPS = 200
# A stage whose worst margin (poles outside the target) has not grown by this relative amount
# in STALL_SWEEPS sweeps has stalled: it ends as not met.
STALL_SWEEPS = 30
STALL_IMPROVEMENT = 1e-4


class InfeasibleRegionError(ValueError):
    """The tuner found no gains of a stage that place its poles inside the target region.

    ``proven`` is True when no such gains exist (single-gain stages, exact test); for
    several gains the iteration only failed to find them.
    """

    def __init__(self, stage: str, region: Region, reason: str, proven: bool = False) -> None:
        self.stage = stage
        self.poles: np.ndarray | None = (
            None  # the stage's poles where the iteration ended (None: not run)
        )
        self.gains: Gains | None = None
        self.gain_names = ()
        self.proven = proven
        self.region = region
        verdict = 'is infeasible' if proven else 'was not met'
        super().__init__(f'stage {stage}: region {region.describe()} {verdict}: {reason}')


def json_interval(interval: Sequence[float]) -> list[float | None]:
    """[lo, hi] for JSON: an infinite (or undefined) end is None, its sign given by position."""
    return [float(v) if math.isfinite(v) else None for v in interval]


def pole_pairs(poles: ArrayLike) -> list[list[float]]:
    """[[re, im], ...] (rad/s) for JSON."""
    return [[float(p.real), float(p.imag)] for p in np.asarray(poles, dtype=complex)]


@dataclasses.dataclass(frozen=True)
class Step:
    """One gain update of one sweep.

    Attributes: sweep (1-based), gain name, value before and after, the guarded interval
    (r-, r+), the region parts limiting each end (None = infinite end), the region used,
    and the rule: ``'guarded'`` (the interval is around ``before``, in the iterative or
    target region) or ``'reach'`` (``before`` was outside the target and the interval is
    the nearest target interval along the gain, which ``after`` lies in).
    """

    sweep: int
    gain: str
    before: float
    after: float
    interval: tuple
    limits: tuple
    region: Region
    rule: str = 'guarded'

    def as_dict(self) -> dict[str, Any]:
        return {
            'sweep': self.sweep,
            'gain': self.gain,
            'before': self.before,
            'after': self.after,
            'interval': json_interval(self.interval),
            'limited_by': list(self.limits),
            'region': self.region.as_dict(),
            'rule': self.rule,
        }


@dataclasses.dataclass(frozen=True)
class StageResult:
    """Everything the tuner decided for one stage (docs/tuning.md, the iteration)."""

    stage: str
    model: str
    region: Region | None  # None: gains held fixed, not tuned
    gains: dict  # the stage's tuned gains, name -> value
    steps: tuple  # of Step
    poles: np.ndarray  # final closed-loop poles of the stage model, rad/s
    inside: bool | None  # all final poles inside the target region (None: gains held)
    converged: bool  # gains stopped changing
    sweeps: int
    final_intervals: Mapping  # name -> guarded interval in the target region at the end
    accelerated: int = 0  # sweeps that started from an extrapolated point
    stopped: str = ''  # why the iteration ended

    def as_dict(self) -> dict[str, Any]:
        return {
            'stage': self.stage,
            'model': self.model,
            'region': None if self.region is None else self.region.as_dict(),
            'gains': dict(self.gains),
            'sweeps': self.sweeps,
            'accelerated_sweeps': self.accelerated,
            'converged': self.converged,
            'stopped': self.stopped,
            'inside_region': self.inside,
            'final_intervals': {k: json_interval(v) for k, v in self.final_intervals.items()},
            'poles': pole_pairs(self.poles),
            'steps': [step.as_dict() for step in self.steps],
        }


def _margin(size):
    return RELATIVE_MARGIN * max(size, MARGIN_FLOOR / RELATIVE_MARGIN)


def iterative_region(target: Region, poles: np.ndarray) -> Region:
    """Omega_U of Eqs. 8-11 (with margins) for the current poles and the target region.

    Each part is the target's where the poles already satisfy it, else relaxed to just
    beyond the worst pole (the margin keeps the poles strictly inside).
    """
    poles = np.asarray(poles, dtype=complex)
    radius = float(np.abs(poles).max(initial=0.0))
    worst_real = float(poles.real.max())
    margin = _margin(radius)
    omega = None
    if target.omega is not None:
        omega = target.omega if radius < target.omega else radius + margin
    # Further parts (Region.extra) relax themselves by the same rule (RegionPart.relaxed).
    extra = tuple(
        part for part in (p.relaxed(poles, margin) for p in target.extra) if part is not None
    )
    if worst_real >= 0.0:
        # Fig. 3: an unstable pole; no damping cone, the half plane opened to include it.
        alpha = worst_real + margin if target.alpha is not None or target.xi is not None else None
        return Region(alpha=alpha, omega=omega, extra=extra)
    alpha = None
    if target.alpha is not None:
        alpha = target.alpha if worst_real < target.alpha else worst_real + margin
    xi = None
    if target.xi is not None:
        damping = float((-poles.real / np.abs(poles)).min())
        xi = target.xi if damping > target.xi else damping - DAMPING_MARGIN
        if xi <= 0.0:
            # The cone would have to open to the imaginary axis: guard the half plane only.
            alpha = worst_real + margin if alpha is None else alpha
            xi = None
    return Region(alpha=alpha, xi=xi, omega=omega, extra=extra)


def midpoint(interval: tuple[float, float], current: float) -> float:
    """The update rule: midpoint of (r-, r+), or a step away from a finite end (see top)."""
    lo, hi = interval
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    if math.isfinite(lo):
        return current + (current - lo)
    if math.isfinite(hi):
        return current - (hi - current)
    return current


def _nearest(intervals, r0):
    """The interval of ``intervals`` closest to r0 (distance 0 if it contains r0)."""
    return min(intervals, key=lambda iv: max(iv[0] - r0, r0 - iv[1], 0.0))


def _inside_point(interval, r0):
    """The update inside a target interval that r0 lies outside of: its midpoint, or, for
    an open-ended one, r0 mirrored across the finite end."""
    lo, hi = interval
    if math.isfinite(lo) and math.isfinite(hi):
        return 0.5 * (lo + hi)
    if math.isfinite(lo):
        return lo + max(lo - r0, abs(lo), GAIN_FLOOR)
    if math.isfinite(hi):
        return hi - max(r0 - hi, abs(hi), GAIN_FLOOR)
    return r0


def update_gain(
    A0: npt.NDArray[np.float64], A1: npt.NDArray[np.float64], r0: float, target: Region
) -> tuple[float, tuple[float, float], tuple[str | None, ...], Region, str]:
    """One gain update of the iteration: (new gain, interval, limits, region used, rule).

    - Poles inside the target: midpoint of the guarded interval in the target (stay put if
      it is open-ended: the target is met and no midpoint exists).
    - Poles outside, but some gain on this line meets the target (exact
      :func:`feasible_intervals`): the midpoint of the nearest such interval, which is the
      guarded interval in the target around its own midpoint (the adopted reading: Eq. 12
      applied in Omega_t as soon as Omega_t is reachable along the gain).
    - Otherwise: the guarded interval in the iterative region of Eqs. 8-11, its midpoint.
    """
    return _update(A0, A1, r0, target, np.linalg.eigvals(A0 + r0 * A1))


def _update(A0, A1, r0, target, poles):
    """:func:`update_gain` with the poles of A0 + r0 A1 given."""
    # Both questions along one line: the target's zeros and the iterative region's, whose
    # parts are mostly the target's, solved together.
    line = gain_line(A0, A1)
    local = iterative_region(target, poles)
    if not target.contains(poles):
        line.prepare([target], [local])
        reachable = line.feasible_intervals(target)
        if reachable:
            new = _inside_point(_nearest(reachable, r0), r0)
            interval, limits = line.guarded_interval_with_limits(new, target)
            return new, interval, limits, target, 'reach'
    interval, limits = line.guarded_interval_with_limits(r0, local)
    bounded = all(math.isfinite(end) for end in interval)
    new = r0 if not bounded and local == target else midpoint(interval, r0)
    return new, interval, limits, local, 'guarded'


def _target_intervals(stage, gains, region):
    intervals = {}
    for name in stage.gain_names:
        A0, A1 = affine_in_gain(stage, gains, name)
        try:
            intervals[name] = guarded_interval_with_limits(A0, A1, gains[name], region)[0]
        except ValueError:
            intervals[name] = (math.nan, math.nan)
    return intervals


class FinalIntervals(Mapping):
    """The guarded interval of each of a stage's gains in the target region at the final
    gains (name -> (r-, r+); NaN ends where the poles are outside), computed when first
    read: a report reads them, a schedule's syntheses do not (one zero search per gain)."""

    def __init__(self, stage: Stage, gains: Gains, region: Region) -> None:
        self._inputs: tuple | None = (stage, gains, region)
        self._intervals: dict = {}

    def _computed(self) -> dict:
        if self._inputs is not None:
            self._intervals, self._inputs = _target_intervals(*self._inputs), None
        return self._intervals

    def __getitem__(self, name: str) -> tuple:
        return self._computed()[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._computed())

    def __len__(self) -> int:
        return len(self._computed())

    def __repr__(self) -> str:
        return repr(self._computed())


def _replaced(stage, region, gains, name, value):
    """gains with ``name`` set to ``value``; InfeasibleRegionError past the controller's bounds."""
    try:
        return gains.replace(**{name: value})
    except ValueError as exc:
        hint = '' if region.omega is not None else '; add a disk (omega) to bound them'
        raise InfeasibleRegionError(
            stage.name, region, f'the iteration left the admissible gains ({exc}){hint}'
        ) from None


def _relative(stage, gains, scale):
    return np.array([gains[name] for name in stage.gain_names]) / scale


def _anderson(history):
    """Anderson's extrapolation (type II) from [(x_i, S(x_i)), ...], oldest first."""
    points = np.array([x for x, _ in history])
    images = np.array([image for _, image in history])
    residuals = images - points
    delta_f = np.diff(residuals, axis=0).T
    delta_g = np.diff(images, axis=0).T
    gamma = np.linalg.lstsq(delta_f, residuals[-1], rcond=None)[0]
    return images[-1] - delta_g @ gamma


@dataclasses.dataclass(frozen=True)
class _Update:
    """One gain update as made: its inputs (all gains before it, the target, the line
    A0 + r A1 of the gain, the poles there), what it returned, and whether its region was the
    target."""

    gains: Gains
    target: Region
    A0: np.ndarray
    A1: np.ndarray
    poles: np.ndarray
    answer: tuple  # update_gain's (new, interval, limits, region used, rule)
    at_target: bool


class Trajectories:
    """The gain updates of the runs of :func:`tune_stage` made so far for one stage from one
    set of start gains, whatever their target regions; a later run in another region takes an
    update from them where it provably returns the same (the module docstring, Reuse).

    A cascade keeps one per stage and start gains (gm_tuner.cascade.run_cascade's memo).
    """

    def __init__(self) -> None:
        self.runs: list[list[_Update]] = []
        self.reuses = 0  # updates taken from an earlier run
        self._poles: dict[Gains, np.ndarray] = {}

    def poles(self, stage: Stage, gains: Gains) -> np.ndarray:
        """stage.poles(gains), computed once per gains."""
        if gains not in self._poles:
            self._poles[gains] = stage.poles(gains)
        return self._poles[gains]

    def reused(self, index: int, gains: Gains, target: Region) -> _Update | None:
        """The update number ``index`` (0-based, in sweep order) of an earlier run made from
        these ``gains``, if update_gain would return the same in ``target``; else None."""
        earlier = [run[index] for run in self.runs[:-1] if index < len(run)]
        made = [update for update in earlier if update.gains == gains]
        if not made:
            return None
        # The same inputs (to the bit: repr tells -0.0 from 0.0), the same answer.
        same = next((update for update in made if repr(update.target) == repr(target)), None)
        if same is not None:
            return same
        update = made[0]
        local, rule = update.answer[3:]
        # The iterative region must be the same (to the bit: repr tells -0.0 from 0.0) ...
        if rule != 'guarded' or repr(iterative_region(target, update.poles)) != repr(local):
            return None
        if (local == target) != update.at_target:
            return None
        if target.contains(update.poles):
            return update  # no 'reach' rule from inside the target
        # Outside it, no gain on the line may meet the target (no 'reach'): it does not when
        # none meets the target's half plane, which holds it.
        if target.alpha is None:
            return None
        half_plane = Region(alpha=target.alpha)
        return None if gain_line(update.A0, update.A1).feasible_intervals(half_plane) else update


def tune_stage(
    stage: Stage,
    region: Region,
    gains: Gains,
    tolerance: float = DEFAULT_TOLERANCE,
    max_sweeps: int = DEFAULT_MAX_SWEEPS,
    progress: Callable[[Stage, int, Gains], object] | None = None,
    accelerate: bool = True,
    trajectories: Trajectories | None = None,
    stall_sweeps: int = STALL_SWEEPS,
    restart_sweeps: int | None = RESTART_SWEEPS,
) -> tuple[Gains, 'StageResult']:
    """Run the Fig. 4 iteration for one stage from ``gains`` (a Gains); return (gains, result).

    Parameters
    ----------
    stage : gm_tuner.stages.Stage
    region : Region
        The target region Omega_t.
    gains : hsv_controller.gains.Gains
        Start values (the stage's own gains and the upstream ones).
    tolerance : float
        Stop after a sweep that moves no gain by more than ``tolerance * |gain|``.
    max_sweeps : int
    progress : callable (stage, sweep, gains), optional
        Called after every sweep.
    accelerate : bool
        Anderson's extrapolation of the settled sweeps (see the module docstring); False
        runs the plain iteration of Fig. 4, which reaches the same fixed point more slowly.
    trajectories : Trajectories, optional
        The earlier runs of this stage from these ``gains`` (this run is added): updates
        are taken from them where they provably come out the same (module docstring, Reuse).
        The result is the same with or without.
    stall_sweeps : int
        Sweeps without a better worst margin that end a run outside its target.
    restart_sweeps : int or None
        A run that has extrapolated and not stopped after this many sweeps is made again
        from ``gains`` without extrapolation (module docstring); None: never.

    Raises
    ------
    InfeasibleRegionError
        Naming the stage and region, when the iteration ends with poles outside the region,
        or when a single-gain stage has no feasible gain at all (exact test with
        :func:`feasible_intervals`).
    """
    start = gains
    if len(stage.gain_names) == 1:
        name = stage.gain_names[0]
        A0, A1 = affine_in_gain(stage, gains, name)
        # The line of every update of the run (its own gain does not move it): solved once.
        if not gain_line(A0, A1).feasible_intervals(region):
            raise InfeasibleRegionError(
                stage.name, region, f'no value of {name} places the poles inside', proven=True
            )
    steps = []
    converged = False
    stopped = f'no convergence in {max_sweeps} sweeps'
    accelerated = 0
    settled: list[
        tuple[np.ndarray, np.ndarray]
    ] = []  # (x, S(x)) of consecutive settled sweeps, relative gains
    scale = None
    sweep = 0
    best_margin, best_sweep = -math.inf, 0
    trajectories = Trajectories() if trajectories is None else trajectories
    made: list[_Update] = []  # this run's updates
    trajectories.runs.append(made)
    reusing = len(trajectories.runs) > 1
    for sweep in range(1, max_sweeps + 1):
        before = gains
        sweep_steps = []
        largest_move = 0.0
        for name in stage.gain_names:
            r0 = gains[name]
            update = trajectories.reused(len(made), gains, region) if reusing else None
            reusing = update is not None  # where the runs part, stop looking
            trajectories.reuses += reusing
            if update is None:
                A0, A1 = affine_in_gain(stage, gains, name)
                poles = np.linalg.eigvals(A0 + r0 * A1)
                answer = _update(A0, A1, r0, region, poles)
                update = _Update(gains, region, A0, A1, poles, answer, answer[3] == region)
            made.append(update)
            new, interval, limits, local, rule = update.answer
            sweep_steps.append(Step(sweep, name, r0, new, interval, limits, local, rule))
            largest_move = max(largest_move, abs(new - r0) / max(abs(new), GAIN_FLOOR))
            gains = _replaced(stage, region, gains, name, new)
        steps += sweep_steps
        if progress is not None:
            progress(stage, sweep, gains)
        margin = float(region.margin(trajectories.poles(stage, gains)))
        inside = margin > 0.0
        if inside or margin > best_margin + STALL_IMPROVEMENT * abs(best_margin):
            best_margin, best_sweep = max(margin, best_margin), sweep
        elif sweep - best_sweep >= stall_sweeps:
            stopped = (
                f'stalled outside the target (worst margin not improved in {stall_sweeps} sweeps)'
            )
            break
        if largest_move <= tolerance:
            converged = bool(inside)
            stopped = (
                f'largest relative change of a gain {largest_move:.2g} <= tolerance {tolerance:g}'
            )
            if not inside:
                # Settled outside the target: further sweeps repeat the same gains.
                stopped = f'settled outside the target ({stopped})'
            break
        if accelerated and restart_sweeps is not None and sweep >= restart_sweeps:
            gains, result = tune_stage(
                stage,
                region,
                start,
                tolerance,
                max_sweeps,
                progress,
                False,
                trajectories,
                stall_sweeps,
            )
            note = f'without extrapolation: {sweep} sweeps with it did not settle'
            return gains, dataclasses.replace(result, stopped=f'{result.stopped} ({note})')
        in_target = all(step.rule == 'guarded' and step.region == region for step in sweep_steps)
        if not (accelerate and inside and in_target):
            settled = []
            continue
        if scale is None:
            scale = np.array([max(abs(gains[n]), GAIN_FLOOR) for n in stage.gain_names])
        settled = [*settled, (_relative(stage, before, scale), _relative(stage, gains, scale))]
        settled = settled[-(ANDERSON_MEMORY + 1) :]
        if len(settled) < 2:
            continue
        candidate = _anderson(settled) * scale
        try:
            extrapolated = gains.replace(**dict(zip(stage.gain_names, candidate, strict=True)))
        except ValueError:  # outside the controller's bounds on a gain
            extrapolated = None
        if extrapolated is not None and region.contains(stage.poles(extrapolated)):
            gains = extrapolated
            accelerated += 1
        else:
            settled = []
    poles = trajectories.poles(stage, gains)
    inside = bool(region.contains(poles))
    if not inside:
        error = InfeasibleRegionError(
            stage.name,
            region,
            f'after {sweep} sweeps the poles are still outside '
            f'(worst margin {region.margin(poles):.3g} rad/s; {stopped}); it may be infeasible '
            'for these gains',
        )
        error.poles, error.gains = poles, gains  # where the iteration ended
        error.gain_names = tuple(stage.gain_names)
        raise error
    return gains, StageResult(
        stage=stage.name,
        model=stage.model,
        region=region,
        gains={name: gains[name] for name in stage.gain_names},
        steps=tuple(steps),
        poles=poles,
        inside=inside,
        converged=converged,
        sweeps=sweep,
        final_intervals=FinalIntervals(stage, gains, region),
        accelerated=accelerated,
        stopped=stopped,
    )
