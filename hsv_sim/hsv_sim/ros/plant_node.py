"""The ``hsv_plant`` node: integrates the nonlinear model and owns simulation time.

Lockstep (default): publish the state at t_k, wait for the /hsv/actuators command stamped t_k,
integrate one control period with it held, publish t_(k+1). Results do not depend on the
machine's speed. Real time: advance on a wall timer at a real-time factor, holding the last
command (zero-order hold).

If the controller falls silent in lockstep, the plant holds the trim command, reports WARN,
and keeps advancing at real-time pace until commands return. A state that leaves the envelope
(or is not finite) is never published: the plant stops with ERROR and the reason.
"""

import dataclasses
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.timer import Timer
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger

from hsv_sim import ranges
from hsv_sim.contract import run_status as rs
from hsv_sim.dynamics import STATE_NAMES, Model
from hsv_sim.plant import Plant
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.input_sources import DrivenInput, Tally
from hsv_sim.trim import TrimError, trim
from hsv_sim.vehicle import THRUST_LAWS, UNCERTAINTY_PARAMETERS, Uncertainty, plant_options

TIME_MODES = ('lockstep', 'realtime')
# Before the first command of a run the state is published again at this wall interval, so
# that a controller which had not yet discovered the plant still gets it.
REPUBLISH_INTERVAL = 0.5  # s


@dataclasses.dataclass(frozen=True)
class PlantConfig:
    """The plant's parameters, validated as a whole."""

    velocity: float = 4500.0
    altitude: float = 33500.0
    variant: str = 'paper'
    thrust_law: str = ''
    time_mode: str = 'lockstep'
    control_period: float = 0.01
    integration_step: float = 0.01
    real_time_factor: float = 1.0
    max_real_time_factor: float = 0.0
    command_timeout: float = 1.0
    duration: float = 0.0
    start_paused: bool = False
    uncertainty: Uncertainty = Uncertainty()

    def __post_init__(self) -> None:
        plant_options(self.variant, self.thrust_law)
        if self.time_mode not in TIME_MODES:
            raise ValueError(f'time_mode must be one of {list(TIME_MODES)}, not {self.time_mode!r}')
        for name, quantity in RANGE_OF.items():
            ranges.check(quantity, getattr(self, name), name)
        for name in UNCERTAINTY_PARAMETERS:
            field = UNCERTAINTY_PARAMETERS[name]
            ranges.check('multiplier', getattr(self.uncertainty, field), name)
        if self.integration_step > self.control_period:
            raise ValueError('integration_step must not exceed control_period')

    def nominal_model(self) -> Model:
        return Model(options=plant_options(self.variant, self.thrust_law))


# The range (hsv_sim.ranges) of each numeric parameter.
RANGE_OF = {
    'velocity': 'speed',
    'altitude': 'altitude',
    'control_period': 'control_period',
    'integration_step': 'integration_step',
    'real_time_factor': 'real_time_factor',
    'max_real_time_factor': 'max_real_time_factor',
    'command_timeout': 'input_timeout',
    'duration': 'run_duration',
}

PARAMETER_DOCS = {
    'velocity': 'trim speed V0, m/s (takes effect at reset)',
    'altitude': 'trim altitude h0, m (takes effect at reset)',
    'variant': "model variant: 'paper' or 'wang-stengel' (at reset)",
    'thrust_law': f"thrust law, one of {', '.join(THRUST_LAWS)}; '' for the variant's own "
    '(at reset)',
    'time_mode': "'lockstep' (wait for each command) or 'realtime' (wall timer, ZOH) (at reset)",
    'control_period': 'simulation time between published states, s (at reset)',
    'integration_step': 'RK4 step, s, at most control_period (at reset)',
    'real_time_factor': 'simulation seconds per wall second in realtime mode',
    'max_real_time_factor': 'lockstep: never run faster than this many times real time '
    '(0 = as fast as the machine allows; a recorder must keep up)',
    'command_timeout': 'wall seconds without a command before lockstep holds the trim command',
    'duration': 'stop advancing at this simulation time, s (0 = unlimited)',
    'start_paused': 'start paused; resume with the pause service (data: false)',
}


