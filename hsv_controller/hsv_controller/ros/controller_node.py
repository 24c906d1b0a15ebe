"""The ``hsv_controller`` node: the cascaded law on /hsv/state, commands on /hsv/actuators.

Thin glue around :class:`hsv_controller.controller.Controller`. Every state is answered with
one command stamped like the state (the lockstep handshake); a repeated state gets the same
answer again without running the law twice. Gains, mode and limits are parameters, validated
on every set: a rejected set keeps the old values and is reported on /diagnostics. A gain
schedule (docs/scheduling.md) is the parameters ``schedule.speeds``, ``schedule.altitudes`` and
``schedule.<gain>`` (flat lists, all empty = no schedule), with ``schedule.mesh_speeds``,
``schedule.mesh_altitudes`` and ``schedule.mesh_triangles`` (integers) for its triangulated
cells, from a parameter file or set atomically (the tuner pushes them so:
:func:`schedule_messages`); it is validated as a whole, and while it is in force the
gains follow the measured V and h every sample. Outside its breakpoints the edge gains hold and
one WARN says so (one per excursion). Setpoints
arrive on /hsv/cmd/* (absolute) or from a named scenario or maneuver file applied at exact
simulation times; one that comes before the trim is held (the newest per loop) and applied when
the trim arrives. Each loop's reference follows them within the rate and acceleration limits
``<loop>_rate_max`` and ``<loop>_accel_max`` (rate 0: unshaped, the reference steps).
If the state goes stale (the plant died) the integrators freeze until it returns.
"""

import dataclasses
import functools
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.input_sources import DrivenInput, SingleDriver, Tally
from rcl_interfaces.msg import Parameter as ParameterMessage
from rcl_interfaces.msg import ParameterType, ParameterValue, SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from hsv_controller import loops
from hsv_controller.control_law import check_mode, followed_loops
from hsv_controller.controller import ActuatorLimits, Controller
from hsv_controller.gains import PAPER_GAINS, Gains, check_gain
from hsv_controller.loops import LawDefinition
from hsv_controller.reference_model import Shaping
from hsv_controller.reference_model import parameter_names as shaping_names
from hsv_controller.reference_model import parameter_units as shaping_units
from hsv_controller.scenarios import Scenario
from hsv_controller.scenarios import scenario as named_scenario
from hsv_controller.schedule import SCHEDULE_KEY, Schedule, schedule_keys
from hsv_controller.setpoints import check_setpoint
from hsv_sim import ranges

_DEFAULT_LIMITS = ActuatorLimits()
LIMIT_PARAMETERS = {
    'delta_e_min': ('elevator deflection lower limit, rad', _DEFAULT_LIMITS.delta_e[0]),
    'delta_e_max': ('elevator deflection upper limit, rad', _DEFAULT_LIMITS.delta_e[1]),
    'delta_e_rate_max': ('elevator rate limit, rad/s', _DEFAULT_LIMITS.delta_e_rate),
    'beta_c_min': ('throttle (fuel-air ratio command) lower limit, -', _DEFAULT_LIMITS.beta_c[0]),
    'beta_c_max': ('throttle (fuel-air ratio command) upper limit, -', _DEFAULT_LIMITS.beta_c[1]),
}
LIMIT_RANGES = {
    'delta_e_min': 'elevator_deflection',
    'delta_e_max': 'elevator_deflection',
    'delta_e_rate_max': 'elevator_rate',
    'beta_c_min': 'throttle',
    'beta_c_max': 'throttle',
}
INDEX_KEY = 'mesh_triangles'  # the schedule's one list of integers (node indices)


def schedule_parameters(law: LawDefinition = loops.LAW) -> dict[str, str]:
    """{parameter name: schedule key} of the schedule of ``law`` (``schedule.kp_h``: kp_h)."""
    return {f'{SCHEDULE_KEY}.{key}': key for key in schedule_keys(law)}


