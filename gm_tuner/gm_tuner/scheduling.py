"""Gain scheduling with guardian maps (docs/scheduling.md; after Saussie et al., JGCD 2011).

1. **Breakpoints by guarded domains.** From the nominal design point (V0, h0), along the line
   h = h0 the guarded domain of the current design is followed (:func:`line_domain`) to
   where it ends; a new design (the preset's cascade, :func:`gm_tuner.cascade.run_cascade`)
   is made at that flight condition, and so on, in both directions, until the line's trimmed
   run is covered (or the cascade cannot meet its regions there). Likewise along V = V0 for the
   altitude breakpoints.
2. **Designs on the tensor grid** of those breakpoints and the envelope's edges. A node
   without trim, or where the cascade cannot meet the regions, takes the gains of the nearest
   designed node (so that the table is complete), and is reported.
3. **Check** the bilinearly interpolated gains (:class:`hsv_controller.schedule.Schedule`) on
   a check grid finer than the design grid: every trimmed check point's poles, stage by
   stage, against the stage's region (eigenvalues).
4. **Refine**: each cell with a failing check point and four designed corners is bisected
   (in V and in h) and the new nodes designed; repeat for ``rounds`` rounds.

Syntheses (cascade runs) are counted, successes and failures, against the grid points.
"""

import dataclasses
import functools
import math
import signal
import time
from collections.abc import Callable, Collection, Iterable, Mapping, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
from hsv_controller.gains import Gains
from hsv_controller.schedule import Schedule
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import TrimError, trim
from hsv_sim.trim_map import TrimMap, classify

from hsv_controller import loops
from hsv_sim import paper_values

from .cascade import run_cascade
from .defaults import (
    DEFAULT_MESH_DESIGN,
    DEFAULT_MESH_NODES,
    DEFAULT_MESH_ROUNDS,
    DEFAULT_ROUNDS,
)
from .guarded_domain import (
    condition_loops,
    guarded_segment,
    linear_abscissa,
    linear_model_at,
    loops_of,
    trimmed_runs,
)
from .iteration import STALL_SWEEPS, InfeasibleRegionError
from .mesh_refinement import Mesh, empty_mesh, refine_mesh
from .presets import Preset, stage_label
from .region import Region
from .region_family import BeyondFloorError, between, family_for, halfway, loosest
from .robust.engine import map_ordered

# Barycentric weights of the sample points of a triangle (a plain cell: of both triangles of
# its rising diagonal): its centroid and the centroids of the three corner triangles of its
# midpoint subdivision. Points of the mesh, not of a check grid.
SAMPLE_WEIGHTS = np.array(
    [[1 / 3, 1 / 3, 1 / 3], [2 / 3, 1 / 6, 1 / 6], [1 / 6, 2 / 3, 1 / 6], [1 / 6, 1 / 6, 2 / 3]]
)
# The designs of a new mesh node by one cascade run (refine_locally): the regions it is
# seeded with, per stage, from its edge's ends' regions.
SEEDED_DESIGNS = {'ends': loosest, 'between': halfway}
SAMPLE_CHUNK = 24  # sample points per task of the mapper
FILL_STEPS = 3  # envelope grid steps between breakpoints where no walk placed any
MAX_ADAPTATIONS = 4  # continuation steps on the region families at one condition
BISECTION_STEPS = 2  # halvings between the member met and the tightest not met
# Sweeps without a better worst margin that end a bisection's run outside its target (the
# iteration's STALL_SWEEPS elsewhere): no design of the shipped grid changes with it
# (benchmarks/bench_synthesis.py --baseline).
BISECTION_STALL_SWEEPS = 10
# The nominal flight condition (V0 m/s, h0 m) whose design is design_point's second start.
NOMINAL = (paper_values.FLIGHT_CONDITION['speed'], paper_values.FLIGHT_CONDITION['altitude'])
OPEN_LOOP, NOMINAL_START = 'open loop', 'nominal design'  # Design.start


@dataclasses.dataclass(frozen=True)
class Design:
    """One synthesis: gains at (V, h), or None and the reason it failed.

    ``regions``: the region each tuned stage was designed in (None for a stage held fixed),
    in the preset's stage order: the preset's own, or where it could not be met the member
    of the stage's family that was (:mod:`gm_tuner.region_family`); ``adapted`` names those.
    """

    speed: float
    altitude: float
    gains: Gains | None
    reason: str = ''
    seconds: float = 0.0
    regions: tuple = ()
    adapted: tuple = ()
    unmet: tuple = ()  # per stage: the tightest member found not met (None: not adapted)
    start: str = OPEN_LOOP  # where the stages' own gains started (design_point)

    def as_dict(self) -> dict[str, Any]:
        return {
            'V': self.speed,
            'h': self.altitude,
            'gains': None if self.gains is None else self.gains.as_dict(),
            'reason': self.reason,
            'seconds': self.seconds,
            'regions': [None if r is None else r.as_dict() for r in self.regions],
            'adapted_stages': list(self.adapted),
            'unmet_regions': [None if r is None else r.as_dict() for r in self.unmet],
            'start': self.start,
        }


class ScheduleDesignError(ValueError):
    """No schedule can be designed (no design at the start or on any node)."""


def without_alternatives(preset: Preset) -> Preset:
    """``preset`` without its report-only alternative regions (a schedule does not use them)."""
    stages = tuple(dataclasses.replace(spec, alternatives={}) for spec in preset.stages)
    return dataclasses.replace(preset, stages=stages)


def with_stage_regions(preset: Preset, regions: Sequence[Region | None]) -> Preset:
    """``preset`` with the region of stage i replaced by regions[i] (a Region or None: kept)."""
    stages = tuple(
        spec if region in (None, spec.region) else dataclasses.replace(spec, region=region)
        for spec, region in zip(preset.stages, regions, strict=True)
    )
    return dataclasses.replace(preset, stages=stages)


def _failed_index(preset, regions, error):
    for index, spec in enumerate(preset.stages):
        region = regions[index] or spec.region
        if spec.stage == error.stage and tuple(spec.gain_names) == tuple(error.gain_names):
            if region == error.region:
                return index
    return None


def design_point(
    preset: Preset,
    speed: float,
    altitude: float,
    model: Model | None = None,
    second_start: bool = True,
) -> Design:
    """:class:`Design` of ``preset``'s cascade at (V m/s, h m): a pure function of its inputs.

    Where a stage's region cannot be met, the stage's family (region_family.family_for) is
    followed from the poles the tuner settled at to a member it meets (at most MAX_ADAPTATIONS
    such steps, never beyond the family's floor), then bisected BISECTION_STEPS times toward
    the tightest member not met: the design is made in the tightest member met.

    The stages start from the open loop (their own gains zero). Where that ends with a pole
    beyond a family's floor, the same continuation is made a second time with every stage
    starting from the gains of the preset's design at the nominal flight condition NOMINAL
    (:func:`nominal_gains`, a constant of the preset and the model). Started at zero, a stage
    can settle in gains that meet its own region but leave a later stage no room (at
    V 2500 m/s, h 31.4 km the outer PD gains settle negative, and no integral gains then
    bring a pole at Re s = +0.0062 rad/s inside the floor). ``Design.start`` says which start
    a design comes from; ``second_start=False`` makes the open loop's only (for comparison).
    """
    model = model or Model()
    key, started = (float(speed), float(altitude)), time.perf_counter()
    linear_model, untrimmed = _trimmed(key, model)
    if untrimmed is not None:
        return untrimmed
    return _designed(preset, key, linear_model, model, started, second_start)


