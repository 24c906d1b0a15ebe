"""Run the node graph once: start, (tune), run, stop, and collect the trajectory.

Used by ``hsv up`` and the main job (``hsv demo``). The plant starts paused so that every
subscriber (controller, recorder, this launcher) is connected, and the gains are tuned,
before the first state is published; the run is then identical to the offline simulation.
"""

import dataclasses
import json
import pathlib
import secrets
import shutil
import sys
import tempfile
import time
from typing import Any

import numpy as np
import yaml
from hsv_controller.controller import Controller
from hsv_controller.gains import Gains
from hsv_controller.scenarios import scenario as named_scenario
from hsv_controller.simulation import SimulationResult, Stop
from hsv_sim.contract import run_status as rs
from hsv_sim.ros import runtime as rc
from hsv_sim.vehicle import Uncertainty
from std_srvs.srv import SetBool, Trigger

from hsv_bringup.ros import config_files, domains, exposure, stopping
from hsv_bringup.ros.domains import DomainClaim
from hsv_bringup.ros.launcher import (
    LaunchError,
    NodeProcess,
    RosSession,
    Supervisor,
    child_environment,
    executable,
    ignored_text,
    ros_arguments,
    stop_processes,
)
from hsv_controller import loops

READY_TIMEOUT = 60.0  # s, for the nodes to come up and discover each other
RECORDED_STREAMS = (rc.TOPIC_CLOCK, rc.TOPIC_STATE, rc.TOPIC_TRIM, rc.TOPIC_ACTUATORS)
TUNE_TIMEOUT = 300.0  # s
# A recorded run's plant and recorder share one process (hsv_sim.ros.recording_plant): the plant
# hands its streams to the recorder, which writes them while the plant waits for each command;
# no second process takes a share of the cores for each message, so a lockstep run is
# recorded whole at full speed (no pace cap).
RECORDING_PLANT = 'hsv_recording_plant'


@dataclasses.dataclass
class RunConfig:
    """What ``hsv up`` was asked for."""

    time_mode: str = 'lockstep'
    real_time_factor: float = 1.0
    scenario: str = ''
    duration: float = 0.0  # s; 0: the scenario's, or until Ctrl-C
    tune: bool = False
    gains_file: str = ''
    schedule_file: str = ''  # the controller's gain schedule (parameter file)
    record: str = ''  # bag directory
    # The recorder in a process of its own (hsv_recorder, as the launch file and the containers
    # run it) instead of the plant's (hsv_recording_plant).
    recorder_apart: bool = False
    velocity: float = 4500.0
    altitude: float = 33500.0
    variant: str = 'paper'
    # The plant's thrust law (hsv_sim.vehicle.THRUST_LAWS); '': the scenario's, else the
    # variant's own.
    thrust_law: str = ''
    uncertainty: Uncertainty = dataclasses.field(default_factory=Uncertainty)
    log_dir: str = ''
    quiet: bool = False
    # Keep every state and command in the launcher (the trajectory and the metrics of the
    # outcome); off, the launcher watches /diagnostics only and the outcome has no trajectory.
    collect: bool = True
    # Lockstep pace cap, x real time (0 or None: none).
    max_real_time_factor: float | None = None
    # Start gm_tuner even without tuning first (its service is called during the run).
    with_tuner: bool = False
    # Serve the run on a Foxglove WebSocket (the hsv_foxglove node) at this address and port.
    foxglove: bool = False
    foxglove_address: str = '127.0.0.1'
    foxglove_port: int = 8765
    # The vehicle's ROS namespace ('/a'; '' for none): its nodes, topics and services.
    namespace: str = ''
    # The ROS domain: None for ROS_DOMAIN_ID's, an id, or 'auto' (see hsv_bringup.ros.domains).
    domain: int | str | None = None


@dataclasses.dataclass
class RunOutcome:
    completed: bool
    reason: str
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    trim: dict
    gains: Gains | None
    tune_report: dict | None
    exit_codes: dict
    log_dir: pathlib.Path
    run_seconds: float  # wall time from the start of the simulation to its end
    # Messages ignored as not from the run's own nodes: {what: count} (Supervisor.ignored).
    ignored: dict = dataclasses.field(default_factory=dict)


def _say(config: RunConfig, text: str) -> None:
    if not config.quiet:
        print(text, file=sys.stderr, flush=True)


