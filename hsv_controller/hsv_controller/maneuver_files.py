"""Maneuver files: timed targets for V and h with rates, in YAML (docs/scenarios.md).

A maneuver starts at a trim and commands, at given times, new targets for the speed and the
altitude, each reached by a ramp at the given rate (absolute values, SI)::

    description: decelerate to 3000 m/s and climb to 39 km
    start: {V: 4500.0, h: 33500.0}       # m/s, m: the trim it starts from
    duration: 500.0                      # s
    thrust: linear                       # optional: the plant's thrust law (default: paper)
    targets:                             # times strictly increasing
      - {time: 20.0, V: 3000.0, V_rate: 5.0}      # from t = 20 s, V_d ramps at 5 m/s^2
      - {time: 150.0, h: 39000.0, h_rate: 20.0}   # from t = 150 s, h_d ramps at 20 m/s

:func:`parse` checks everything and names the first fault in one line: not YAML, not a
mapping, a missing or unknown key, a number that is not a finite number, a rate <= 0, times
not strictly increasing (or beyond the duration), a thrust law that is not one of
:data:`hsv_sim.vehicle.THRUST_LAWS`, and with ``envelope=True`` a commanded (V, h) where the
vehicle (on that thrust law) does not trim (:func:`hsv_sim.trim_map.classify` along the
target path). It returns plain data; :mod:`hsv_controller.scenarios` makes the scenario.
No ROS import.
"""

import dataclasses
import math
import pathlib
from collections.abc import Iterable

import yaml
from hsv_sim.vehicle import THRUST_LAWS

SHIPPED_DIRECTORY = pathlib.Path(__file__).with_name('maneuvers')
# The commanded quantities: file key -> (loop, unit, unit of its rate).
QUANTITIES = {'V': ('V', 'm/s', 'm/s^2'), 'h': ('h', 'm', 'm/s')}
TOP_KEYS = ('description', 'start', 'duration', 'thrust', 'targets')
TARGET_KEYS = ('time', *(k for q in QUANTITIES for k in (q, f'{q}_rate')))
# The target path is checked against the trim at points at most this far apart.
ENVELOPE_CHECK_STEP = {'V': 125.0, 'h': 500.0}  # m/s, m: half the envelope grid's steps


class ManeuverError(ValueError):
    """A maneuver file that cannot be flown; the message says where and why."""


@dataclasses.dataclass(frozen=True)
class Maneuver:
    """A parsed maneuver: steps (time s, loop, absolute target, rate > 0), SI."""

    name: str
    description: str
    start: tuple[float, float]  # V m/s, h m
    duration: float
    targets: tuple[tuple[float, str, float, float], ...]
    thrust: str = ''  # the plant's thrust law (hsv_sim.vehicle.THRUST_LAWS); '': the variant's

    def path(self) -> list[tuple[float, float, float]]:
        """(t, V_target, h_target) at every time where a target ramp starts or ends."""
        value = {'V': self.start[0], 'h': self.start[1]}
        rate = {'V': 0.0, 'h': 0.0}
        end = dict(value)
        events = [(t, loop, target, r) for t, loop, target, r in self.targets]
        points = [(0.0, value['V'], value['h'])]
        time = 0.0
        pending = list(events)
        while pending or any(rate.values()):
            # The next event: a commanded target, or the end of a ramp in progress.
            finishes = [
                (time + abs(end[q] - value[q]) / abs(rate[q]), q) for q in rate if rate[q] != 0.0
            ]
            next_command = pending[0][0] if pending else math.inf
            next_finish = min(finishes) if finishes else (math.inf, '')
            upcoming = min(next_command, next_finish[0])
            for q in rate:
                value[q] += rate[q] * (upcoming - time)
            time = upcoming
            if next_finish[0] <= next_command:
                value[next_finish[1]] = end[next_finish[1]]
                rate[next_finish[1]] = 0.0
            else:
                _, loop, target, r = pending.pop(0)
                end[loop] = target
                moving = target != value[loop]
                rate[loop] = math.copysign(r, target - value[loop]) if moving else 0.0
            points.append((time, value['V'], value['h']))
        return points