def _designed(
    preset: Preset,
    key: tuple[float, float],
    linear_model: Any,
    model: Model,
    started: float,
    second_start: bool = True,
) -> Design:
    """:func:`design_point` at ``key`` (V, h) on its trim's ``linear_model``."""
    memo: dict = {}  # the stages tuned so far here, for the runs that differ in one region
    design, beyond_floor = _continued(preset, linear_model, key, started, memo)
    if not (beyond_floor and second_start) or key == NOMINAL:
        return design
    nominal = nominal_gains(preset, model)
    if nominal is None:
        return design
    second, _ = _continued(preset, linear_model, key, started, memo, nominal)
    if second.gains is not None:
        return dataclasses.replace(second, start=NOMINAL_START)
    return dataclasses.replace(
        second,
        reason=f'from the {OPEN_LOOP}: {design.reason}; from the {NOMINAL_START}: {second.reason}',
    )


def nominal_gains(preset: Preset, model: Model | None = None) -> Gains | None:
    """The gains of ``preset``'s design at the nominal condition NOMINAL (None: no design)."""
    return design_point(preset, *NOMINAL, model).gains


def _continued(
    preset: Preset,
    linear_model: Any,
    key: tuple[float, float],
    started: float,
    memo: dict,
    initial: Gains | None = None,
) -> tuple[Design, bool]:
    """design_point's continuation with the stages' own gains starting from ``initial``
    (None: zero): (Design, True if it ended with a pole beyond a family's floor)."""
    regions: list = [None] * len(preset.stages)
    failed: dict = {}  # stage index -> the tightest region of its family found not met
    for _ in range(MAX_ADAPTATIONS + 1):
        try:
            result = run_cascade(
                with_stage_regions(preset, regions), linear_model, memo=memo, initial=initial
            )
        except InfeasibleRegionError as exc:
            index = _failed_index(preset, regions, exc)
            spec = None if index is None else preset.stages[index]
            family = None if spec is None else family_for(spec.stage, spec.region)
            if family is None or exc.poles is None:
                return Design(*key, None, reason=str(exc), seconds=_since(started)), False
            failed[index] = exc.region
            try:
                regions[index] = family.member(exc.poles)
            except BeyondFloorError as floor:
                design = Design(*key, None, reason=f'{exc}; {floor}', seconds=_since(started))
                return design, True
            continue
        result = _tighten(preset, linear_model, regions, failed, result, memo, initial)
        achieved = tuple(spec.region for spec in with_stage_regions(preset, regions).stages)
        adapted = tuple(
            stage_label(spec, preset.stages)
            for spec, region in zip(preset.stages, regions, strict=True)
            if region is not None
        )
        unmet = tuple(failed.get(index) for index in range(len(preset.stages)))
        return Design(*key, result.gains, '', _since(started), achieved, adapted, unmet), False
    reason = f'no member of the region families met in {MAX_ADAPTATIONS} steps'
    return Design(*key, None, reason=reason, seconds=_since(started)), False


def design_in_regions(
    preset: Preset,
    speed: float,
    altitude: float,
    regions: Sequence[Region | None],
    model: Model | None = None,
    initial: Gains | None = None,
) -> Design:
    """:class:`Design` at (V m/s, h m) by one cascade run in ``regions`` (per stage; None:
    the preset's), e.g. the loosest of the nodes a new mesh node lies between, the stages'
    own gains starting from ``initial`` (None: zero; e.g. the table's gains there); where the
    cascade cannot meet them, :func:`design_point` (continuation and bisection). A pure
    function of its inputs."""
    model = model or Model()
    key, started = (float(speed), float(altitude)), time.perf_counter()
    linear_model, untrimmed = _trimmed(key, model)
    if untrimmed is not None:
        return untrimmed
    chosen = with_stage_regions(preset, regions)
    try:
        result = run_cascade(chosen, linear_model, initial=initial)
    except InfeasibleRegionError:
        return _designed(preset, key, linear_model, model, started)
    achieved = tuple(spec.region for spec in chosen.stages)
    adapted = tuple(
        stage_label(spec, preset.stages)
        for spec, region in zip(preset.stages, achieved, strict=True)
        if region != spec.region
    )
    unmet = (None,) * len(preset.stages)
    return Design(*key, result.gains, '', _since(started), achieved, adapted, unmet)


def _trimmed(key: tuple[float, float], model: Model) -> tuple[Any, 'Design | None']:
    """(the linear model at the trim of (V, h), None), or (None, the Design saying why not)."""
    try:
        return linearize(trim(*key, model)), None
    except TrimError as exc:
        return None, Design(*key, None, reason=str(exc))


def _tighten(preset, linear_model, regions, failed, result, memo=None, initial=None):
    """Bisect each adapted stage's region between the member met (``regions``, updated in
    place) and the tightest one not met, BISECTION_STEPS times; the cascade of the last
    member met. From the adapted stage on, a run that stalls outside its target ends after
    BISECTION_STALL_SWEEPS sweeps: here only met or not met counts, not the poles it ends at."""
    for index, tight in failed.items():
        stalls = [STALL_SWEEPS] * index + [BISECTION_STALL_SWEEPS] * (len(regions) - index)
        for _ in range(BISECTION_STEPS):
            probe = between(tight, regions[index])
            trial = list(regions)
            trial[index] = probe
            try:
                result = run_cascade(
                    with_stage_regions(preset, trial),
                    linear_model,
                    memo=memo,
                    initial=initial,
                    stall_sweeps=stalls,
                )
            except InfeasibleRegionError:
                tight = probe
            else:
                regions[index] = probe
        failed[index] = tight
    return result


def _since(started):
    return time.perf_counter() - started


class Designer:
    """Designs flight conditions with :func:`design_point`, each condition once.

    ``map_designs(keys)`` designs the missing ones of many conditions at once (independent
    syntheses: in item order through ``mapper(function, items)``, default the serial map).
    """

    def __init__(
        self,
        preset: Preset,
        model: Model | None = None,
        progress: Callable[[str], object] | None = None,
        mapper: Callable[..., list[Any]] | None = None,
    ) -> None:
        self.preset = preset
        self.model = model or Model()
        self.progress = progress
        self.mapper = mapper or map_ordered
        self.designs: dict[tuple[float, float], Design] = {}

    def _store(self, design: Design) -> None:
        self.designs[(design.speed, design.altitude)] = design
        if self.progress:
            outcome = 'designed' if design.gains is not None else f'failed: {design.reason}'
            if design.adapted:
                outcome += f' (regions adapted: {", ".join(design.adapted)})'
            self.progress(
                f'synthesis {len(self.designs)} at V {design.speed:g} m/s, '
                f'h {design.altitude:g} m: {outcome}'
            )

    def __call__(self, speed: float, altitude: float) -> Design:
        key = (float(speed), float(altitude))
        if key not in self.designs:
            self._store(design_point(self.preset, *key, self.model))
        return self.designs[key]

    def map_designs(
        self,
        keys: Iterable[tuple[float, float]],
        regions: Mapping[tuple[float, float], Sequence[Region | None]] | None = None,
        starts: Mapping[tuple[float, float], Gains] | None = None,
    ) -> None:
        """Design every condition of ``keys`` not designed yet (one map over them); on a stop
        (:class:`gm_tuner.robust.engine.Interrupted`) the finished ones are kept. With
        ``regions`` (condition -> regions per stage), by :func:`design_in_regions` in them,
        from ``starts`` (condition -> the gains its stages start from; default zero).

        ``mapper(function, items, on_result=callback)``: map_ordered's signature."""
        missing = sorted({(float(v), float(h)) for v, h in keys} - set(self.designs))
        if missing:
            if regions is None:
                task = functools.partial(_design_item, self.preset, self.model)
                items: list[Any] = missing
            else:
                task = functools.partial(_design_item_in, self.preset, self.model)
                items = [
                    (key, tuple(regions[key]), None if starts is None else starts[key])
                    for key in missing
                ]
            # Each design is kept (and reported) as it arrives, then all of them in item
            # order, so that a Dask run lists them as a serial one does.
            designs = self.mapper(task, items, on_result=lambda _, design: self._store(design))
            for design in designs:
                del self.designs[(design.speed, design.altitude)]
                self.designs[(design.speed, design.altitude)] = design

    @property
    def syntheses(self) -> int:
        return len(self.designs)

    @property
    def failures(self) -> int:
        return sum(1 for design in self.designs.values() if design.gains is None)