def node_processes(config: RunConfig, log_dir: pathlib.Path) -> tuple[list[NodeProcess], float]:
    """The NodeProcess list of the graph ``config`` asks for."""
    plan = named_scenario(config.scenario) if config.scenario else None
    duration = config.duration or (plan.duration if plan else 0.0)
    # A maneuver starts from its own trim.
    velocity, altitude = plan.start if plan and plan.start else (config.velocity, config.altitude)
    plant_parameters = {
        'time_mode': config.time_mode,
        'real_time_factor': float(config.real_time_factor),
        'max_real_time_factor': float(config.max_real_time_factor or 0.0),
        'duration': float(duration),
        'start_paused': True,
        'velocity': float(velocity),
        'altitude': float(altitude),
        'variant': config.variant,
    }
    # A maneuver flies on its own plant (set only when named: '' is the node's default).
    thrust_law = config.thrust_law or (plan.thrust if plan else '')
    if thrust_law:
        plant_parameters['thrust_law'] = thrust_law
    for field in dataclasses.fields(Uncertainty):
        plant_parameters[f'{field.name}_scale'] = float(getattr(config.uncertainty, field.name))
    controller_parameters: dict[str, object] = {'use_sim_time': True}
    if plan:
        # The name, or the maneuver file's path: the node reads the same scenario.
        controller_parameters.update(scenario=config.scenario, mode=plan.mode)
    graph = [('hsv_plant', plant_parameters), ('hsv_controller', controller_parameters)]
    if config.tune or config.with_tuner:
        graph.append(('gm_tuner', {'use_sim_time': True}))
    if config.record:
        recorder = {'use_sim_time': True, 'output': config.record}
        graph.append(('hsv_recorder', {**recorder, 'setpoints': list(loops.LAW.setpoint_names)}))
    if config.foxglove:
        bridge = {'address': config.foxglove_address, 'port': int(config.foxglove_port)}
        graph.append(('hsv_foxglove', bridge))
    nodes = []
    for name, parameters in graph:
        composed = config.record and not config.recorder_apart
        if name == 'hsv_recorder' and composed:
            continue  # in the plant's process
        files = _node_files(config, name, log_dir)
        if name == 'hsv_plant' and composed:
            # One process, two nodes: each node's overrides in a file keyed by its name (a -p
            # would set a parameter of that name in both).
            files += _node_files(config, 'hsv_recorder', log_dir)
            # The recorder logs at the times of the recorded /clock: a time source of its own
            # would only add a reader of every tick to the plant's publishing.
            recorder = {**dict(graph)['hsv_recorder'], 'use_sim_time': False}
            both = {'hsv_plant': parameters, 'hsv_recorder': recorder}
            files.append(_overrides_file(config.namespace, both, log_dir))
            command = [executable(RECORDING_PLANT), *ros_arguments(None, files, config.namespace)]
        else:
            command = [executable(name), *ros_arguments(parameters, files, config.namespace)]
        nodes.append(NodeProcess(name, command, log_dir / f'{name}.log'))
    return nodes, duration


def _node_files(config, name, log_dir):
    """The shared parameter files of hsv_bringup (the ones the container and the launch file
    use), then this run's own files, for node ``name`` (in the run's namespace)."""
    files = config_files.params_files(name)
    if name == 'hsv_controller' and config.gains_file:
        files.append(config.gains_file)
    if name == 'hsv_controller' and config.schedule_file:
        files.append(config.schedule_file)
    return [config_files.in_namespace(f, name, config.namespace, log_dir / 'params') for f in files]


def _overrides_file(namespace, parameters, log_dir):
    """A parameter file of ``{node: {parameter: value}}``, keyed by the nodes' full names."""
    directory = log_dir / 'params'
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f'overrides.{len(list(directory.iterdir()))}.yaml'
    document = {
        f'{namespace}/{node}': {'ros__parameters': values} for node, values in parameters.items()
    }
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def _wait_until(predicate, timeout, what, nodes, supervisor):
    deadline = time.monotonic() + timeout
    while not predicate():
        if supervisor.failure:
            raise LaunchError(f'{supervisor.failure} while {what}')
        dead = [node for node in nodes if not node.alive()]
        if dead:
            node = dead[0]
            raise LaunchError(
                f'{node.name} exited (code {node.process.returncode}) while {what}:\n{node.tail()}'
            )
        if time.monotonic() > deadline:
            raise LaunchError(f'timed out after {timeout:g} s {what}')
        time.sleep(0.05)


def _call(client, request, timeout, what):
    if not client.wait_for_service(timeout_sec=timeout):
        raise LaunchError(f'{what}: service {client.srv_name} is not available')
    future = client.call_async(request)
    deadline = time.monotonic() + timeout
    while not future.done():
        if time.monotonic() > deadline:
            raise LaunchError(f'{what}: no answer from {client.srv_name} in {timeout:g} s')
        time.sleep(0.01)
    return future.result()


