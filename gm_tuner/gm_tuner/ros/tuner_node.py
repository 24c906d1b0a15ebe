"""The ``gm_tuner`` node: the tune, schedule and certify services (std_srvs/Trigger).

On a call it linearizes the model at the plant's trim (from the latched /hsv/trim), runs the
guardian-map cascade of the configured preset and regions, and pushes the gains to the
controller with ``set_parameters_atomically``: either every gain is taken or none is. The
answer's ``message`` is JSON: the gains, and per stage the region, the guarded interval of
each gain at each sweep and the closed-loop poles; on failure ``success`` is false and
``message`` holds ``{"error": ...}``.

/gm_tuner/schedule designs a gain schedule with guardian maps (docs/scheduling.md) over the
grid of the parameters ``schedule_speeds`` and ``schedule_altitudes`` ([low, high, step], m/s
and m) from the plant's trim, with the preset ``schedule_preset``, and pushes it to the
controller's ``schedule.*`` parameters atomically; ``message`` is the JSON summary (syntheses,
coverage, breakpoints). A schedule takes minutes on a wide grid (the grid is bounded by the
ranges ``speed``, ``altitude`` and ``grid_product`` of hsv_sim.ranges, checked when the
parameters are set): the call blocks meanwhile, its progress is reported on /diagnostics
(``scheduling: ...``), and /gm_tuner/cancel (std_srvs/Trigger) stops it at its next step:
the schedule call then answers ``{"error": "cancelled ...", "cancelled": true}`` and nothing is
pushed.

/gm_tuner/certify reads the controller's current gains (its get_parameters service) and
answers the robustness certificate of those gains at the plant's trim: for the stability
region (Re s < 0) and the performance region (the tuner's outer region), the exact guarded
interval of each of the nine model multipliers on the nominal-trim linearization
(:mod:`gm_tuner.robust.certificate`), as JSON in ``message`` (non-finite ends as null, with
their reason). Nothing is pushed.
"""

import json
import math
import threading
import time
from typing import Any

from hsv_controller.controller import ActuatorLimits
from hsv_controller.gains import Gains
from hsv_controller.ros.controller_node import schedule_messages
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.ros import runtime as rc
from hsv_sim.ros.input_sources import DrivenInput
from hsv_sim.trim import TrimError, trim
from hsv_sim.trim_map import check_grid, grid_axis, trim_map
from hsv_sim.vehicle import model_options
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import InvalidServiceNameException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from gm_tuner.presets import PRESETS, preset
from gm_tuner.region import parse_region
from gm_tuner.robust.multipliers import FlightCondition

# The cascade, the certificate and the scheduler (and the scipy.linalg, scipy.interpolate
# they need) are imported by the service that runs them, not at start: the node starts in
# every run of the graph, and those imports cost more CPU than the rest of its start-up.
from hsv_controller import loops
from hsv_sim import ranges

PUSH_TIMEOUT = 10.0  # s
# Executor threads: a computation, its client's answer, and refusals of calls meanwhile.
SERVICE_THREADS = 4
# The controller's default elevator range (hsv_controller.controller.ActuatorLimits).
ELEVATOR_LIMITS = ActuatorLimits().delta_e
TRIM_WAIT = 10.0  # s a call waits for the latched trim (a tuner started with the plant)
# Wall seconds between two turns of the executor: the tuner serves calls, it does not follow
# the /clock of a lockstep run tick by tick (see runtime.run_node).
TURN_PERIOD = 0.005


def _triple(parameter):
    values = list(parameter.value) if hasattr(parameter.value, '__len__') else []
    if isinstance(parameter.value, str) or len(values) != 3:
        raise ValueError(f'{parameter.name} must be [low, high, step], not {parameter.value!r}')
    return tuple(float(v) for v in values)


class ScheduleCancelled(RuntimeError):
    """The running schedule was cancelled (~/cancel)."""