def _design_item(preset, model, key):
    return design_point(preset, key[0], key[1], model)


def _design_item_in(preset, model, item):
    (speed, altitude), regions, initial = item
    return design_in_regions(preset, speed, altitude, regions, model, initial)


class ScheduleInterrupted(KeyboardInterrupt):
    """A schedule stopped by a signal: ``designs`` that finished, ``signum`` the signal."""

    def __init__(self, designs: Collection[Design], signum: int) -> None:
        super().__init__(f'stopped after {len(designs)} syntheses')
        self.designs, self.signum = tuple(designs), signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


@dataclasses.dataclass(frozen=True)
class Walk:
    """Design points placed along one line where each guarded domain ends."""

    axis: str
    fixed: float
    points: tuple  # parameter values of the designs, sorted
    domains: tuple  # (point, guarded low, guarded high) of each design; None: not searched
    stopped: tuple  # reasons a direction stopped before the run's end, if any

    def as_dict(self) -> dict[str, Any]:
        return {
            'axis': self.axis,
            'fixed': self.fixed,
            'points': list(self.points),
            'guarded': [{'design': p, 'low': lo, 'high': hi} for p, lo, hi in self.domains],
            'stopped': list(self.stopped),
        }


def walk_line(
    axis: str,
    fixed: float,
    start: float,
    run: tuple[float, float],
    designer: Designer,
    min_step: float,
    elevator_limits: tuple[float, float] | None = None,
) -> Walk:
    """Follow guarded domains along a line from ``start`` to both ends of ``run``.

    The next design goes where the current design's guarded domain ends, but at least
    ``min_step`` further (the envelope grid step): a domain narrower than the grid step is
    bridged by the interpolation, which the check grid then verifies. A direction stops at a
    design whose regions had to be adapted (its region is fitted to its own poles).
    """
    _start_design(designer, axis, fixed, start)  # refuses a line without a start design
    chains = [
        _walk_direction(axis, fixed, start, run, direction, designer, min_step, elevator_limits)
        for direction in (+1, -1)
    ]
    return _joined_walk(axis, fixed, start, chains)


def _start_design(designer, axis, fixed, start):
    design = designer(*_condition(axis, fixed, start))
    if design.gains is None:
        raise ScheduleDesignError(f'no design at the start point: {design.reason}')
    return design


def _condition(axis, fixed, value):
    return (value, fixed) if axis == 'V' else (fixed, value)


def _walk_direction(axis, fixed, start, run, direction, designer, min_step, elevator_limits):
    """One direction of :func:`walk_line` (+1: up the line, -1: down): (domains, stopped,
    points) of the designs placed, each design depending on where the last domain ends."""
    points, domains, stopped = [], [], []
    value, design = start, designer(*_condition(axis, fixed, start))
    while True:
        achieved = with_stage_regions(designer.preset, design.regions)
        segment = guarded_segment(
            axis,
            fixed,
            value,
            run,
            design.gains,
            achieved,
            designer.model,
            elevator_limits,
            direction,
        )
        if segment is None:
            stopped.append(f'design at {value:g} is not inside its own guarded domain')
            break
        domains.append((value, segment.low, segment.high))
        end = segment.high if direction > 0 else segment.low
        assert end is not None  # the end walked towards is searched
        if (direction > 0 and end >= run[1]) or (direction < 0 and end <= run[0]):
            break
        if abs(end - value) < min_step:
            end = value + direction * min_step
            # mutants: equivalent Gt -> GtE (direction is +1 or -1, never 0)
            end = min(end, run[1]) if direction > 0 else max(end, run[0])
        design = designer(*_condition(axis, fixed, end))
        if design.gains is None:
            stopped.append(f'no design at {end:g}: {design.reason}')
            break
        value = end
        points.append(end)
        if value in run:
            break
        if design.adapted:
            # Its regions were fitted to its own poles: its guarded domain is a grid step
            # or less, and the fill rows (FILL_STEPS) carry the table on from here.
            stopped.append(f'design at {end:g} in adapted regions ({", ".join(design.adapted)})')
            break
    return tuple(domains), tuple(stopped), tuple(points)


def _joined_walk(axis, fixed, start, chains):
    """The :class:`Walk` of a line from its two directions' (domains, stopped, points)."""
    points = {start}.union(*(chain[2] for chain in chains))
    # Each direction searched only the end it walks towards: the start's two ends come from
    # its two directions; another design's far end is None (not searched).
    ends: dict[float, list] = {}
    for chain in chains:
        for point, low, high in chain[0]:
            known = ends.setdefault(point, [None, None])
            known[0] = low if low is not None else known[0]
            known[1] = high if high is not None else known[1]
    domains = [(point, low, high) for point, (low, high) in sorted(ends.items())]
    stopped = tuple(reason for chain in chains for reason in chain[1])
    return Walk(axis, float(fixed), tuple(sorted(points)), tuple(domains), stopped)


def _walk_task(preset, model, item):
    """One direction of a walk in a fresh :class:`Designer` seeded with the start design (a
    task of the mapper): (its (domains, stopped, points), the designs it made, in order)."""
    axis, fixed, start, run, direction, min_step, elevator_limits, start_design = item
    designer = Designer(preset, model)
    designer.designs[(start_design.speed, start_design.altitude)] = start_design
    try:
        chain = _walk_direction(
            axis, fixed, start, run, direction, designer, min_step, elevator_limits
        )
    except KeyboardInterrupt as stop:
        made = tuple(designer.designs.values())[1:]
        raise _WalkStopped(made, getattr(stop, 'signum', signal.SIGINT)) from None
    return chain, tuple(designer.designs.values())[1:]


class _WalkStopped(KeyboardInterrupt):
    """A direction of a walk stopped in this process, with the designs it had finished."""

    def __init__(self, designs: Sequence[Design], signum: int) -> None:
        super().__init__(f'walk stopped after {len(designs)} syntheses')
        self.designs, self.signum = designs, signum


def walk_lines(
    lines: Iterable[tuple[str, float, float, tuple[float, float], float]],
    designer: Designer,
    elevator_limits: tuple[float, float] | None = None,
) -> list[Walk]:
    """The :class:`Walk` of every line (axis, fixed, start, run, min_step), all from the same
    start design: the four directions are independent chains (each its own designs, where the
    last domain ends), mapped at once with ``designer.mapper``; the designs are stored in
    line and direction order, as :func:`walk_line` of each line in turn stores them."""
    lines = list(lines)
    axis, fixed, start = lines[0][:3]
    start_design = _start_design(designer, axis, fixed, start)
    items = [
        (axis, fixed, start, run, direction, min_step, elevator_limits, start_design)
        for axis, fixed, start, run, min_step in lines
        for direction in (+1, -1)
    ]
    task = functools.partial(_walk_task, designer.preset, designer.model)

    def arrived(_, result):
        for design in result[1]:
            designer._store(design)

    try:
        results = designer.mapper(task, items, on_result=arrived)
    except KeyboardInterrupt as stop:
        # In this process the direction running when the stop came hands back its finished
        # designs (the engine's Interrupted keeps it as its context); on workers it is lost.
        running = stop.__context__ if not isinstance(stop, _WalkStopped) else stop
        for design in getattr(running, 'designs', ()):
            designer._store(design)
        raise
    # Reported as each direction arrives; kept in item order, as a serial run stores them.
    for _, designs in results:
        for design in designs:
            key = (design.speed, design.altitude)
            del designer.designs[key]
            designer.designs[key] = design
    walks = []
    for k, (axis, fixed, start, _, _) in enumerate(lines):
        chains = [chain for chain, _ in results[2 * k : 2 * k + 2]]
        walks.append(_joined_walk(axis, fixed, start, chains))
    return walks