def _format_status(name: str, level: Any, message: str | None) -> str:
    return f'[{rc.level_name(level):5s}] {name}: {message}'


def run_graph(config: RunConfig, claim: DomainClaim | None = None) -> 'RunOutcome':
    """Start the graph, run it to the end (or Ctrl-C), stop it; returns a RunOutcome.

    claim: the run's domain (:func:`hsv_bringup.ros.domains.claim`, released at the end); None
    claims ``config.domain`` first (:class:`hsv_bringup.ros.domains.DomainInUse` if another run
    uses it).
    """
    if claim is None:
        claim = domains.claim(config.domain, config.namespace)
        moved = claim.line('hsv')
        if moved:
            _say(config, moved)
    try:
        return _run_graph(config)
    finally:
        claim.release()


def _run_graph(config):
    temporary = not config.log_dir  # removed at the end, unless the run failed
    log_dir = pathlib.Path(config.log_dir or tempfile.mkdtemp(prefix='hsv_up_'))
    _say(config, exposure.local_by_default())
    nodes, duration = node_processes(config, log_dir)
    reason, completed, tune_report = 'interrupted', False, None
    stopped_by_user = False
    run_started = run_ended = time.monotonic()
    # The run's nodes carry it; the Supervisor takes nothing from nodes without it.
    run_id = secrets.token_hex(8)
    session = RosSession(config.collect, config.namespace, run_id)
    supervisor = session.node
    try:
        for node in nodes:
            node.start(child_environment(run_id))
        kept = ', removed at exit' if temporary else ''
        # The programs, by name (hsv_recording_plant: the plant and the recorder).
        started = ', '.join(pathlib.Path(n.command[0]).name for n in nodes)
        _say(config, f'started {started} (logs in {log_dir}{kept})')
        # Readers besides the controller (state) and the plant (commands); a recorder in the
        # plant's process takes the streams from the plant, not from DDS.
        recorder_reads = bool(config.record and config.recorder_apart)
        watchers = (1 if config.collect else 0) + (1 if recorder_reads else 0)
        _wait_until(
            lambda: (
                # As the publishers see it: matched with every reader, so nothing is lost.
                matched_readers(supervisor, 'hsv_plant', rc.TOPIC_STATE, 1 + watchers)
                and matched_readers(supervisor, 'hsv_plant', rc.TOPIC_CLOCK, 1 + recorder_reads)
                and matched_readers(supervisor, 'hsv_controller', rc.TOPIC_ACTUATORS, 1 + watchers)
                and supervisor.trim is not None
                and _controller_has_trim(supervisor)
                # Seen in the graph is not yet matched: the recorder says when it is, the
                # launcher's own streams know.
                and (not config.record or _recorder_matched(supervisor))
                and (not config.collect or supervisor.streams_matched())
                and supervisor.owners_known()
                and (not config.foxglove or _foxglove_reaches(supervisor, nodes))
            ),
            READY_TIMEOUT,
            'waiting for the nodes to connect',
            nodes,
            supervisor,
        )
        if config.foxglove:
            _say(config, f'Foxglove: open a connection to {_foxglove_url(supervisor)}')
        if config.tune:
            _say(config, 'tuning with the guardian-map service /gm_tuner/tune ...')
            answer = _call(supervisor.tune_client, Trigger.Request(), TUNE_TIMEOUT, 'tuning')
            tune_report = _parse_json(answer.message)
            if not answer.success:
                raise LaunchError(f'tuning failed: {tune_report.get("error", answer.message)}')
            _say(config, 'tuned; gains pushed to hsv_controller')
        _call(supervisor.pause_client, SetBool.Request(data=False), READY_TIMEOUT, 'starting')
        _say(config, f'running ({config.time_mode}' + (f', {duration:g} s)' if duration else ')'))
        run_started = time.monotonic()
        completed, reason = _supervise(config, supervisor, nodes)
        run_ended = supervisor.finished_at or time.monotonic()
    except stopping.Stopped as exc:
        reason, stopped_by_user = f'stopped by {exc.name}', True
    except KeyboardInterrupt:
        reason, stopped_by_user = 'interrupted by the user', True
    finally:
        with stopping.deferred():
            t, x, u = supervisor.trajectory()
            ignored = supervisor.ignored()
            if ignored:
                _say(config, _format_status('hsv_launcher', rc.WARN, ignored_text(ignored)))
            trim: dict[str, float] = dict(supervisor.trim or {})
            gains = _controller_gains(supervisor)
            session.close()
            exit_codes = stop_processes(nodes)
            if temporary and (completed or stopped_by_user):
                shutil.rmtree(log_dir, ignore_errors=True)
            elif temporary:
                reason = f'{reason}\n(node logs kept in {log_dir})'
    return RunOutcome(
        completed=completed,
        reason=reason,
        t=np.array(t),
        x=np.array(x).reshape(-1, 7),
        u=np.array([c if c is not None else [np.nan, np.nan] for c in u]).reshape(-1, 2),
        trim=trim,
        gains=gains,
        tune_report=tune_report,
        exit_codes=exit_codes,
        log_dir=log_dir,
        run_seconds=run_ended - run_started,
        ignored=ignored,
    )


