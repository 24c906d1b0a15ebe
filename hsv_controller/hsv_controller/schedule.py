"""Gain schedules: gains tabulated over (V, h) breakpoints, interpolated bilinearly.

A schedule holds the gains of a law (ten for the paper's; :class:`hsv_controller.gains.Gains`)
at every node of the tensor grid speeds x altitudes (m/s, m). Between nodes each gain is
interpolated bilinearly in (V, h); outside the grid the edge gains hold (V and h are clamped
to the grid), and the caller is told which coordinate was clamped so that it can warn.

Why (V, h) and not (Mach, dynamic pressure): the controller measures V and h directly, so it
needs no air-data model to schedule, and the grid is the envelope's own (docs/scheduling.md).

The schedule file is a ROS 2 parameter file of the controller node; ROS parameters are flat,
so every table is a list of n_V x n_h values in speed-major order (index i_V n_h + i_h)::

    hsv_controller:
      ros__parameters:
        schedule:
          speeds: [4000.0, 4500.0, 5000.0]
          altitudes: [30000.0, 33500.0]
          k_a_alpha: [...]    # 6 values
          ...                 # every gain of the law
"""

import dataclasses
import math
import pathlib
from collections.abc import Mapping
from typing import Any

import numpy as np
import yaml
from hsv_sim.contract.params_file import node_parameters

from hsv_controller import loops
from hsv_controller.gains import NODE_NAME, Gains, check_gain
from hsv_controller.loops import LawDefinition

AXES = ('speeds', 'altitudes')
SCHEDULE_KEY = 'schedule'


def schedule_keys(law: LawDefinition = loops.LAW) -> tuple[str, ...]:
    """The keys of a schedule of ``law``: the axes, then one table per gain."""
    return (*AXES, *law.gain_names)


class ScheduleError(ValueError):
    """A schedule that cannot be used, with the reason."""


def _breakpoints(name: str, values: Any) -> np.ndarray:  # any parameter value, checked here
    if isinstance(values, str | bytes) or not hasattr(values, '__len__'):
        raise ScheduleError(f'schedule {name} must be a list of numbers, not {values!r}')
    if len(values) < 1:
        raise ScheduleError(f'schedule {name} is empty')
    if any(isinstance(v, bool) or not isinstance(v, int | float) for v in values):
        raise ScheduleError(f'schedule {name} must hold numbers only: {list(values)}')
    array = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ScheduleError(f'schedule {name} holds a non-finite value: {array.tolist()}')
    steps = np.diff(array)
    if np.any(steps <= 0.0):
        k = int(np.argmax(steps <= 0.0))
        word = 'repeated' if steps[k] == 0.0 else 'unsorted'
        raise ScheduleError(
            f'schedule {name} must be strictly increasing: {word} breakpoint '
            f'{array[k + 1]:g} after {array[k]:g} (index {k + 1})'
        )
    return array


def cell(axis: np.ndarray, value: float) -> tuple[int, int, float]:
    """(k0, k1, fraction): ``value`` clamped to the breakpoints ``axis`` lies ``fraction`` of
    the way from axis[k0] to axis[k1] (k1 = k0 + 1; k0 = k1 = 0 on a single breakpoint).

    Plain code that numba compiles unchanged: the batch simulator looks its samples' gains up
    with this very function (:mod:`hsv_controller.batch`).
    """
    value = min(max(value, axis[0]), axis[-1])
    if axis.size == 1:
        return 0, 0, 0.0
    k = min(np.searchsorted(axis, value, side='right') - 1, axis.size - 2)
    k = max(k, 0)
    return k, k + 1, (value - axis[k]) / (axis[k + 1] - axis[k])  # type: ignore[return-value, operator, index]


def bilinear(u: float, w: float, t00: float, t01: float, t10: float, t11: float) -> float:
    """The bilinear blend of a cell's corner values t[i][j] at fractions u (V) and w (h)."""
    return (1 - u) * ((1 - w) * t00 + w * t01) + u * ((1 - w) * t10 + w * t11)