def _run_containing(axis, fixed, value, grid, model, elevator_limits):
    """The trimmed run through ``value`` on the line (grid: the other axis's envelope values)."""
    limits = elevator_limits
    trimmed = [
        classify(*((v, fixed) if axis == 'V' else (fixed, v)), limits, model)[0] is not None
        for v in grid
    ]
    for low, high in trimmed_runs(axis, fixed, grid, trimmed, model, limits):
        if low <= value <= high:
            return (low, high)
    unit = 'm/s' if axis == 'V' else 'm'
    raise ScheduleDesignError(
        f'the design point {axis} = {value:g} {unit} is not in a trimmed run of the grid '
        f'({grid[0]:g}..{grid[-1]:g} {unit}): the walks start there'
    )


def fill_missing(tables_ok: npt.NDArray[np.bool_]) -> dict[tuple[int, int], tuple[int, int]]:
    """Index of the nearest designed node for every node (index distance, ties: first)."""
    done = np.argwhere(tables_ok)
    nearest = {}
    for i, j in np.ndindex(tables_ok.shape):
        distances = np.hypot(done[:, 0] - i, done[:, 1] - j)
        nearest[(i, j)] = tuple(done[int(np.argmin(distances))])
    return nearest


def build_schedule(
    speeds: Sequence[float], altitudes: Sequence[float], designer: Designer
) -> tuple[Schedule, list[dict[str, Any]], list[list[Any]]]:
    """Schedule on speeds x altitudes from the designer (designing every node once).

    Returns (schedule, filled, regions): filled lists the nodes that took a neighbour's gains,
    regions[i][j] the regions (per stage) that node's gains were designed in.
    """
    designer.map_designs([(v, h) for v in speeds for h in altitudes])
    ok = np.zeros((len(speeds), len(altitudes)), dtype=bool)
    node = {}
    for i, speed in enumerate(speeds):
        for j, altitude in enumerate(altitudes):
            design = designer(speed, altitude)
            node[(i, j)] = design
            ok[i, j] = design.gains is not None
    if not ok.any():
        raise ScheduleDesignError('no node of the design grid could be designed')
    nearest = fill_missing(ok)
    law = next(design.gains.law for design in node.values() if design.gains is not None)
    tables = {name: np.empty(ok.shape) for name in law.gain_names}
    filled = []
    regions = [[()] * len(altitudes) for _ in speeds]
    for (i, j), source in nearest.items():
        gains = node[source].gains
        assert gains is not None  # the nearest designed node (fill_missing)
        regions[i][j] = node[source].regions
        if source != (i, j):
            filled.append(
                {
                    'V': float(speeds[i]),
                    'h': float(altitudes[j]),
                    'from': [float(speeds[source[0]]), float(altitudes[source[1]])],
                    'reason': node[(i, j)].reason,
                }
            )
        for name in law.gain_names:
            tables[name][i, j] = gains[name]
    schedule = Schedule(np.asarray(speeds, float), np.asarray(altitudes, float), tables, law)
    return schedule, filled, regions


def cell_index(axis: npt.NDArray[np.float64], value: float) -> int:
    """Index k of the table cell [axis[k], axis[k + 1]] holding ``value`` (edges clamped)."""
    return int(np.clip(np.searchsorted(axis, value, side='right') - 1, 0, max(0, axis.size - 2)))