def shaping_parameters(law: LawDefinition = loops.LAW) -> dict[str, tuple[str, int]]:
    """Reference shaping of ``law``'s loops: parameter -> (loop, 0 for the rate limit or 1
    for the acceleration)."""
    return {
        name: (loop.name, which)
        for loop in law.loops
        for which, name in enumerate(shaping_names(loop.name))
    }


def _number_list(parameter: Parameter, key: str) -> list[float] | list[int]:
    """A schedule parameter's value as a list (double, integer or empty array), else
    ValueError: floats, but the mesh's node indices (``key`` mesh_triangles) as given, so
    that an integer array stays integers and the schedule refuses floats for indices."""
    kind = parameter.type_
    value = parameter.value
    if kind == Parameter.Type.BYTE_ARRAY and len(value) == 0:
        return []
    if kind == Parameter.Type.INTEGER_ARRAY and key == INDEX_KEY:
        return [int(v) for v in value]
    if kind in (Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY):
        return [float(v) for v in value]
    raise ValueError(
        f'parameter {parameter.name} must be a list of numbers, not {kind.name.lower()}'
    )


def schedule_messages(schedule: Schedule) -> list[ParameterMessage]:
    """The parameters that put ``schedule`` in force in one set_parameters_atomically call
    (rcl_interfaces Parameter messages): every key of its law, the mesh's empty when it has
    no mesh (so that it replaces a schedule with one), the node indices as integers."""
    parameters = schedule.as_parameters()
    messages = []
    for key in schedule_keys(schedule.law):
        values = parameters.get(key, [])
        if key == INDEX_KEY:
            value = ParameterValue(
                type=ParameterType.PARAMETER_INTEGER_ARRAY,
                integer_array_value=[int(v) for v in values],
            )
        else:
            value = ParameterValue(
                type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                double_array_value=[float(v) for v in values],
            )
        messages.append(ParameterMessage(name=f'{SCHEDULE_KEY}.{key}', value=value))
    return messages


def schedule_description(schedule: Schedule | None) -> str:
    """'none', '14 x 12' (speeds x altitudes) or '14 x 12 + 37 mesh nodes'."""
    if schedule is None:
        return 'none'
    grid = '{} x {}'.format(*schedule.shape)
    mesh = schedule.mesh_speeds.size
    return f'{grid} + {mesh} mesh node{"s" if mesh != 1 else ""}' if mesh else grid


def schedule_from_lists(
    lists: Mapping[str, Sequence[float]], law: LawDefinition = loops.LAW
) -> Schedule | None:
    """Schedule of ``law`` from {key: list} (all empty: None); ScheduleError with the reason."""
    if not any(lists.values()):
        return None
    return Schedule.from_parameters(dict(lists), where='schedule parameters', law=law)


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    gains: Gains = PAPER_GAINS
    mode: str = 'altitude'
    scenario: str = ''
    control_period: float = 0.01
    state_timeout: float = 1.0
    limits: ActuatorLimits = _DEFAULT_LIMITS
    schedule_lists: tuple = tuple((key, ()) for key in schedule_keys(PAPER_GAINS.law))
    schedule: Schedule | None = None
    shaping: Shaping = Shaping()
    # The scenario (a name or a maneuver file), read and checked once.
    plan: Scenario | None = dataclasses.field(default=None, init=False, compare=False)

    def __post_init__(self) -> None:
        check_mode(self.mode, self.gains.law)
        object.__setattr__(self, 'plan', named_scenario(self.scenario) if self.scenario else None)
        ranges.check('control_period', self.control_period, 'control_period')
        ranges.check('input_timeout', self.state_timeout, 'state_timeout')