@dataclasses.dataclass(frozen=True)
class Schedule:
    """Gains of ``law`` on the nodes of speeds x altitudes; ``tables[name]`` has shape
    (n_V, n_h)."""

    speeds: np.ndarray
    altitudes: np.ndarray
    tables: dict
    law: LawDefinition = dataclasses.field(default=loops.LAW, repr=False, compare=False)

    def __post_init__(self) -> None:
        names = self.law.gain_names
        speeds = _breakpoints('speeds', self.speeds)
        altitudes = _breakpoints('altitudes', self.altitudes)
        object.__setattr__(self, 'speeds', speeds)
        object.__setattr__(self, 'altitudes', altitudes)
        missing = [name for name in names if name not in self.tables]
        unknown = sorted(set(self.tables) - set(names))
        if missing:
            raise ScheduleError(f'schedule lacks the gain(s) {missing}')
        if unknown:
            raise ScheduleError(f'schedule has unknown gain(s) {unknown}; known: {list(names)}')
        shape = (speeds.size, altitudes.size)
        tables = {}
        for name in names:
            values = self.tables[name]
            flat = list(np.ravel(values)) if isinstance(values, np.ndarray) else values
            if isinstance(flat, str | bytes) or not hasattr(flat, '__len__'):
                raise ScheduleError(f'schedule gain {name} must be a list of numbers')
            if len(flat) != shape[0] * shape[1]:
                raise ScheduleError(
                    f'schedule gain {name} has {len(flat)} values; the grid of '
                    f'{shape[0]} speeds x {shape[1]} altitudes needs {shape[0] * shape[1]}'
                )
            for k, value in enumerate(flat):
                try:
                    check_gain(name, float(value) if isinstance(value, np.floating) else value)
                except ValueError as exc:
                    raise ScheduleError(f'schedule {exc} (node {k})') from None
            tables[name] = np.asarray(flat, dtype=float).reshape(shape)
        object.__setattr__(self, 'tables', tables)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.speeds.size, self.altitudes.size)

    def node_gains(self, i: int, j: int) -> Gains:
        """The gains at node (speeds[i], altitudes[j])."""
        return Gains(self.law, **{name: float(self.tables[name][i, j]) for name in self.tables})

    def gains(self, speed: float, altitude: float) -> tuple[Gains, tuple[str, ...]]:
        """(Gains, clamped): bilinear gains at (V, h); ``clamped`` names the clamped axes.

        V (m/s) and h (m) outside the breakpoints are clamped to the edge (edge gains hold).
        """
        clamped = []
        weights = []
        for name, axis, value in (('V', self.speeds, speed), ('h', self.altitudes, altitude)):
            value = float(value)
            if not math.isfinite(value):
                raise ScheduleError(f'schedule lookup at non-finite {name} = {value}')
            if value < axis[0] or value > axis[-1]:
                clamped.append(name)
            weights.append(cell(axis, value))
        (i0, i1, u), (j0, j1, w) = weights
        values = {}
        for name in self.tables:
            t = self.tables[name]
            values[name] = float(bilinear(u, w, t[i0, j0], t[i0, j1], t[i1, j0], t[i1, j1]))
        return Gains(self.law, **values), tuple(clamped)

    def as_parameters(self) -> dict[str, list[float]]:
        """{'speeds': [...], 'altitudes': [...], gain: [...]} (flat, speed-major)."""
        parameters = {'speeds': self.speeds.tolist(), 'altitudes': self.altitudes.tolist()}
        parameters.update({name: table.ravel().tolist() for name, table in self.tables.items()})
        return parameters

    @classmethod
    def from_parameters(
        cls, mapping: Mapping[str, Any], where: str = 'schedule', law: LawDefinition = loops.LAW
    ) -> 'Schedule':
        """From {'speeds', 'altitudes', gain...} of ``law``'s gains; ScheduleError naming
        ``where`` and the reason."""
        keys = schedule_keys(law)
        if not isinstance(mapping, dict):
            raise ScheduleError(f'{where}: expected a mapping of {list(keys)}')
        missing = [key for key in keys if key not in mapping]
        unknown = sorted(set(mapping) - set(keys))
        if missing:
            raise ScheduleError(f'{where}: missing key(s) {missing}')
        if unknown:
            raise ScheduleError(f'{where}: unknown key(s) {unknown}; use {list(keys)}')
        try:
            return cls(
                speeds=mapping['speeds'],
                altitudes=mapping['altitudes'],
                tables={name: mapping[name] for name in law.gain_names},
                law=law,
            )
        except ScheduleError as exc:
            raise ScheduleError(f'{where}: {exc}') from None


def schedule_document(schedule: Schedule) -> dict[str, Any]:
    """The parameter-file document of ``schedule`` for the controller node."""
    return {NODE_NAME: {'ros__parameters': {SCHEDULE_KEY: schedule.as_parameters()}}}


def save_schedule(path: str | pathlib.Path, schedule: Schedule) -> None:
    text = yaml.safe_dump(schedule_document(schedule), sort_keys=False, default_flow_style=None)
    pathlib.Path(path).write_text(text)


def load_schedule(
    path: str | pathlib.Path, namespace: str = '/', law: LawDefinition = loops.LAW
) -> Schedule:
    """The schedule of a parameter file (``hsv_controller: ros__parameters: schedule:``), read
    as the controller node in ``namespace`` reads it (hsv_sim.contract.params_file: ``/**``,
    ``/ns/hsv_controller``, ...; the node's parameters ``schedule.speeds`` and so on).

    Raises ScheduleError with the path and the reason (unreadable file, no schedule, bad keys,
    unsorted or repeated breakpoints, a missing or non-finite gain).
    """
    try:
        parameters = node_parameters(path, NODE_NAME, namespace, what='schedule file')
    except ValueError as exc:
        raise ScheduleError(str(exc)) from None
    prefix = f'{SCHEDULE_KEY}.'
    mapping = {k[len(prefix) :]: v for k, v in parameters.items() if k.startswith(prefix)}
    if not mapping:
        raise ScheduleError(f'schedule file {path} has no {SCHEDULE_KEY!r} map')
    return Schedule.from_parameters(mapping, where=f'schedule file {path}', law=law)