def matched_readers(supervisor: Supervisor, node: str, topic: str, readers: int) -> bool:
    """``node``'s run status says its publisher of ``topic`` has matched ``readers``."""
    topics = [supervisor.resolve_topic_name(topic)]
    return rs.all_matched(supervisor.run_status(node), rs.SUBSCRIBERS, topics, readers)


def _controller_has_trim(supervisor):
    status = supervisor.run_status('hsv_controller')
    return status is not None and status[rs.STATE] != rs.WAITING


def _recorder_matched(supervisor):
    """The recorder has matched the publishers of the run's streams (else it loses the
    first messages of the run)."""
    streams = [supervisor.resolve_topic_name(topic) for topic in RECORDED_STREAMS]
    return rs.all_matched(supervisor.run_status('hsv_recorder'), rs.PUBLISHERS, streams)


def _foxglove_url(supervisor):
    """The WebSocket address hsv_foxglove reports once it serves, else None."""
    values = supervisor.status_values('hsv_foxglove')
    return None if values is None else values.get('url')


def _foxglove_reaches(supervisor, nodes):
    """hsv_foxglove serves, and reaches the parameter services of every node of the run it
    serves (a client that lists the parameters at once would miss the others')."""
    values = supervisor.status_values('hsv_foxglove')
    if values is None or values.get('url') is None:
        return False
    started = {node.name for node in nodes}
    served = set(values.get('parameter nodes', '').split()) & started
    return served <= set(values.get('parameter nodes reached', '').split())


def _controller_gains(supervisor):
    status = supervisor.run_status('hsv_controller')
    try:
        law = loops.LAW  # the law the programs fly
        return Gains(law, **{name: float(status[rs.GAINS][name]) for name in law.gain_names})
    except (KeyError, TypeError, ValueError):
        return None


def _parse_json(text):
    try:
        value = json.loads(text)
    except ValueError:
        return {'message': text}
    return value if isinstance(value, dict) else {'message': text}


def _supervise(config, supervisor, nodes):
    """Print health and progress until the plant finishes or stops, or a node dies."""
    last_progress = 0.0
    last_ignored: dict[str, int] = {}
    while True:
        for change in supervisor.take_changes():
            _say(config, _format_status(*change))
        if supervisor.failure:
            return False, supervisor.failure
        dead = [node for node in nodes if not node.alive()]
        if dead:
            node = dead[0]
            return False, f'{node.name} exited (code {node.process.returncode}):\n{node.tail()}'
        status = supervisor.plant_status()
        if status is not None:
            if status[rs.STATE] == rs.STOPPED:
                return False, status[rs.REASON]
            if status[rs.STATE] == rs.FINISHED:
                # The last state is published before the finished status: wait for it.
                time.sleep(0.2)
                return True, status[rs.REASON]
        now = time.monotonic()
        if now - last_progress > 2.0:
            last_progress = now
            ignored = supervisor.ignored()
            if ignored != last_ignored:
                last_ignored = ignored
                _say(config, _format_status('hsv_launcher', rc.WARN, ignored_text(ignored)))
            line = progress_text(supervisor, status)
            if line:
                _say(config, line)
        time.sleep(0.05)