def config_from_parameters(
    parameters: Mapping[str, Parameter], base: ControllerConfig
) -> ControllerConfig:
    """A new ControllerConfig from a {name: Parameter} map over ``base`` (ValueError if bad);
    the law is that of ``base.gains``."""
    law = base.gains.law
    schedule_names = schedule_parameters(law)
    shaping_names_of_law = shaping_parameters(law)
    gains = base.gains.as_dict()
    limits = {
        'delta_e_min': base.limits.delta_e[0],
        'delta_e_max': base.limits.delta_e[1],
        'delta_e_rate_max': base.limits.delta_e_rate,
        'beta_c_min': base.limits.beta_c[0],
        'beta_c_max': base.limits.beta_c[1],
    }
    values = {}
    lists = {key: list(value) for key, value in base.schedule_lists}
    shaping = {loop: list(base.shaping.of(loop)) for loop in law.loop_names}
    for name, parameter in parameters.items():
        if name in shaping_names_of_law:
            loop, which = shaping_names_of_law[name]
            shaping[loop][which] = rc.typed_value(parameter, 'float')
        elif name in schedule_names:
            key = schedule_names[name]
            lists[key] = _number_list(parameter, key)
        elif name in gains:
            gains[name] = rc.typed_value(parameter, 'float')
            check_gain(name, gains[name])
        elif name in LIMIT_PARAMETERS:
            limits[name] = ranges.check(
                LIMIT_RANGES[name], rc.typed_value(parameter, 'float'), name
            )
        elif name in ('mode', 'scenario'):
            values[name] = rc.typed_value(parameter, 'str')
        elif name in ('control_period', 'state_timeout'):
            values[name] = rc.typed_value(parameter, 'float')
    actuator_limits = ActuatorLimits(
        delta_e=(limits['delta_e_min'], limits['delta_e_max']),
        delta_e_rate=limits['delta_e_rate_max'],
        beta_c=(limits['beta_c_min'], limits['beta_c_max']),
    )
    return dataclasses.replace(
        base,
        gains=Gains(law, **gains),
        limits=actuator_limits,
        schedule_lists=tuple((key, tuple(lists[key])) for key in schedule_keys(law)),
        schedule=schedule_from_lists(lists, law),
        shaping=Shaping({loop: (pair[0], pair[1]) for loop, pair in shaping.items()}),
        **values,
    )