def node_region(schedule: Any, node_regions: Any, node: int) -> tuple[Region | None, ...]:
    """The regions (per stage) node ``node`` of ``schedule`` was designed in.

    ``node_regions`` holds the grid's nodes as rows ``node_regions[i_V][i_h]`` and, when the
    schedule has mesh nodes, one row more: ``node_regions[n_V][e]`` for mesh node e (node
    n_V n_h + e of :class:`hsv_controller.schedule.Schedule`).
    """
    n_h = schedule.altitudes.size
    grid_nodes = schedule.speeds.size * n_h
    if node >= grid_nodes:
        return node_regions[schedule.speeds.size][node - grid_nodes]
    return node_regions[node // n_h][node % n_h]


def cell_regions(
    schedule: Any, node_regions: Any, speed: float, altitude: float
) -> tuple[Region | None, ...]:
    """Per stage, the loosest region among the nodes the gains at (V, h) are interpolated
    from (the corners of a plain cell, the vertices of a triangle): the region the
    interpolated gains there are checked against (region_family.loosest)."""
    if hasattr(schedule, 'weights'):
        nodes = sorted({int(n) for n in schedule.weights(speed, altitude)[0]})
    else:  # axes only (a regions document): a plain grid
        i, j = cell_index(schedule.speeds, speed), cell_index(schedule.altitudes, altitude)
        n_h = schedule.altitudes.size
        rows = {i, min(i + 1, schedule.speeds.size - 1)}
        columns = {j, min(j + 1, n_h - 1)}
        nodes = sorted(a * n_h + b for a in rows for b in columns)
    return loosest_of_nodes(schedule, node_regions, nodes)


def loosest_of_nodes(
    schedule: Any,
    node_regions: Any,
    nodes: Iterable[int],
    combine: Callable[..., Region] = loosest,
) -> tuple[Region | None, ...]:
    """Per stage, the loosest of the regions ``nodes`` of ``schedule`` were designed in
    (:func:`node_region`; None where one is None); ``combine``: another member of them
    (region_family.halfway)."""
    regions = [node_region(schedule, node_regions, int(n)) for n in nodes]
    return _loosest_per_stage(regions, combine)


@dataclasses.dataclass(frozen=True)
class CheckResult:
    """The schedule's gains checked at every trimmed point of the check grid."""

    speeds: np.ndarray
    altitudes: np.ndarray
    trimmed: np.ndarray  # bool [i_V, i_h]
    inside: np.ndarray  # bool [i_V, i_h]: all stage poles in their regions
    margin: np.ndarray  # smallest margin, rad/s (NaN without trim)
    failing_stages: dict  # (V, h) -> stage names

    @property
    def coverage(self) -> float:
        return float(self.inside.sum() / max(1, self.trimmed.sum()))

    def failures(self) -> list[tuple[float, float]]:
        return [
            (float(self.speeds[i]), float(self.altitudes[j]))
            for i, j in np.argwhere(self.trimmed & ~self.inside)
        ]

    def as_dict(self) -> dict[str, Any]:
        return {
            'speeds': self.speeds.tolist(),
            'altitudes': self.altitudes.tolist(),
            'coverage': self.coverage,
            'trimmed_points': int(self.trimmed.sum()),
            'inside_points': int(self.inside.sum()),
            'failures': [
                {'V': v, 'h': h, 'stages': self.failing_stages[(v, h)]} for v, h in self.failures()
            ],
        }


def regions_document(result: 'ScheduleResult') -> dict[str, Any]:
    """The regions each node of ``result``'s schedule was designed in, for a file beside the
    schedule: {'speeds', 'altitudes', 'stages', 'designed' [i][j] (False: the node took a
    neighbour's gains and regions), 'regions' [i][j][stage] (dict or None)}. A schedule with
    mesh nodes adds their row to 'regions' (``regions[n_V][e]``: :func:`node_region`), and
    'mesh_speeds', 'mesh_altitudes', 'mesh_triangles' (as in the schedule file),
    'mesh_designed' [e] and 'mesh_parents' [e] (the two nodes whose edge node e bisects)."""
    schedule = result.schedule
    document = {
        'speeds': schedule.speeds.tolist(),
        'altitudes': schedule.altitudes.tolist(),
        'stages': list(result.labels),
        'designed': result.designed.tolist(),
        'regions': [
            [[None if r is None else r.as_dict() for r in node] for node in row]
            for row in result.node_regions
        ],
    }
    if schedule.mesh_speeds.size:
        document.update(
            mesh_speeds=schedule.mesh_speeds.tolist(),
            mesh_altitudes=schedule.mesh_altitudes.tolist(),
            mesh_triangles=schedule.mesh_triangles.ravel().tolist(),
            mesh_designed=list(result.mesh_designed),
            mesh_parents=result.mesh_parents,
        )
    return document


def regions_of_document(document: Mapping[str, Any]) -> tuple[Any, list[list[Any]]]:
    """(geometry, node_regions) of a regions document (:func:`regions_document`): geometry
    has the schedule's axes and, with mesh nodes, its triangles (a Schedule of zero gains:
    :func:`cell_regions` looks the nodes up in it); node_regions as :func:`cell_regions`
    takes them."""
    node_regions = [
        [tuple(None if r is None else Region.from_mapping(r) for r in node) for node in row]
        for row in document['regions']
    ]
    speeds = np.asarray(document['speeds'], float)
    altitudes = np.asarray(document['altitudes'], float)
    if not document.get('mesh_triangles'):
        return _Axes(speeds, altitudes), node_regions
    mesh_speeds = np.asarray(document['mesh_speeds'], float)
    count = speeds.size * altitudes.size + mesh_speeds.size
    geometry = Schedule(
        speeds,
        altitudes,
        {name: np.zeros(count) for name in loops.LAW.gain_names},
        mesh_speeds=mesh_speeds,
        mesh_altitudes=np.asarray(document['mesh_altitudes'], float),
        mesh_triangles=np.asarray(document['mesh_triangles'], dtype=np.int64),
    )
    return geometry, node_regions


_DOCUMENTS: dict[int, tuple[Mapping[str, Any], Any, list[list[Any]]]] = {}


def achieved_preset(
    preset: Preset, document: Mapping[str, Any], speed: float, altitude: float
) -> Preset:
    """``preset`` with the regions the schedule of ``document`` (:func:`regions_document`)
    achieved where (V m/s, h m) lies (its plain cell's corners, its triangle's vertices):
    those its interpolated gains are held to."""
    # A maneuver asks at every sample: the document is read once (kept while it lives).
    cached = _DOCUMENTS.get(id(document))
    if cached is None or cached[0] is not document:
        cached = (document, *regions_of_document(document))
        _DOCUMENTS.clear()
        _DOCUMENTS[id(document)] = cached
    _, geometry, node_regions = cached
    return with_stage_regions(preset, cell_regions(geometry, node_regions, speed, altitude))


@dataclasses.dataclass(frozen=True)
class _Axes:
    speeds: np.ndarray
    altitudes: np.ndarray


def check_schedule(
    schedule: Schedule,
    speeds: Sequence[float],
    altitudes: Sequence[float],
    preset: Preset,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
    progress: Callable[[str], object] | None = None,
    node_regions: Any = None,
    mapper: Callable[..., list[Any]] | None = None,
    variables: str | None = None,
) -> CheckResult:
    """:class:`CheckResult` of ``schedule`` on the grid speeds x altitudes (eigenvalues).

    Each check point's poles are held against its cell's regions (:func:`cell_regions` of
    ``node_regions``, the regions of every node's design), or the preset's without them.
    ``variables``: (V, h) -> the coordinates of the schedule's table (default (V, h) itself;
    :mod:`gm_tuner.scheduling_variables`), where its gains and cell are looked up.
    The rows of constant V are independent: ``mapper(function, items, on_result=callback)``
    maps them (default :func:`gm_tuner.robust.engine.map_ordered` in this process).
    """
    model = model or Model()
    speed_grid = np.asarray(speeds, float)
    task = functools.partial(
        _check_row,
        schedule,
        np.asarray(altitudes, float),
        preset,
        model,
        elevator_limits,
        node_regions,
        variables,
    )

    def arrived(index, row):
        if progress:
            trimmed_row, inside_row = row[0], row[1]
            progress(
                f'check V = {speed_grid[index]:g} m/s: '
                f'{int(inside_row.sum())}/{int(trimmed_row.sum())} inside'
            )

    rows = (mapper or map_ordered)(task, list(speed_grid), on_result=arrived)
    failing = {}
    for row in rows:
        failing.update(row[3])
    return CheckResult(
        speed_grid,
        np.asarray(altitudes, float),
        np.array([row[0] for row in rows], dtype=bool).reshape(len(speed_grid), len(altitudes)),
        np.array([row[1] for row in rows], dtype=bool).reshape(len(speed_grid), len(altitudes)),
        np.array([row[2] for row in rows], dtype=float).reshape(len(speed_grid), len(altitudes)),
        failing,
    )


def _check_point(
    schedule, preset, model, elevator_limits, node_regions, variables, speed, altitude
):
    """(margin, failing stages) of the schedule's gains at (V, h), or None without trim."""
    at = (speed, altitude) if variables is None else variables(speed, altitude)
    regions = (
        with_stage_regions(preset, cell_regions(schedule, node_regions, *at))
        if node_regions is not None
        else preset
    )
    loops = condition_loops(speed, altitude, regions, model, elevator_limits)
    if loops is None:
        return None
    gains, _ = schedule.gains(*at)
    margin = loops.margin(gains)
    return margin, (loops.failing(gains) if margin <= 0.0 else ())


def _check_row(schedule, altitudes, preset, model, elevator_limits, node_regions, variables, speed):
    """One row of :func:`check_schedule` (constant V): (trimmed, inside, margin, failing)."""
    trimmed = np.zeros(altitudes.size, dtype=bool)
    inside = np.zeros(altitudes.size, dtype=bool)
    margin = np.full(altitudes.size, np.nan)
    failing = {}
    for j, altitude in enumerate(altitudes):
        checked = _check_point(
            schedule, preset, model, elevator_limits, node_regions, variables, speed, altitude
        )
        if checked is None:
            continue
        trimmed[j] = True
        margin[j] = checked[0]
        inside[j] = margin[j] > 0.0
        if not inside[j]:
            failing[(float(speed), float(altitude))] = checked[1]
    return trimmed, inside, margin, failing


def refine(
    schedule: Schedule,
    check: CheckResult,
    designed_nodes: Mapping[tuple[int, int], bool],
    min_steps: tuple[float, float],
) -> tuple[list[float], list[float]]:
    """New (speeds, altitudes) breakpoints bisecting every failing cell with designed corners."""
    speeds, altitudes = list(schedule.speeds), list(schedule.altitudes)
    new_v, new_h = set(), set()
    for v, h in check.failures():
        i = int(np.clip(np.searchsorted(schedule.speeds, v) - 1, 0, max(0, len(speeds) - 2)))
        j = int(np.clip(np.searchsorted(schedule.altitudes, h) - 1, 0, max(0, len(altitudes) - 2)))
        if len(speeds) < 2 or len(altitudes) < 2:
            continue
        corners = [(i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1)]
        if not all(designed_nodes[c] for c in corners):
            continue
        if speeds[i + 1] - speeds[i] > 2 * min_steps[0]:
            new_v.add(0.5 * (speeds[i] + speeds[i + 1]))
        if altitudes[j + 1] - altitudes[j] > 2 * min_steps[1]:
            new_h.add(0.5 * (altitudes[j] + altitudes[j + 1]))
    return sorted(set(speeds) | new_v), sorted(set(altitudes) | new_h)


def refinement_samples(schedule: Schedule) -> tuple[list[tuple], npt.NDArray[np.float64]]:
    """(elements, points): the sample points (V m/s, h m; rows) of every element of
    ``schedule``, ``elements[k]`` the element of point k: ('cell', i, j) for a plain cell,
    ('triangle', t) for row t of its mesh_triangles (SAMPLE_WEIGHTS of each triangle)."""
    n_v, n_h = schedule.shape
    v, h = schedule.node_speeds, schedule.node_altitudes
    owners: list[tuple] = []
    corners: list[tuple] = []
    for i in range(n_v - 1):
        for j in range(n_h - 1):
            if schedule.cell_triangle_indices(i, j).size == 0:
                n00 = i * n_h + j
                for triangle in ((n00, n00 + n_h, n00 + n_h + 1), (n00, n00 + n_h + 1, n00 + 1)):
                    owners.append(('cell', i, j))
                    corners.append(triangle)
    for t, triangle in enumerate(schedule.mesh_triangles.tolist()):
        owners.append(('triangle', t))
        corners.append(tuple(triangle))
    elements, points = [], []
    for owner, triangle in zip(owners, corners, strict=True):
        index = np.asarray(triangle)
        for weights in SAMPLE_WEIGHTS:
            elements.append(owner)
            points.append((float(weights @ v[index]), float(weights @ h[index])))
    return elements, np.asarray(points, dtype=float).reshape(-1, 2)


def element_nodes(schedule: Schedule, element: tuple) -> tuple[int, ...]:
    """The nodes (sorted) the gains inside ``element`` (:func:`refinement_samples`) are
    interpolated from: a plain cell's four corners, a triangle's three vertices."""
    if element[0] == 'triangle':
        return tuple(sorted(int(n) for n in schedule.mesh_triangles[element[1]]))
    n00 = element[1] * schedule.altitudes.size + element[2]
    n10 = n00 + schedule.altitudes.size
    return (n00, n00 + 1, n10, n10 + 1)


def _sample_chunk(schedule, preset, model, elevator_limits, node_regions, samples):
    """Per sample (V, h, the nodes its gains are interpolated from): None without trim, else
    (margin to the nodes' loosest regions, whole-loop abscissa; NaN where the margin already
    fails)."""
    results: list[tuple[float, float] | None] = []
    for speed, altitude, nodes in samples:
        linear_model = linear_model_at(speed, altitude, model, elevator_limits)
        if linear_model is None:
            results.append(None)
            continue
        regions = with_stage_regions(preset, loosest_of_nodes(schedule, node_regions, nodes))
        gains, _ = schedule.gains(speed, altitude)
        loops = loops_of(linear_model, speed, altitude, regions)
        margin = loops.margin(gains)
        abscissa = linear_abscissa(linear_model, gains, loops.plants) if margin > 0.0 else math.nan
        results.append((float(margin), abscissa))
    return results


def failing_elements(
    schedule: Schedule,
    node_regions: Any,
    preset: Preset,
    model: Model | None = None,
    elevator_limits: tuple[float, float] | None = None,
    mapper: Callable[..., list[Any]] | None = None,
    known: dict[tuple, Any] | None = None,
) -> tuple[set[tuple], int, int]:
    """(failing, trimmed, failed): the elements (:func:`refinement_samples`) with a trimmed
    sample point where the interpolated gains leave the loosest regions of the nodes they are
    interpolated from, or the whole closed loop is not stable; the trimmed samples and the
    failing ones.

    ``known`` (updated): the results of samples checked before, by point and the nodes its
    gains are interpolated from; a sample of an element a round left alone is not checked
    again (its nodes' gains and regions do not change)."""
    model = model or Model()
    known = {} if known is None else known
    elements, points = refinement_samples(schedule)
    # A sample lies inside its element (its weights are > 0), so the element's nodes are
    # those the schedule interpolates its gains from (Schedule.weights), without a lookup.
    nodes_of = {element: element_nodes(schedule, element) for element in set(elements)}
    keys = [
        (float(v), float(h), nodes_of[element])
        for (v, h), element in zip(points.tolist(), elements, strict=True)
    ]
    missing = sorted({key for key in keys if key not in known})
    chunks = [missing[k : k + SAMPLE_CHUNK] for k in range(0, len(missing), SAMPLE_CHUNK)]
    task = functools.partial(_sample_chunk, schedule, preset, model, elevator_limits, node_regions)
    checked = [r for chunk in (mapper or map_ordered)(task, chunks) for r in chunk]
    known.update(zip(missing, checked, strict=True))
    results = [known[key] for key in keys]
    failing, trimmed, failed = set(), 0, 0
    for element, result in zip(elements, results, strict=True):
        if result is None:
            continue
        trimmed += 1
        if result[0] <= 0.0 or not result[1] < 0.0:
            failed += 1
            failing.add(element)
    return failing, trimmed, failed


@dataclasses.dataclass(frozen=True)
class MeshRound:
    """One round of local refinement: the samples checked, the elements that failed and the
    mesh nodes the round added (0 on a last round that found no failing sample)."""

    samples: int
    failed_samples: int
    failed_elements: int
    nodes_added: int

    def as_dict(self) -> dict[str, int]:
        return dataclasses.asdict(self)


def with_mesh(grid: Schedule, mesh: Mesh, mesh_values: Mapping[str, Sequence[float]]) -> Schedule:
    """``grid``'s schedule with ``mesh`` and the gains of its nodes (``mesh_values[name]``)."""
    grid_nodes = grid.speeds.size * grid.altitudes.size
    tables = {
        name: np.concatenate([grid.node_tables[name][:grid_nodes], np.asarray(values, float)])
        for name, values in mesh_values.items()
    }
    return Schedule(
        grid.speeds,
        grid.altitudes,
        tables,
        grid.law,
        mesh_speeds=mesh.mesh_speeds,
        mesh_altitudes=mesh.mesh_altitudes,
        mesh_triangles=mesh.triangles,
    )


def refine_locally(
    grid: Schedule,
    grid_regions: list[list[Any]],
    designer: Designer,
    elevator_limits: tuple[float, float] | None = None,
    rounds: int = DEFAULT_MESH_ROUNDS,
    budget: int = DEFAULT_MESH_NODES,
    progress: Callable[[str], object] | None = None,
    design: str = DEFAULT_MESH_DESIGN,
) -> tuple[Schedule, list[list[Any]], tuple[bool, ...], tuple[MeshRound, ...], np.ndarray]:
    """Refine the cells and triangles of ``grid`` whose sample points fail
    (:func:`failing_elements`) by longest-edge bisection (:func:`refine_mesh`), and design the
    new nodes with ``designer`` (all of a round in one map), for at most ``rounds`` rounds or
    until ``budget`` mesh nodes are placed (a round that starts with no failing sample ends
    them; the samples of the table the last round leaves are not checked). ``design``:
    'full' designs a new node as a grid node (:func:`design_point`); 'ends' by one cascade
    run in the loosest regions of the two nodes whose edge it bisects, from the mean of
    their gains (:func:`design_in_regions`, design_point where they are not met); 'between'
    the same in the regions halfway between theirs (:func:`gm_tuner.region_family.halfway`).

    A new node where the cascade has no design (no trim, or no member of the region families
    met) takes the mean of the gains at the ends of the edge it bisects, the value the table
    had there, and per stage the loosest of their regions. Returns (schedule, node_regions
    with the mesh nodes' row after the grid's, designed per mesh node, the rounds, the two
    nodes each mesh node bisects: Mesh.parents).
    """
    preset, model = designer.preset, designer.model
    mesh, schedule, designed = empty_mesh(), grid, []
    mesh_regions: list[tuple] = []
    mesh_values: dict[str, list[float]] = {name: [] for name in grid.law.gain_names}
    history = []
    node_regions = grid_regions
    known: dict[tuple, Any] = {}
    for done in range(rounds + 1):
        if done == rounds or mesh.node_count >= budget:
            # Nothing more would be refined: the samples are not checked (the check grid
            # that follows measures the table).
            if progress:
                progress(f'refinement: {mesh.node_count} mesh nodes after {done} rounds')
            break
        failing, trimmed, failed = failing_elements(
            schedule, node_regions, preset, model, elevator_limits, designer.mapper, known
        )
        if not failing:
            history.append(MeshRound(trimmed, failed, 0, 0))
            if progress:
                progress(
                    f'refinement round {done}: none of {trimmed} samples fails; '
                    f'{mesh.node_count} mesh nodes, stopping'
                )
            break
        before = mesh.node_count
        mesh = refine_mesh(
            grid.speeds,
            grid.altitudes,
            mesh,
            cells=[element[1:] for element in failing if element[0] == 'cell'],
            triangles=[element[1] for element in failing if element[0] == 'triangle'],
        )
        added = list(zip(mesh.mesh_speeds[before:], mesh.mesh_altitudes[before:], strict=True))
        seeds = starts = None
        if design in SEEDED_DESIGNS:
            # Ends that are new nodes of this round themselves: their ends' regions, in turn.
            so_far = [*grid_regions, list(mesh_regions)]
            for e in range(before, mesh.node_count):
                so_far[-1].append(
                    loosest_of_nodes(grid, so_far, mesh.parents[e], SEEDED_DESIGNS[design])
                )
            seeds = {
                (float(v), float(h)): so_far[-1][e] for e, (v, h) in enumerate(added, start=before)
            }
            starts = dict(zip(added, _edge_means(schedule, mesh, before), strict=True))
        designer.map_designs(added, seeds, starts)
        for e, key in enumerate(added, start=before):
            made = designer(*key)
            designed.append(made.gains is not None)
            if made.gains is not None:
                mesh_regions.append(made.regions)
                for name in mesh_values:
                    mesh_values[name].append(made.gains[name])
                continue
            ends = [int(n) for n in mesh.parents[e]]
            mesh_regions.append(loosest_of_nodes(grid, [*grid_regions, mesh_regions], ends))
            for name in mesh_values:
                mesh_values[name].append(
                    0.5 * sum(float(_node_value(grid, mesh_values, name, n)) for n in ends)
                )
        schedule = with_mesh(grid, mesh, mesh_values)
        node_regions = [*grid_regions, list(mesh_regions)]
        history.append(MeshRound(trimmed, failed, len(failing), mesh.node_count - before))
        if progress:
            progress(
                f'refinement round {done}: {failed} of {trimmed} samples fail in '
                f'{len(failing)} elements; {mesh.node_count - before} mesh nodes added '
                f'({sum(not d for d in designed[before:])} without a design)'
            )
    return schedule, node_regions, tuple(designed), tuple(history), mesh.parents


def _edge_means(schedule: Schedule, mesh: Mesh, before: int) -> list[Gains]:
    """Per mesh node e >= ``before`` (new in ``mesh``), the mean of the gains at the two
    nodes whose edge it bisects: the table's gains there along that edge (``schedule``
    holds the older nodes; a new end's own mean stands for its gains).

    A new node's design starts its stages from these: their iterations start next to the
    fixed points they reach and take fewer sweeps, to the same gains as from zero within
    the tuner's tolerance (docs/scheduling.md), and where the ends' regions are met from
    here but not from zero the node needs no full design."""
    known = schedule.node_count
    grid_nodes = schedule.speeds.size * schedule.altitudes.size
    values = np.array([schedule.node_tables[name] for name in schedule.law.gain_names]).T
    means: list[np.ndarray] = []
    for e in range(before, mesh.node_count):
        ends = [values[n] if n < known else means[n - grid_nodes - before] for n in mesh.parents[e]]
        means.append(0.5 * (ends[0] + ends[1]))
    return [
        Gains(schedule.law, **dict(zip(schedule.law.gain_names, m.tolist(), strict=True)))
        for m in means
    ]


def _node_value(grid, mesh_values, name, node):
    grid_nodes = grid.speeds.size * grid.altitudes.size
    if node < grid_nodes:
        return grid.node_tables[name][node]
    return mesh_values[name][node - grid_nodes]


def _loosest_per_stage(regions, combine=loosest):
    """Per stage, the loosest of the nodes' regions (``combine``: another member of them,
    region_family.halfway), None where one is None."""
    return tuple(
        None if any(r is None for r in stage) else combine(stage)
        for stage in zip(*regions, strict=True)
    )


@dataclasses.dataclass(frozen=True)
class ScheduleResult:
    schedule: Schedule
    walks: tuple
    designs: tuple  # every Design made, in order
    filled: list
    check: CheckResult
    rounds: int
    envelope_points: int  # trimmed points of the envelope grid
    designed: np.ndarray  # bool per node of the schedule: the cascade met its regions there
    node_regions: list  # [i][j]: the regions (per stage) node (i, j)'s gains were designed in
    labels: tuple  # the stages' labels, in the order of the regions
    seconds: dict = dataclasses.field(default_factory=dict)  # wall time of each phase
    mesh_designed: tuple = ()  # bool per mesh node: the cascade met its regions there
    mesh_rounds: tuple = ()  # MeshRound of each round of local refinement
    mesh_parents: list = dataclasses.field(default_factory=list)  # [e]: the edge it bisects

    @property
    def syntheses(self) -> int:
        return len(self.designs)

    def designed_cells(self) -> npt.NDArray[np.bool_]:
        """Bool per check point: its schedule cell has four designed corners."""
        speeds, altitudes = self.schedule.speeds, self.schedule.altitudes
        mask = np.zeros(self.check.inside.shape, dtype=bool)
        for a, v in enumerate(self.check.speeds):
            i = cell_index(speeds, v)
            i1 = min(i + 1, speeds.size - 1)
            for b, h in enumerate(self.check.altitudes):
                j = cell_index(altitudes, h)
                j1 = min(j + 1, altitudes.size - 1)
                mask[a, b] = self.designed[[i, i1, i, i1], [j, j, j1, j1]].all()
        return mask

    def coverage_of_designed_cells(self) -> tuple[float, int]:
        """Coverage among trimmed check points whose cell has four designed corners."""
        cells = self.designed_cells() & self.check.trimmed
        return float((self.check.inside & cells).sum() / max(1, cells.sum())), int(cells.sum())

    def as_dict(self) -> dict[str, Any]:
        return {
            'breakpoints': {
                'speeds': self.schedule.speeds.tolist(),
                'altitudes': self.schedule.altitudes.tolist(),
            },
            'syntheses': self.syntheses,
            'failed_syntheses': sum(1 for d in self.designs if d.gains is None),
            'envelope_trimmed_points': self.envelope_points,
            'check_grid': [len(self.check.speeds), len(self.check.altitudes)],
            'check_steps': [
                float(np.diff(self.check.speeds).min(initial=np.inf)),
                float(np.diff(self.check.altitudes).min(initial=np.inf)),
            ],
            'coverage': self.check.coverage,
            'coverage_of_designed_cells': self.coverage_of_designed_cells()[0],
            'check_points_in_designed_cells': self.coverage_of_designed_cells()[1],
            'refinement_rounds': self.rounds,
            'mesh_nodes': int(self.schedule.mesh_speeds.size),
            'mesh_triangles': int(len(self.schedule.mesh_triangles)),
            'mesh_nodes_without_design': sum(1 for d in self.mesh_designed if not d),
            'mesh_rounds': [r.as_dict() for r in self.mesh_rounds],
            'seconds': dict(self.seconds),
            'walks': [walk.as_dict() for walk in self.walks],
            'designs': [design.as_dict() for design in self.designs],
            'stages': list(self.labels),
            'adapted_syntheses': sum(1 for d in self.designs if d.adapted),
            'node_regions': [
                [[None if r is None else r.as_dict() for r in node] for node in row]
                for row in self.node_regions
            ],
            'filled_nodes': self.filled,
            'check': self.check.as_dict(),
            'schedule': self.schedule.as_parameters(),
        }


def _fill_beyond(points, grid):
    """The grid's ends, and points every FILL_STEPS grid steps between them and the walk."""
    grid = np.asarray(grid, dtype=float)
    low, high = float(grid[0]), float(grid[-1])
    if grid.size < 2:
        return [low]
    step = FILL_STEPS * float(np.diff(grid).min())
    extra = [low, high]
    value = max(points) + step
    # mutants: equivalent Lt -> LtE (only a fill point exactly half a fill step from the edge)
    while value < high - 0.5 * step:
        extra.append(value)
        value += step
    value = min(points) - step
    while value > low + 0.5 * step:
        extra.append(value)
        value -= step
    return extra


def refined_axis(values: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The axis with its midpoints added (twice as fine)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return values
    middles = 0.5 * (values[:-1] + values[1:])
    return np.sort(np.concatenate([values, middles]))


def design_schedule(
    trim_map: TrimMap,
    preset: Preset,
    nominal: tuple[float, float],
    model: Model | None = None,
    rounds: int = DEFAULT_ROUNDS,
    progress: Callable[[str], object] | None = None,
    check_speeds: Sequence[float] | None = None,
    check_altitudes: Sequence[float] | None = None,
    mapper: Callable[..., list[Any]] | None = None,
    mesh_rounds: int = DEFAULT_MESH_ROUNDS,
    mesh_nodes: int = DEFAULT_MESH_NODES,
    mesh_design: str = DEFAULT_MESH_DESIGN,
) -> 'ScheduleResult':
    """Schedule the preset's gains over ``trim_map``'s envelope from ``nominal`` (V0, h0).

    The check grid defaults to the envelope grid with its midpoints (twice as fine in each
    direction). ``mapper(function, items)`` maps the independent syntheses of a design grid
    (results in item order; default :func:`gm_tuner.robust.engine.map_ordered` in this
    process). After ``rounds`` rounds of whole rows and columns, ``mesh_rounds`` rounds of
    local refinement (:func:`refine_locally`, at most ``mesh_nodes`` mesh nodes, each designed
    as ``mesh_design`` says).
    Returns a :class:`ScheduleResult`; a stop (Ctrl-C, SIGTERM) raises
    :class:`ScheduleInterrupted` with the syntheses that finished.
    """
    model = model or Model()
    preset = without_alternatives(preset)
    designer = Designer(preset, model, progress, mapper)
    try:
        return _design_schedule(
            trim_map,
            preset,
            nominal,
            designer,
            rounds,
            progress,
            check_speeds,
            check_altitudes,
            (mesh_rounds, mesh_nodes, mesh_design),
        )
    except KeyboardInterrupt as stop:
        signum = getattr(stop, 'signum', signal.SIGINT)
        raise ScheduleInterrupted(designer.designs.values(), signum) from None


def _design_schedule(
    trim_map, preset, nominal, designer, rounds, progress, check_speeds, check_altitudes, local
):
    model = designer.model
    limits = trim_map.elevator_limits
    seconds = dict.fromkeys(('walks', 'grid syntheses', 'checks', 'local refinement'), 0.0)
    started = time.perf_counter()
    v0, h0 = (float(v) for v in nominal)
    lines = []
    for axis, fixed, start, grid in (
        ('V', h0, v0, trim_map.speeds),
        ('h', v0, h0, trim_map.altitudes),
    ):
        run = _run_containing(axis, fixed, start, grid, model, limits)
        step = float(np.diff(grid).min(initial=math.inf))
        step = step if math.isfinite(step) else run[1] - run[0]
        lines.append((axis, fixed, start, run, step))
    walks = walk_lines(lines, designer, limits)
    if progress:
        for walk in walks:
            progress(
                f'walk along {walk.axis} at {walk.fixed:g}: design points '
                f'{[round(p, 1) for p in walk.points]}'
            )
    seconds['walks'] = _since(started)
    # The walks' design points, the envelope's edges so that the table spans it, and where a
    # walk stopped short (no design there) every FILL_STEPS grid steps beyond, since the
    # cascade may meet its regions again at other speeds or altitudes.
    speeds = sorted({*walks[0].points, *_fill_beyond(walks[0].points, trim_map.speeds)})
    altitudes = sorted({*walks[1].points, *_fill_beyond(walks[1].points, trim_map.altitudes)})
    check_speeds = (
        refined_axis(trim_map.speeds) if check_speeds is None else np.asarray(check_speeds)
    )
    check_altitudes = (
        refined_axis(trim_map.altitudes) if check_altitudes is None else np.asarray(check_altitudes)
    )
    min_steps = (
        float(np.diff(check_speeds).min(initial=math.inf)),
        float(np.diff(check_altitudes).min(initial=math.inf)),
    )

    def checked(schedule, node_regions):
        started = time.perf_counter()
        check = check_schedule(
            schedule,
            check_speeds,
            check_altitudes,
            preset,
            model,
            limits,
            progress,
            node_regions=node_regions,
            mapper=designer.mapper,
        )
        seconds['checks'] += _since(started)
        return check

    done_rounds = 0
    while True:
        started = time.perf_counter()
        schedule, filled, node_regions = build_schedule(speeds, altitudes, designer)
        seconds['grid syntheses'] += _since(started)
        if done_rounds >= rounds:
            break
        check = checked(schedule, node_regions)
        if progress:
            progress(
                f'round {done_rounds}: {len(speeds)} x {len(altitudes)} nodes, '
                f'coverage {check.coverage:.1%} of {int(check.trimmed.sum())} check points'
            )
        if check.coverage == 1.0:
            break
        designed = {
            (i, j): designer(v, h).gains is not None
            for i, v in enumerate(speeds)
            for j, h in enumerate(altitudes)
        }
        new_speeds, new_altitudes = refine(schedule, check, designed, min_steps)
        if new_speeds == speeds and new_altitudes == altitudes:
            break
        speeds, altitudes = new_speeds, new_altitudes
        done_rounds += 1
    started = time.perf_counter()
    grid_regions = node_regions
    # Sampled wherever the vehicle trims, the elevator within its limits or not: what a
    # check grid of the whole table (benchmarks/check_schedule.py) holds it to.
    schedule, node_regions, mesh_designed, mesh_history, mesh_parents = refine_locally(
        schedule, grid_regions, designer, None, local[0], local[1], progress, local[2]
    )
    seconds['local refinement'] = _since(started)
    check = checked(schedule, node_regions)
    if progress:
        progress(
            f'{len(speeds)} x {len(altitudes)} grid nodes and {schedule.mesh_speeds.size} mesh '
            f'nodes: coverage {check.coverage:.1%} of {int(check.trimmed.sum())} check points'
        )
    return ScheduleResult(
        schedule=schedule,
        walks=tuple(walks),
        designs=tuple(designer.designs.values()),
        filled=filled,
        check=check,
        rounds=done_rounds,
        envelope_points=int(trim_map.trimmed.sum()),
        designed=np.array(
            [[designer(v, h).gains is not None for h in altitudes] for v in speeds], dtype=bool
        ),
        node_regions=node_regions,
        labels=tuple(stage_label(spec, preset.stages) for spec in preset.stages),
        seconds=seconds,
        mesh_designed=mesh_designed,
        mesh_rounds=mesh_history,
        mesh_parents=mesh_parents.tolist(),
    )