class GmTuner(Node):
    """Serves ~/tune; pushes gains to the controller of its namespace."""

    def __init__(self) -> None:
        super().__init__('gm_tuner')
        rc.declare(self, 'preset', 'paper', f'tuning preset: {", ".join(sorted(PRESETS))}')
        rc.declare(self, 'variant', 'paper', 'model variant used to linearize at the trim')
        rc.declare(self, 'controller', 'hsv_controller', 'node that receives the gains')
        for stage in loops.LAW.stage_names:  # the law the programs fly
            rc.declare(
                self,
                f'region_{stage}',
                '',
                "target region, e.g. 'alpha=-1, xi=0.35, omega=10' ('' = the preset's)",
            )
        rc.declare(self, 'schedule_preset', 'cascade-integral', "preset of the schedule's designs")
        rc.declare(self, 'schedule_speeds', [4000.0, 5000.0, 500.0], 'schedule grid V, m/s')
        rc.declare(self, 'schedule_altitudes', [33000.0, 34000.0, 1000.0], 'schedule grid h, m')
        rc.declare(self, 'schedule_rounds', 1, 'refinement rounds of the schedule check')
        rc.declare(self, 'schedule_mesh_rounds', 0, 'rounds of local refinement (mesh nodes)')
        self._settings = self._read_settings({})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.diagnostics = rc.DiagnosticsReporter(self, 'tuning')
        self._trim: dict[str, float] | None = None
        self._trim_received = threading.Event()
        self._lock = threading.Lock()
        self._trim_input = DrivenInput(
            self,
            JointState,
            rc.TOPIC_TRIM,
            rc.LATCHED_QOS,
            self._on_trim,
            lambda text: self.diagnostics.report(rc.WARN, text),
        )
        self.create_timer(1.0, self._trim_input.watch.watch)
        self._client_group = ReentrantCallbackGroup()
        self._connect(self._settings['controller'])
        # One computation at a time (tune or certify; a schedule beside them): a call that
        # comes meanwhile is answered at once, refused as busy, by another executor thread,
        # while one more serves the clients of the running computation.
        services = ReentrantCallbackGroup()
        design, schedule = threading.Lock(), threading.Lock()
        for name, handler, lock in (
            ('tune', self._on_tune, design),
            ('certify', self._on_certify, design),
            ('schedule', self._on_schedule, schedule),
        ):
            self.create_service(
                Trigger,
                f'~/{name}',
                self._one_at_a_time(name, handler, lock),
                qos_profile=rc.SERVICE_QOS,
                callback_group=services,
            )
        # Set by ~/cancel: the running schedule stops at its next progress step.
        self._cancel = threading.Event()
        self.create_service(
            Trigger,
            '~/cancel',
            self._on_cancel,
            qos_profile=rc.SERVICE_QOS,
            callback_group=services,
        )
        self._scheduling = schedule
        self.diagnostics.report(rc.OK, 'ready; waiting for /hsv/trim')

    def _read_settings(self, changes):
        """Validated settings from the current parameters overlaid with ``changes``."""
        names = [
            'preset',
            'variant',
            'controller',
            *(f'region_{s}' for s in loops.LAW.stage_names),
        ]
        values = {}
        for name in names:
            parameter = changes.get(name) or self.get_parameter(name)
            values[name] = rc.typed_value(parameter, 'str')
        chosen = preset(values['preset'])
        model_options(values['variant'])
        regions = {}
        for stage in loops.LAW.stage_names:
            text = values[f'region_{stage}']
            if text.strip():  # '' keeps the preset's region
                regions[stage] = parse_region(text, where=f'region_{stage}')
        values['plan'] = chosen.with_regions(regions) if regions else chosen
        values['schedule_preset'] = preset(
            rc.typed_value(
                changes.get('schedule_preset') or self.get_parameter('schedule_preset'), 'str'
            )
        )
        for name, unit, quantity in (
            ('schedule_speeds', 'm/s', 'speed'),
            ('schedule_altitudes', 'm', 'altitude'),
        ):
            parameter = changes.get(name) or self.get_parameter(name)
            values[name] = grid_axis(*_triple(parameter), name=name, unit=unit, quantity=quantity)
        check_grid(
            values['schedule_speeds'],
            values['schedule_altitudes'],
            ('schedule_speeds', 'schedule_altitudes'),
        )
        rounds = (changes.get('schedule_rounds') or self.get_parameter('schedule_rounds')).value
        values['schedule_rounds'] = ranges.check('refinement_rounds', rounds, 'schedule_rounds')
        mesh_rounds = (
            changes.get('schedule_mesh_rounds') or self.get_parameter('schedule_mesh_rounds')
        ).value
        values['schedule_mesh_rounds'] = ranges.check(
            'mesh_rounds', mesh_rounds, 'schedule_mesh_rounds'
        )
        return values

    def _connect(self, controller: str) -> None:
        """The clients of the controller node's parameter services (the gains go there)."""
        for client in (getattr(self, '_push_client', None), getattr(self, '_get_client', None)):
            if client is not None:
                self.destroy_client(client)
        self._push_client = self.create_client(
            SetParametersAtomically,
            f'{controller}/set_parameters_atomically',
            callback_group=self._client_group,
        )
        self._get_client = self.create_client(
            GetParameters, f'{controller}/get_parameters', callback_group=self._client_group
        )

    def _on_set_parameters(self, parameters):
        try:
            settings = self._read_settings({p.name: p for p in parameters})
        except ValueError as exc:
            self.diagnostics.report(rc.WARN, f'rejected parameter change: {exc}')
            return rc.parameter_result(str(exc))
        if settings['controller'] != self._settings['controller']:
            try:
                self._connect(settings['controller'])
            except InvalidServiceNameException:
                reason = f'controller {settings["controller"]!r} is not a valid node name'
                self.diagnostics.report(rc.WARN, f'rejected parameter change: {reason}')
                return rc.parameter_result(reason)
        self._settings = settings
        return rc.parameter_result()

    def _on_trim(self, msg: Any) -> None:
        try:
            values = rc.checked_trim(msg)
        except ValueError as exc:
            self.diagnostics.report(rc.WARN, f'rejected trim: {exc}')
            return
        with self._lock:
            self._trim = values
        self._trim_received.set()
        self.diagnostics.report(
            rc.OK, f'trim received (V {values["V"]:g} m/s, h {values["h"]:g} m)'
        )

    def _one_at_a_time(self, name, handler, lock):
        """``handler``, or at once an answer 'busy' while another call holds ``lock``."""
        running: dict[str, str] = {}

        def serve(request, response):
            if not lock.acquire(blocking=False):
                response.success = False
                response.message = json.dumps(
                    {
                        'error': f'busy: {running.get("name", "a call")} is running; try again',
                        'busy': True,
                    }
                )
                return response
            try:
                running['name'] = f'{name} (since {time.strftime("%H:%M:%S")})'
                return handler(request, response)
            finally:
                lock.release()

        return serve

    def _on_tune(self, request, response):
        return self._answer(
            response,
            self._tune_and_push,
            'tuning',
            'tuned; gains pushed',
            values=lambda report: report['gains'],
        )

    def _on_certify(self, request, response):
        return self._answer(
            response,
            self._certify,
            'certificate',
            "certified the controller's gains",
            strict_json=True,
        )

    def _answer(self, response, compute, activity, done, values=None, strict_json=False):
        """``response`` answered with the JSON report of ``compute()``, reported on
        /diagnostics (OK ``done``, or ``done(report)`` if callable, with ``values(report)``),
        or with the error of a failed computation (ERROR ``ACTIVITY failed: reason``), or of
        one cancelled by ~/cancel (WARN, 'cancelled': true in the answer). strict_json: every
        non-finite float of the report sent as null (a certificate's unbounded ends)."""
        try:
            report = compute()
        except ScheduleCancelled as exc:
            self.diagnostics.report(rc.WARN, f'{activity} {exc}')
            response.success = False
            response.message = json.dumps({'error': str(exc), 'cancelled': True})
            return response
        except (ValueError, TrimError, RuntimeError) as exc:
            self.diagnostics.report(rc.ERROR, f'{activity} failed: {exc}')
            response.success = False
            response.message = json.dumps({'error': str(exc)})
            return response
        summary = done(report) if callable(done) else done
        self.diagnostics.report(rc.OK, summary, **(values(report) if values else {}))
        response.success = True
        if strict_json:
            # Imported here, with the certificate that needs it (the node's start-up is lean).
            from gm_tuner.robust.certificate import json_safe

            response.message = json.dumps(json_safe(report), allow_nan=False)
        else:
            response.message = json.dumps(report)
        return response

    def _certify(self):
        from gm_tuner.robust.certificate import gains_certificate

        settings = self._settings
        point = self._plant_trim(settings)
        model = Model(options=model_options(settings['variant']))
        gains = self._controller_gains()
        condition = FlightCondition(point.speed, point.altitude)
        report = gains_certificate(gains, condition=condition, model=model)
        report['controller'] = settings['controller']
        return report

    def _controller_gains(self):
        if not self._get_client.wait_for_service(timeout_sec=PUSH_TIMEOUT):
            raise RuntimeError(f'controller service {self._get_client.srv_name} not available')
        done = threading.Event()
        names = loops.LAW.gain_names
        future = self._get_client.call_async(GetParameters.Request(names=list(names)))
        future.add_done_callback(lambda _future: done.set())
        if not done.wait(PUSH_TIMEOUT):
            raise RuntimeError('the controller did not answer get_parameters')
        values = future.result().values
        if len(values) != len(names) or any(
            v.type != ParameterType.PARAMETER_DOUBLE for v in values
        ):
            raise RuntimeError(f'the controller does not hold the {len(names)} gains as doubles')
        return Gains(loops.LAW, **{n: v.double_value for n, v in zip(names, values, strict=True)})

    def _on_cancel(self, request, response):
        """Cancel the running schedule (if any) at its next step."""
        if not self._scheduling.locked():
            response.success = False
            response.message = 'no schedule is running'
            return response
        self._cancel.set()
        self.diagnostics.report(rc.WARN, 'scheduling: cancel requested')
        response.success = True
        response.message = 'the running schedule stops at its next step'
        return response

    def _schedule_progress(self, message):
        """Report a step of the schedule on /diagnostics; raise ScheduleCancelled if
        ~/cancel was called."""
        if self._cancel.is_set():
            raise ScheduleCancelled(f'cancelled by {self.get_name()}/cancel at: {message}')
        self.diagnostics.report(rc.OK, f'scheduling: {message}')

    def _on_schedule(self, request, response):
        self._cancel.clear()
        return self._answer(
            response,
            self._schedule_and_push,
            'scheduling',
            lambda report: (
                f'schedule pushed: {report["syntheses"]} syntheses, '
                f'coverage {report["coverage"]:.3f}'
            ),
        )

    def _schedule_and_push(self):
        from gm_tuner.scheduling import design_schedule

        settings = self._settings
        point = self._plant_trim(settings)
        model = Model(options=model_options(settings['variant']))
        speeds, altitudes = settings['schedule_speeds'], settings['schedule_altitudes']
        self._schedule_progress(f'trim map of {speeds.size} x {altitudes.size} points')
        envelope = trim_map(
            speeds, altitudes, ELEVATOR_LIMITS, model, progress=self._schedule_progress
        )
        result = design_schedule(
            envelope,
            settings['schedule_preset'],
            (point.speed, point.altitude),
            model=model,
            rounds=settings['schedule_rounds'],
            progress=self._schedule_progress,
            mesh_rounds=settings['schedule_mesh_rounds'],
        )
        self._schedule_progress('pushing the schedule')
        self._push(schedule_messages(result.schedule))
        report = result.as_dict()
        summary = {
            key: report[key]
            for key in (
                'syntheses',
                'failed_syntheses',
                'coverage',
                'breakpoints',
                'check_grid',
                'mesh_nodes',
            )
        }
        summary['pushed_to'] = settings['controller']
        return summary

    def _plant_trim(self, settings):
        """The trim of the plant's flight condition (from /hsv/trim), checked against ours."""
        # The trim subscription runs in the other executor thread, so waiting here is safe.
        self._trim_received.wait(TRIM_WAIT)
        with self._lock:
            trim_values = self._trim
        if trim_values is None:
            raise RuntimeError('no trim received on /hsv/trim yet (is hsv_plant running?)')
        model = Model(options=model_options(settings['variant']))
        point = trim(trim_values['V'], trim_values['h'], model)
        if not math.isclose(point.alpha, trim_values['alpha'], abs_tol=1e-9):
            raise RuntimeError(
                f'the plant trims at alpha {trim_values["alpha"]:.9f} rad but variant '
                f'{settings["variant"]!r} at {point.alpha:.9f} rad: set the tuner variant'
            )
        return point

    def _tune_and_push(self):
        from gm_tuner.cascade import run_cascade

        settings = self._settings
        point = self._plant_trim(settings)
        result = run_cascade(settings['plan'], linearize(point))
        report = result.as_dict()
        self._push(
            [
                Parameter(
                    name=name,
                    value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value),
                )
                for name, value in result.gains.as_dict().items()
            ]
        )
        report['pushed_to'] = settings['controller']
        return report

    def _push(self, parameters):
        """Set ``parameters`` (rcl_interfaces Parameter list) on the controller atomically."""
        if not self._push_client.wait_for_service(timeout_sec=PUSH_TIMEOUT):
            raise RuntimeError(f'controller service {self._push_client.srv_name} not available')
        request = SetParametersAtomically.Request()
        request.parameters = parameters
        done = threading.Event()
        future = self._push_client.call_async(request)
        future.add_done_callback(lambda _future: done.set())
        if not done.wait(PUSH_TIMEOUT):
            raise RuntimeError('the controller did not answer set_parameters_atomically')
        result = future.result().result
        if not result.successful:
            raise RuntimeError(f'the controller rejected the parameters: {result.reason}')


def main(args: list[str] | None = None) -> None:
    # Threads: the tune service waits for the controller's answer to the gain push, and
    # calls meanwhile are refused as busy.
    rc.run_node(
        GmTuner,
        args,
        executor_class=lambda: MultiThreadedExecutor(num_threads=SERVICE_THREADS),
        turn_period=TURN_PERIOD,
    )


if __name__ == '__main__':
    main()