class HsvController(Node):
    """Answers each /hsv/state with /hsv/actuators; setpoints on /hsv/cmd/*."""

    def __init__(self) -> None:
        super().__init__('hsv_controller')
        defaults = ControllerConfig()  # of the law the programs fly, loops.LAW
        law = defaults.gains.law
        for name, unit in law.gain_units.items():
            rc.declare(self, name, defaults.gains[name], f'gain, {unit}')
        for name, (doc, value) in LIMIT_PARAMETERS.items():
            rc.declare(self, name, float(value), doc)
        for name, (shaped, which) in shaping_parameters(law).items():
            what = ('rate limit', 'acceleration limit')[which]
            rc.declare(
                self,
                name,
                defaults.shaping.of(shaped)[which],
                f'reference {what} of {shaped}, {shaping_units(shaped)[which]}'
                + (' (0: unshaped)' if which == 0 else ''),
            )
        rc.declare(self, 'mode', defaults.mode, "'pitch' or 'altitude'")
        rc.declare(self, 'scenario', defaults.scenario, "named setpoint scenario ('' = none)")
        rc.declare(self, 'control_period', defaults.control_period, 'sample period, s')
        rc.declare(self, 'state_timeout', defaults.state_timeout, 'wall s before state is stale')
        for name, key in schedule_parameters(law).items():
            rc.declare(self, name, [], f'gain schedule {key} (docs/scheduling.md); [] = none')
        names = (
            *law.gain_names,
            *LIMIT_PARAMETERS,
            *shaping_parameters(law),
            *schedule_parameters(law),
            'mode',
            'scenario',
            'control_period',
        )
        self.config = config_from_parameters(
            {n: self.get_parameter(n) for n in (*names, 'state_timeout')}, defaults
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)

        # Stamped with the state being answered: in lockstep the node's /clock lags the
        # states it serves on the hot path.
        self.diagnostics = rc.DiagnosticsReporter(
            self, 'control', self._status_stamp, run_status=self._run_status
        )
        self._last_state_stamp: int | None = None
        self._references_changed = False
        self._actuator_pub = self.create_publisher(JointState, rc.TOPIC_ACTUATORS, rc.STREAM_QOS)
        self._matched = rc.MatchedSubscriptions(self._actuator_pub)
        self._trim_input = DrivenInput(
            self, JointState, rc.TOPIC_TRIM, rc.LATCHED_QOS, self._on_trim, self._warn
        )
        self._states = DrivenInput(
            self,
            JointState,
            rc.TOPIC_STATE,
            rc.STREAM_QOS,
            self._take_state,
            self._warn,
            entry=self._on_state,
            raw=True,
        )
        self._state_poller = rc.SubscriptionPoller(self, self._states.subscription)
        self._refused = Tally(self._warn)
        # Rejected setpoints, told as the rejected states are: the first at once, then counts.
        self._refused_setpoints = Tally(self._warn)
        # Setpoints that came before the trim (loop -> value): flown when the trim arrives.
        self._held_setpoints: dict[str, float] = {}
        self._setpoint_topics = {}
        for loop in law.loops:  # one setpoint topic per loop (its definition names it)
            subscription = self.create_subscription(
                Float64,
                loop.topic,
                functools.partial(self._on_setpoint, loop.name),
                rc.COMMAND_QOS,
            )
            self._setpoint_topics[loop.name] = subscription.topic_name
        self._state_topic = self._states.topic_name
        self._trim_topic = self._trim_input.topic_name
        self.controller: Controller | None = None
        self.published = 0
        self.rejections = rs.Rejections()
        self._pending_references: dict[str, float] = {}
        self._last_stamp: int | None = None
        self._last_command: np.ndarray | None = None
        self._scenario_sample = -1
        self._last_state_wall: float | None = None
        self._stale = False
        self._outside_schedule = False
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.1, self._check_stale, clock=steady)
        self.create_timer(1.0, self._heartbeat, clock=steady)
        self.diagnostics.report(rc.OK, 'waiting for /hsv/trim')

    # -- parameters ----------------------------------------------------------------------

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            candidate = config_from_parameters({p.name: p for p in parameters}, self.config)
        except ValueError as exc:
            self.rejections.add(rs.PARAMETERS, str(exc), self._status_seconds())
            self.diagnostics.report(rc.WARN, f'rejected parameter change: {exc}')
            return rc.parameter_result(str(exc))
        old, self.config = self.config, candidate
        if self.controller is not None:
            if candidate.gains != old.gains:
                self.controller.set_gains(candidate.gains)
            if candidate.mode != old.mode:
                self.controller.set_mode(candidate.mode)
            self.controller.limits = candidate.limits
            self.controller.shaping = candidate.shaping
            self.controller.schedule = candidate.schedule
            if candidate.schedule is None and old.schedule is not None:
                self.controller.set_gains(candidate.gains)  # back to the fixed gains
        changed = ', '.join(sorted(p.name for p in parameters))
        self.diagnostics.report(rc.OK, f'parameters set: {changed}')
        return rc.parameter_result()

    # -- topics --------------------------------------------------------------------------

    def _warn(self, text: str) -> None:
        self.diagnostics.report(rc.WARN, text)

    def _on_trim(self, msg: Any) -> None:
        try:
            values = rc.checked_trim(msg)
            controller = Controller(
                values,
                self.config.gains,
                self.config.mode,
                self.config.limits,
                self.config.control_period,
                schedule=self.config.schedule,
                shaping=self.config.shaping,
            )
        except ValueError as exc:
            self.rejections.add(self._trim_topic, str(exc), self._status_seconds())
            self.diagnostics.report(rc.ERROR, f'rejected trim: {exc}')
            return
        self.controller = controller
        for loop, value in self._pending_references.items():
            controller.set_reference(loop, value)
        held, self._held_setpoints = self._held_setpoints, {}
        for loop, value in held.items():
            if self._apply_setpoint(loop, value):
                self._tell(f'setpoint {loop} = {value:g} held until the trim: now applied')
        self._last_stamp = None
        self._last_command = None
        self._scenario_sample = -1
        self._heartbeat()  # tells the launcher at once that the trim has arrived

    def _on_state(self, msg: Any, gid: str) -> None:
        self._state_poller.serve((msg, gid), self._states.take, lambda: self.controller is not None)

    def _take_state(self, data: bytes) -> None:
        if self.controller is None:
            return
        try:
            stamp_ns = rc.received_stamp(data)
            x, x_dot = rc.received_values(data, rc.STATE_LAYOUT)
            implausible = ranges.state_violation(x)
            if implausible:
                raise ValueError(implausible)
        except ValueError as exc:
            self.rejections.add(self._state_topic, str(exc), self._status_seconds())
            self._refused.add(f'rejected state: {exc}')
            return
        self._last_state_wall = time.monotonic()
        self._last_state_stamp = stamp_ns
        if self._stale:
            self._stale = False
            self.controller.freeze_integrators = False
            self.diagnostics.report(rc.OK, 'state resumed; integrators running')
        if stamp_ns != self._last_stamp:
            if self._last_stamp is not None and stamp_ns < self._last_stamp:
                self.controller.reset()  # time went back: the plant was reset
                self._scenario_sample = -1
            self._apply_scenario(stamp_ns * 1e-9)
            self._last_command = self.controller.update(x, x_dot)
            self._last_stamp = stamp_ns
            self._watch_schedule(x)
            if self._references_changed:
                # One status per sample at most (a burst of setpoints is one change), stamped
                # with the state at which the new references took effect.
                self._references_changed = False
                self._heartbeat()
        # A command exists from the first state of a stamp on (reset with the stamp).
        assert self._last_command is not None
        self._actuator_pub.publish(rc.actuator_bytes(stamp_ns, self._last_command))
        self.published += 1

    def _apply_scenario(self, seconds: float) -> None:
        plan = self.config.plan
        if plan is None:
            return
        controller = self.controller
        assert controller is not None  # states are taken only once the trim has arrived
        period = self.config.control_period
        sample = round(seconds / period)
        steps = plan.steps_between(self._scenario_sample, sample, period)
        for step in steps:
            target = controller.trim_reference(step.loop) + step.delta
            controller.set_target(step.loop, target, step.rate)
        self._scenario_sample = sample
        if steps:
            self._references_changed = True

    def _on_setpoint(self, loop: str, msg: Any) -> None:
        if self.controller is None:
            # A client that waited for this subscription and published once must be obeyed:
            # the newest setpoint per loop is held, checked and flown when the trim arrives
            # (said once per loop: a burst before the trim must not flood the log).
            first = loop not in self._held_setpoints
            self._held_setpoints[loop] = msg.data
            if first:
                self._tell(f'setpoint {loop} = {msg.data:g} held until the trim arrives')
            return
        self._apply_setpoint(loop, msg.data)

    def _apply_setpoint(self, loop: str, value: float) -> bool:
        """Take the setpoint ``value`` of ``loop`` if acceptable (True), else count and report
        its rejection (False)."""
        assert self.controller is not None
        try:
            value = check_setpoint(
                loop, value, self.controller.trim_reference(loop), self.controller.law_definition
            )
        except ValueError as exc:
            self.rejections.add(self._setpoint_topics[loop], str(exc), self._status_seconds())
            self._refused_setpoints.add(f'rejected setpoint: {exc}')
            return False
        self.controller.set_reference(loop, value)
        self._pending_references[loop] = value
        self._references_changed = True
        return True

    def _tell(self, text: str) -> None:
        """An event worth a line in the log and on /diagnostics, not a warning."""
        self.get_logger().info(text)
        self.diagnostics.report(rc.OK, text)

    def _watch_schedule(self, x: Sequence[float]) -> None:
        assert self.controller is not None and self.controller.last_update is not None
        clamped = self.controller.last_update.clamped
        if clamped and not self._outside_schedule:
            self._outside_schedule = True
            self.diagnostics.report(
                rc.WARN,
                f'outside the gain schedule in {" and ".join(clamped)} (V {x[0]:.6g} m/s, '
                f'h {x[3]:.6g} m): holding the edge gains',
            )
        elif not clamped and self._outside_schedule:
            self._outside_schedule = False
            self.diagnostics.report(rc.OK, 'back inside the gain schedule')

    # -- health --------------------------------------------------------------------------

    def _check_stale(self) -> None:
        if self._matched.changed():
            self.diagnostics.report(self.diagnostics.level, self.diagnostics.message)
        if self.controller is None or self._last_state_wall is None or self._stale:
            return
        silent = time.monotonic() - self._last_state_wall
        if silent > self.config.state_timeout:
            self._stale = True
            self.controller.freeze_integrators = True
            self.diagnostics.report(
                rc.WARN, f'stale state: no /hsv/state for {silent:.1f} s; integrators frozen'
            )

    def _watches(self) -> tuple[SingleDriver, SingleDriver]:
        return (self._states.watch, self._trim_input.watch)

    def _status_stamp(self) -> Time:
        if self._last_state_stamp is not None:
            return rc.stamp_from_nanoseconds(self._last_state_stamp)
        return self.get_clock().now().to_msg()

    def _status_seconds(self) -> float:
        return rc.stamp_seconds(self._status_stamp())

    def _gains_in_force(self) -> Gains:
        """The gains the law uses now (a schedule moves them with the flight condition)."""
        return self.controller.gains if self.controller is not None else self.config.gains

    def _run_status(self) -> str:
        """The controller's status in the run-status contract (hsv_sim.contract.run_status)."""
        fields = {
            rs.MODE: self.config.mode,
            rs.GAINS: self._gains_in_force().as_dict(),
            rs.SUBSCRIBERS: self._matched.counts,
            rs.WRITERS: rc.writer_gids(self),
            **rs.input_fields(self._watches()),
            **self.rejections.fields(),
        }
        if self.controller is None:
            state, fields[rs.REASON] = rs.WAITING, f'no trim on {self._trim_topic} yet'
        elif self._stale:
            state, fields[rs.REASON] = rs.STALE, f'no state on {self._state_topic}'
        else:
            state = rs.READY
        if self.controller is not None:
            fields[rs.REFERENCES] = dict(self.controller.references)
            fields[rs.FOLLOWING] = list(followed_loops(self.config.mode, self.config.gains.law))
        return rs.encode(self.get_name(), state, self._status_seconds(), **fields)

    def _heartbeat(self) -> None:
        for watch in self._watches():
            watch.watch()
        self._refused.flush()
        self._refused_setpoints.flush()
        values: dict[str, object] = {
            'published /hsv/actuators': self.published,
            'rejected inputs': self.rejections.total,
        }
        values.update(self._gains_in_force().as_dict())
        values['schedule'] = schedule_description(self.config.schedule)
        values['mode'] = self.config.mode
        values['trim received'] = str(self.controller is not None).lower()
        if self.controller is None:
            self.diagnostics.report(rc.OK, 'waiting for /hsv/trim', **values)
            return
        values.update(
            {f'reference {loop}': repr(value) for loop, value in self.controller.references.items()}
        )
        values['following'] = ' '.join(followed_loops(self.config.mode, self.config.gains.law))
        values['integrators frozen'] = str(self.controller.freeze_integrators).lower()
        if self._stale:
            self.diagnostics.report(rc.WARN, 'stale state; integrators frozen', **values)
        else:
            self.diagnostics.report(rc.OK, f'{self.config.mode} mode', **values)


def main(args: list[str] | None = None) -> None:
    rc.run_node(HsvController, args)


if __name__ == '__main__':
    main()