def _number(where: str, value: object, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ManeuverError(f'{where} must be a number, not {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ManeuverError(f'{where} must be finite, not {value}')
    if positive and value <= 0.0:
        raise ManeuverError(f'{where} must be > 0, not {value:g}')
    return value


def _keys(where: str, mapping: object, allowed: Iterable[str], required: Iterable[str]) -> None:
    if not isinstance(mapping, dict):
        raise ManeuverError(f'{where} must be a mapping, not {type(mapping).__name__}')
    unknown = sorted(str(k) for k in mapping if k not in allowed)
    if unknown:
        raise ManeuverError(f'{where}: unknown key {unknown[0]!r}; keys are {list(allowed)}')
    missing = [k for k in required if k not in mapping]
    if missing:
        raise ManeuverError(f'{where}: missing key {missing[0]!r}')


def parse(text: str, name: str, where: str = '', envelope: bool = True) -> Maneuver:
    """The maneuver in YAML ``text`` (module doc), or ManeuverError naming the fault."""
    where = where or name
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        line = f' (line {mark.line + 1})' if mark is not None else ''
        raise ManeuverError(f'{where}: not YAML{line}') from None
    _keys(where, data, TOP_KEYS, ('start', 'duration', 'targets'))
    description = data.get('description', '')
    if not isinstance(description, str):
        raise ManeuverError(f'{where}: description must be text')
    _keys(f'{where}: start', data['start'], tuple(QUANTITIES), tuple(QUANTITIES))
    start = tuple(_number(f'{where}: start {q}', data['start'][q], True) for q in QUANTITIES)
    duration = _number(f'{where}: duration', data['duration'], True)
    thrust = data.get('thrust', '')
    if 'thrust' in data and thrust not in THRUST_LAWS:
        raise ManeuverError(f'{where}: thrust must be one of {list(THRUST_LAWS)}, not {thrust!r}')
    entries = data['targets']
    if not isinstance(entries, list) or not entries:
        raise ManeuverError(f'{where}: targets must be a non-empty list')
    targets = []
    previous = -math.inf
    for number, entry in enumerate(entries, start=1):
        at = f'{where}: target {number}'
        _keys(at, entry, TARGET_KEYS, ('time',))
        time = _number(f'{at} time', entry['time'])
        if time < 0.0 or time >= duration:
            raise ManeuverError(f'{at} time must be in [0, duration {duration:g} s), not {time:g}')
        if time <= previous:
            raise ManeuverError(f'{at} time {time:g} s is not after the previous {previous:g} s')
        previous = time
        commanded = [q for q in QUANTITIES if q in entry]
        if not commanded:
            raise ManeuverError(f'{at} commands neither {" nor ".join(QUANTITIES)}')
        for q in QUANTITIES:
            rate_key = f'{q}_rate'
            if (q in entry) != (rate_key in entry):
                given, lacking = (q, rate_key) if q in entry else (rate_key, q)
                raise ManeuverError(f'{at}: {given} without {lacking}')
        for q in commanded:
            loop, unit, rate_unit = QUANTITIES[q]
            value = _number(f'{at} {q} ({unit})', entry[q], True)
            rate = _number(f'{at} {q}_rate ({rate_unit})', entry[f'{q}_rate'], True)
            targets.append((time, loop, value, rate))
    maneuver = Maneuver(name, description, (start[0], start[1]), duration, tuple(targets), thrust)
    if envelope:
        check_envelope(maneuver, where)
    return maneuver


def check_envelope(maneuver: Maneuver, where: str = '') -> None:
    """ManeuverError unless the vehicle (on the maneuver's thrust law) trims at the start and
    all along the target path."""
    from hsv_sim.dynamics import Model
    from hsv_sim.trim_map import TRIMMED, classify
    from hsv_sim.vehicle import plant_options

    from hsv_controller.controller import ActuatorLimits

    limits = ActuatorLimits().delta_e
    model = Model(options=plant_options(thrust=maneuver.thrust))
    where = where or maneuver.name
    path = maneuver.path()
    for (t0, v0, h0), (t1, v1, h1) in zip(path, path[1:], strict=False):
        count = max(
            1,
            math.ceil(abs(v1 - v0) / ENVELOPE_CHECK_STEP['V']),
            math.ceil(abs(h1 - h0) / ENVELOPE_CHECK_STEP['h']),
        )
        for k in range(count + 1):
            fraction = k / count
            speed, altitude = v0 + fraction * (v1 - v0), h0 + fraction * (h1 - h0)
            _, reason = classify(speed, altitude, limits, model)
            if reason != TRIMMED:
                t = t0 + fraction * (t1 - t0)
                raise ManeuverError(
                    f'{where}: the target passes V {speed:.6g} m/s, h {altitude:.6g} m at '
                    f't = {t:.4g} s, outside the trimmed envelope'
                    + (f' of the {maneuver.thrust} thrust law' if maneuver.thrust else '')
                    + f' (no trim: {reason})'
                )


def load(path: str | pathlib.Path, envelope: bool = True) -> Maneuver:
    """The maneuver of the file ``path`` (its name: the file's stem)."""
    path = pathlib.Path(path)
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ManeuverError(f'cannot read maneuver file {path}: {exc}') from None
    return parse(text, path.stem, str(path), envelope)


def shipped() -> dict[str, Maneuver]:
    """The maneuvers shipped with the package, by name (parsed, not checked against the
    envelope: the test suite does that once)."""
    return {
        path.stem: load(path, envelope=False) for path in sorted(SHIPPED_DIRECTORY.glob('*.yaml'))
    }