class HsvPlant(Node):
    """Integrates the model; publishes /clock, /hsv/state, /hsv/trim and /diagnostics."""

    def __init__(self) -> None:
        super().__init__('hsv_plant')
        defaults = PlantConfig()
        for name, doc in PARAMETER_DOCS.items():
            rc.declare(self, name, getattr(defaults, name), doc)
        for name, field in UNCERTAINTY_PARAMETERS.items():
            rc.declare(self, name, 1.0, f'multiplier on {field} (1 = nominal)')
        self.config = self._config_from({n: self.get_parameter(n) for n in self._known_names()})
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self._copy_to: Callable[[str, bytes], None] | None = None  # see record_streams
        self._clock_pub = self.create_publisher(ClockMsg, rc.TOPIC_CLOCK, rc.STREAM_QOS)
        self._state_pub = self.create_publisher(JointState, rc.TOPIC_STATE, rc.STREAM_QOS)
        self._trim_pub = self.create_publisher(JointState, rc.TOPIC_TRIM, rc.LATCHED_QOS)
        self._matched = rc.MatchedSubscriptions(self._state_pub, self._clock_pub)
        self._actuators = DrivenInput(
            self,
            JointState,
            rc.TOPIC_ACTUATORS,
            rc.STREAM_QOS,
            self._take_actuators,
            self._warn,
            entry=self._on_actuators,
            raw=True,
        )
        self._actuator_poller = rc.SubscriptionPoller(self, self._actuators.subscription)
        self._actuator_topic = self._actuators.topic_name
        self._refused = Tally(self._warn)
        self._clamped = Tally(self._warn)
        self.create_service(Trigger, '~/reset', self._on_reset, qos_profile=rc.SERVICE_QOS)
        self.create_service(SetBool, '~/pause', self._on_pause, qos_profile=rc.SERVICE_QOS)
        self.diagnostics = rc.DiagnosticsReporter(
            self, 'simulation', self._sim_stamp, self._status_values, self._run_status
        )
        self.published = {rc.TOPIC_CLOCK: 0, rc.TOPIC_STATE: 0, rc.TOPIC_TRIM: 0}
        self.rejections = rs.Rejections()
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._step_timer: Timer | None = None
        self.paused = self.config.start_paused
        self._restart()
        self.create_timer(0.05, self._watchdog, clock=self._steady)
        self.create_timer(1.0, self._heartbeat, clock=self._steady)

    # -- configuration -------------------------------------------------------------------

    @staticmethod
    def _known_names() -> set[str]:
        return set(PARAMETER_DOCS) | set(UNCERTAINTY_PARAMETERS)

    def _config_from(
        self, parameters: Mapping[str, Parameter], base: PlantConfig | None = None
    ) -> PlantConfig:
        """A PlantConfig from ROS parameters (ValueError with the reason if any is bad)."""
        base = base or PlantConfig()
        values = {}
        multipliers = dataclasses.asdict(base.uncertainty)
        kinds = {f.name: type(getattr(base, f.name)) for f in dataclasses.fields(PlantConfig)}
        for name, parameter in parameters.items():
            if name in UNCERTAINTY_PARAMETERS:
                multipliers[UNCERTAINTY_PARAMETERS[name]] = rc.typed_value(parameter, 'float')
            elif name in PARAMETER_DOCS:
                expected = {float: 'float', str: 'str', bool: 'bool'}[kinds[name]]
                values[name] = rc.typed_value(parameter, expected)
        return dataclasses.replace(base, uncertainty=Uncertainty(**multipliers), **values)

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        try:
            candidate = self._config_from({p.name: p for p in parameters}, self.config)
            trim(candidate.velocity, candidate.altitude, candidate.nominal_model())
            # Uncertainty and real-time factor act at once; the flight condition at reset.
            model = self._trim.model.with_uncertainty(candidate.uncertainty)
        except (ValueError, TrimError) as exc:
            self.rejections.add(rs.PARAMETERS, str(exc), self.sim_time)
            self.diagnostics.report(rc.WARN, f'rejected parameter change: {exc}')
            return rc.parameter_result(str(exc))
        rate_changed = candidate.real_time_factor != self.config.real_time_factor
        self.config = candidate
        self.plant.model = model
        if rate_changed:
            self._start_step_timer()
        return rc.parameter_result()

    # -- simulation ----------------------------------------------------------------------

    def _restart(self) -> None:
        """Trim at the configured condition and restart time at zero."""
        self._trim = trim(self.config.velocity, self.config.altitude, self.config.nominal_model())
        self.plant = Plant(
            self._trim.model.with_uncertainty(self.config.uncertainty),
            self._trim.x,
            self._trim.u,
            self.config.control_period,
            self.config.integration_step,
        )
        self._realtime_command = self.plant.u  # real time: the newest command, held at a tick
        self.stopped = None  # reason, once the run can not go on
        if self.plant.stop is not None:
            self.stopped = f'the trim is outside the flight envelope: {self.plant.stop.reason}'
        self.finished = False
        self.controller_lost = False
        self._commands_this_run = 0
        self._last_command_wall = 0.0
        self._last_publish_wall = 0.0
        self._pace_origin: tuple[float, float] | None = (
            None  # (wall s, sim s) the lockstep pace counts from
        )
        self._trim_pub.publish(rc.trim_message(0.0, self._trim))
        self.published[rc.TOPIC_TRIM] += 1
        self._publish_clock()
        self._start_step_timer()
        if not (self.paused or self.stopped):
            self._publish_state()
        self.diagnostics.report(rc.ERROR if self.stopped else rc.OK, self._status_text())

    def _start_step_timer(self) -> None:
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None
        if self.config.time_mode == 'realtime':
            wall_period = self.config.control_period / self.config.real_time_factor
            self._step_timer = self.create_timer(
                wall_period, self._realtime_tick, clock=self._steady
            )

    @property
    def sim_time(self) -> float:
        return self.plant.time

    def _sim_stamp(self) -> Time:
        return rc.stamp(self.sim_time)

    def _publish_clock(self) -> None:
        data = rc.clock_bytes(rc.nanoseconds(self.sim_time))
        self._clock_pub.publish(data)
        self.published[rc.TOPIC_CLOCK] += 1
        if self._copy_to is not None:
            self._copy_to(self._clock_pub.topic_name, data)

    def _publish_state(self) -> None:
        plant = self.plant
        stamp_ns = rc.nanoseconds(plant.time)
        data = rc.state_bytes(stamp_ns, plant.x_values, plant.derivative_values)
        self._state_pub.publish(data)
        self.published[rc.TOPIC_STATE] += 1
        if self._copy_to is not None:
            self._copy_to(self._state_pub.topic_name, data)
        self._last_publish_wall = time.monotonic()

    def _can_advance(self) -> bool:
        return not (self.paused or self.stopped or self.finished)

    def _pace(self) -> None:
        """Lockstep with max_real_time_factor: wait until the wall clock allows the next step."""
        limit = self.config.max_real_time_factor
        if self.config.time_mode != 'lockstep' or not limit:
            return
        now = time.monotonic()
        if self._pace_origin is None:
            self._pace_origin = (now, self.sim_time)
        origin_wall, origin_sim = self._pace_origin
        ahead = origin_wall + (self.sim_time + self.plant.period - origin_sim) / limit - now
        if ahead > 0.0:
            time.sleep(ahead)
        elif ahead < -1.0:
            self._pace_origin = None  # far behind (a pause, a lost controller): start afresh

    def _advance(self, u: Sequence[float] | np.ndarray) -> None:
        """Integrate one control period with u held; publish the new state or stop."""
        self._pace()
        stop = self.plant.step(u)
        if stop is not None:
            self.stopped = f'simulation stopped at t = {stop.time:.2f} s: {stop.reason}'
            self.diagnostics.report(rc.ERROR, self.stopped)
            return
        if self.config.duration and self.sim_time >= self.config.duration - 1e-9:
            self.finished = True
        # The state first: the controller answers it while /clock goes out (the controller
        # runs on the state's stamp; recorded messages are logged at their own stamps).
        self._publish_state()
        self._publish_clock()
        if self.finished:
            self.diagnostics.report(rc.OK, self._status_text())

    def record_streams(
        self, copy_to: Callable[[str, bytes], None], idle: Callable[[], bool]
    ) -> None:
        """Hand a copy of each stream message (/clock and /hsv/state published, /hsv/actuators
        taken) to ``copy_to(full topic name, CDR bytes)`` and do ``idle`` (see
        :class:`hsv_sim.ros.runtime.SubscriptionPoller`) while lockstep waits for the
        controller's command: a recorder in the plant's process records the run there."""
        self._copy_to = copy_to
        self._actuators.subscription.copy_to = copy_to
        self._actuator_poller.idle = idle

    def stream_topics(self) -> dict[str, Callable[[], int]]:
        """{full topic name: its matched publishers} of the streams :meth:`record_streams`
        hands over: the plant's own two, and the commands as its subscription matches them."""

        def own() -> int:
            return 1

        return {
            self._clock_pub.topic_name: own,
            self._state_pub.topic_name: own,
            self._actuator_topic: self._actuators.subscription.subscription.get_publisher_count,
        }

    def _on_actuators(self, msg: Any, gid: str) -> None:
        self._actuator_poller.serve((msg, gid), self._actuators.take, self._lockstep_running)

    def _warn(self, text: str) -> None:
        self.diagnostics.report(rc.WARN, text)

    def _lockstep_running(self) -> bool:
        return self.config.time_mode == 'lockstep' and self._can_advance()

    def _refuse_command(self, exc: Exception) -> None:
        self.rejections.add(self._actuator_topic, str(exc), self.sim_time)
        self._refused.add(f'rejected actuator command: {exc}')

    def _take_actuators(self, data: bytes) -> None:
        try:
            answered = rc.received_stamp(data)
        except ValueError as exc:
            self._refuse_command(exc)
            return
        now = rc.nanoseconds(self.sim_time)
        # Lockstep takes only the answer to the current state; real time holds the newest
        # answer to any past state. Anything else answers a run before a reset.
        if answered > now or (self.config.time_mode == 'lockstep' and answered != now):
            return
        try:
            (commanded,) = rc.received_values(data, rc.ACTUATOR_LAYOUT)
            u, clamped = ranges.saturate_command(rc.ACTUATOR_NAMES, commanded)
        except ValueError as exc:
            self._refuse_command(exc)
            return
        if clamped:  # saturated as the actuators would, and said
            self._clamped.add(
                f'actuator command at t = {self.sim_time:.2f} s: {"; ".join(clamped)}'
            )
        self._commands_this_run += 1
        self._last_command_wall = time.monotonic()
        if self.controller_lost:
            self.controller_lost = False
            self.diagnostics.report(rc.OK, 'actuator commands resumed')
        if self.config.time_mode == 'realtime':
            self._realtime_command = u  # held until the next tick
        elif self._can_advance():
            self._advance(u)

    def _realtime_tick(self) -> None:
        if self._can_advance():
            self._advance(self._realtime_command)

    def _watchdog(self) -> None:
        if self._matched.changed():
            self.diagnostics.report(self.diagnostics.level, self.diagnostics.message)
        if self.config.time_mode == 'realtime' and self._can_advance():
            self._watch_realtime_commands()
        if self.config.time_mode != 'lockstep' or not self._can_advance():
            return
        silent = time.monotonic() - self._last_publish_wall
        if self._commands_this_run == 0:
            if silent > REPUBLISH_INTERVAL:
                self._publish_state()
            return
        if not self.controller_lost and silent > self.config.command_timeout:
            self.controller_lost = True
            self.diagnostics.report(
                rc.WARN,
                f'no actuator command for {silent:.1f} s at t = {self.sim_time:.2f} s: '
                'holding the trim command',
            )
        if self.controller_lost and silent >= self.plant.period:
            # Real-time pace while the controller is missing, so the run does not race ahead.
            self._advance(self._trim.u)

    def _watch_realtime_commands(self) -> None:
        """Real time holds the last command; a controller silent for command_timeout (stopped,
        hung) is reported once, WARN, until its commands return."""
        if self._commands_this_run == 0 or self.controller_lost:
            return
        silent = time.monotonic() - self._last_command_wall
        if silent > self.config.command_timeout:
            self.controller_lost = True
            self.diagnostics.report(
                rc.WARN,
                f'no actuator command for {silent:.1f} s at t = {self.sim_time:.2f} s: '
                'holding the last command',
            )

    # -- services and status ---------------------------------------------------------------

    def _on_reset(self, request: Any, response: Any) -> Any:
        try:
            self._restart()
        except TrimError as exc:
            response.success, response.message = False, str(exc)
            return response
        response.success = True
        response.message = (
            f'reset: trimmed at V = {self.config.velocity:g} m/s, h = {self.config.altitude:g} m'
        )
        return response

    def _on_pause(self, request: Any, response: Any) -> Any:
        was_paused = self.paused
        self.paused = bool(request.data)
        self._pace_origin = None
        if was_paused and not self.paused and not (self.stopped or self.finished):
            # /clock of t_k again (a recorder started with the plant may have missed it),
            # then the state of t_k, which the controller now answers.
            self._publish_clock()
            self._publish_state()
        response.success = True
        response.message = 'paused' if self.paused else 'running'
        self.diagnostics.report(self.diagnostics.level, self._status_text())
        return response

    def _status_text(self) -> str:
        if self.stopped:
            return self.stopped
        if self.finished:
            return f'finished at t = {self.sim_time:.2f} s'
        if self.paused:
            return f'paused at t = {self.sim_time:.2f} s'
        return f'running ({self.config.time_mode})'

    def _status_values(self) -> dict[str, object]:
        values = {
            'sim_time': f'{self.sim_time:.6f}',
            'time_mode': self.config.time_mode,
            'paused': str(self.paused).lower(),
            'finished': str(self.finished).lower(),
            'stopped': str(bool(self.stopped)).lower(),
            'controller_lost': str(self.controller_lost).lower(),
            'rejected_commands': self.rejections.counts.get(self._actuator_topic, 0),
            'clamped_commands': self._clamped.count,
            'ignored_commands': self._actuators.watch.ignored.count,
        }
        values.update(
            {f'published {self.resolve_topic_name(t)}': n for t, n in self.published.items()}
        )
        return values

    def _run_state(self) -> str:
        if self.stopped:
            return rs.STOPPED
        if self.finished:
            return rs.FINISHED
        if self.paused:
            return rs.READY if self.plant.step_index == 0 else rs.PAUSED
        return rs.RUNNING

    def _run_status(self) -> str:
        """The plant's status in the run-status contract (hsv_sim.contract.run_status)."""
        state = self._run_state()
        return rs.encode(
            self.get_name(),
            state,
            self.sim_time,
            **{
                rs.REASON: self._status_text() if state in rs.ENDED else None,
                rs.TIME_MODE: self.config.time_mode,
                rs.CONTROLLER_LOST: self.controller_lost,
                rs.VEHICLE: dict(zip(STATE_NAMES, self.plant.x_values, strict=True)),
                rs.SUBSCRIBERS: self._matched.counts,
                rs.WRITERS: rc.writer_gids(self),
                rs.CLAMPED: self._clamped.count,
                **rs.input_fields([self._actuators.watch]),
                **self.rejections.fields(),
            },
        )

    def _heartbeat(self) -> None:
        self._actuators.watch.watch()
        for tally in (self._refused, self._clamped):
            tally.flush()
        level = rc.ERROR if self.stopped else (rc.WARN if self.controller_lost else rc.OK)
        self.diagnostics.report(level, self._status_text())


def main(args: list[str] | None = None) -> None:
    rc.run_node(HsvPlant, args, user_errors=(ValueError, TrimError))


if __name__ == '__main__':
    main()