def progress_text(supervisor: Supervisor, plant_status: dict[str, Any] | None) -> str | None:
    """The progress line: simulation time, h, V and theta, and the setpoints in force; from
    the newest state collected, else from the plant's run status (its vehicle at that time:
    no reader is added to the streams of a run that collects nothing). None before either."""
    latest = supervisor.latest_state()
    if latest is not None:
        t, vehicle = latest[0] * 1e-9, dict(zip(rc.STATE_NAMES, latest[1], strict=False))
    elif plant_status is not None:
        t, vehicle = plant_status[rs.SIM_TIME], plant_status.get(rs.VEHICLE) or {}
    else:
        return None
    line = f't = {t:8.2f} s'
    if all(isinstance(vehicle.get(name), (int, float)) for name in ('h', 'V', 'theta')):
        line += (
            f'  h = {vehicle["h"]:10.2f} m  V = {vehicle["V"]:8.2f} m/s  '
            f'theta = {np.degrees(vehicle["theta"]):7.3f} deg'
        )
    return line + setpoints_text(supervisor.run_status('hsv_controller'))


def setpoints_text(status: dict[str, Any] | None) -> str:
    """'  (h_d 33550.00 m, V_d 4500.00 m/s)': the setpoints the controller follows, from its
    run status (references of the loops of its mode, SI), shown in each loop's display unit;
    '' while it reports none."""
    references = (status or {}).get(rs.REFERENCES)
    following = (status or {}).get(rs.FOLLOWING)
    if not isinstance(references, dict) or not isinstance(following, list):
        return ''
    shown = {loop.name: loop for loop in loops.LAW.loops}
    parts = []
    for name in following:
        value = references.get(name)
        if not isinstance(value, (int, float)):
            continue
        loop = shown.get(name)
        unit, factor = (loop.display_unit, loop.display_factor) if loop else ('', 1.0)
        parts.append(f'{name}_d {value / factor:.2f} {unit}'.rstrip())
    return f'  ({", ".join(parts)})' if parts else ''


def outcome_result(outcome: 'RunOutcome', scenario_name: str) -> SimulationResult:
    """The run as a :class:`SimulationResult`, for the offline tools' metrics and figures."""
    plan = named_scenario(scenario_name)
    trim_values = {key: outcome.trim[key] for key in rc.TRIM_NAMES}
    gains = outcome.gains or Gains(loops.LAW)
    controller = Controller(trim_values, gains, plan.mode)
    period = controller.period
    # The commanded targets, replayed sample by sample by the controller's own target model
    # (unshaped: the node's shaping parameters are not known here).
    references = np.empty((outcome.t.size, len(gains.law.loops)))
    replay = Controller(trim_values, gains, plan.mode)
    trim_references = replay.references
    steps, sample = plan.steps_by_sample(period), 0
    for k, t in enumerate(outcome.t):
        while sample <= round(t / period):
            for step in steps.get(sample, ()):
                target = trim_references[step.loop] + step.delta
                replay.set_target(step.loop, target, step.rate)
            references[k] = replay.reference_values()
            replay.advance_references()
            sample += 1
    count = outcome.t.size
    return SimulationResult(
        scenario=plan,
        t=outcome.t,
        x=outcome.x,
        u=outcome.u,
        unsaturated=outcome.u,
        references=references,
        theta_command=np.full(count, np.nan),
        limited=_limits_reached(outcome.u, controller.limits, period),
        stop=None
        if outcome.completed
        else Stop(time=float(outcome.t[-1]) if count else 0.0, reason=outcome.reason),
        trim_point=_TrimView(trim_values),
        gains=gains,
        uncertainty=Uncertainty(),
        controller=controller,
    )


def _limits_reached(u, limits, period):
    """Which of (delta_e, delta_e_rate, beta_c) the received commands sit on (default limits)."""
    delta_e, beta_c = u[:, 0], u[:, 1]
    rate = np.abs(np.diff(delta_e, prepend=delta_e[:1])) >= limits.delta_e_rate * period * (
        1 - 1e-9
    )
    return np.column_stack(
        [
            (delta_e <= limits.delta_e[0]) | (delta_e >= limits.delta_e[1]),
            rate,
            (beta_c <= limits.beta_c[0]) | (beta_c >= limits.beta_c[1]),
        ]
    )


@dataclasses.dataclass(frozen=True)
class _TrimView:
    """The parts of a TrimPoint the metrics read, from the /hsv/trim message."""

    values: dict

    @property
    def u(self) -> np.ndarray:
        return np.array([self.values['delta_e'], self.values['beta_c']])


def write_trajectory_csv(path: str | pathlib.Path, outcome: 'RunOutcome') -> None:
    """t, the seven states and the command answering each, at full precision."""
    names = ('t', 'V', 'alpha', 'q', 'h', 'theta', 'beta', 'beta_dot', 'delta_e', 'beta_c')
    table = np.column_stack([outcome.t, outcome.x, outcome.u])
    np.savetxt(path, table, delimiter=',', header=','.join(names), comments='', fmt='%.17g')
