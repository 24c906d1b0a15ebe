"""A maneuver across the envelope, flown with fixed gains and with the schedule, each with
and without reference shaping.

See docs/scheduling.md. Offline (:func:`hsv_controller.simulation.simulate`) and, if asked,
through the lockstep ROS nodes (:func:`hsv_bringup.ros.session.run_graph`, recorded to a bag).
Metrics per run: tracking errors (against the reference the law follows and against the
commanded target), time at each actuator limit, the throttle's swing, the frozen-time
closed-loop poles every FROZEN_INTERVAL s against the tuner's regions
(:mod:`gm_tuner.frozen_time`: the fixed gains against the preset's, the schedule's gains
against the regions their cell achieved, :func:`gm_tuner.scheduling.achieved_preset`) and
their largest real part with all loops closed. Every run flies the plant of the maneuver
(its thrust law, :meth:`hsv_controller.scenarios.Scenario.model`).
"""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from gm_tuner.frozen_time import FrozenTime, frozen_time
from gm_tuner.presets import PRESETS, Preset, stage_label
from gm_tuner.scheduling import achieved_preset, without_alternatives
from hsv_controller.closed_loop import acting_integrators, closed_loop
from hsv_controller.gains import Gains, save_gains
from hsv_controller.reference_model import Shaping, parameter_names, recommended
from hsv_controller.scenarios import Scenario
from hsv_controller.scenarios import scenario as named_scenario
from hsv_controller.schedule import Schedule
from hsv_controller.simulation import LIMIT_NAMES, SimulationResult, simulate
from hsv_sim.linearize import linearize
from hsv_sim.trim_map import TrimMap, classify

from hsv_controller import loops

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from hsv_bringup.ros.session import RunOutcome

MANEUVER = 'envelope-transit'
FROZEN_INTERVAL = 2.0  # s between frozen-time samples
SWING_WINDOW = 1.0  # s: the throttle's swing is its largest range over any window this long
# The runs: label -> (gains scheduled?, reference shaped?).
RUNS = {
    'fixed': (False, False),
    'fixed-shaped': (False, True),
    'scheduled': (True, False),
    'scheduled-shaped': (True, True),
}


def labels(scheduled: bool) -> list[str]:
    """The run labels flown: the fixed ones, and the scheduled ones with a schedule."""
    return [label for label, (uses, _) in RUNS.items() if scheduled or not uses]


def tracking(result: SimulationResult) -> dict[str, Any]:
    """Tracking errors of the loops the run's mode follows (h and V, m and m/s, in altitude
    mode), SI: against the reference the law follows (largest, RMS, final) and against the
    commanded target (largest; the same unshaped)."""
    metrics = {}
    law = result.controller.law_definition
    for loop in law.mode(result.scenario.mode).follows:
        error = result.measured(loop) - result.reference(loop)
        metrics[loop] = {
            'unit': law.loop(loop).unit,
            'max_abs_error': float(np.max(np.abs(error))),
            'rms_error': float(np.sqrt(np.mean(error**2))),
            'final_error': float(error[-1]),
            'max_abs_target_error': float(
                np.max(np.abs(result.measured(loop) - result.target(loop)))
            ),
        }
    return metrics


def throttle_swing(result: SimulationResult, window: float = SWING_WINDOW) -> dict[str, Any]:
    """The throttle command's range over the run and its largest range within ``window`` s
    (a 1 Hz swing of the staircase commands shows here, a slow ramp does not), -."""
    beta_c = result.u[:, 1]
    count = max(1, min(beta_c.size, round(window / result.controller.period)))
    windows = np.lib.stride_tricks.sliding_window_view(beta_c, count)
    return {
        'range': [float(beta_c.min()), float(beta_c.max())],
        'max_swing_per_window': float(np.max(windows.max(axis=1) - windows.min(axis=1))),
        'window_s': float(window),
    }


def time_at_limits(limited: np.ndarray, period: float) -> dict[str, float]:
    """Seconds during which each actuator limit clipped the command."""
    return {
        name: float(np.count_nonzero(limited[:, i]) * period) for i, name in enumerate(LIMIT_NAMES)
    }


def frozen_along(
    result: SimulationResult,
    gains_at_sample: Callable[[int], Gains],
    preset: Preset | Callable[[int], Preset],
    interval: float = FROZEN_INTERVAL,
) -> tuple[FrozenTime, float, np.ndarray]:
    """Frozen-time margins every ``interval`` s of ``result`` (against ``preset``'s regions,
    or ``preset(k)``'s at sample k), and the largest real part of the closed-loop poles there
    (all loops closed, 7-state model, the acting integrators; NaN where no trim), on the
    plant the run flew."""
    period = result.controller.period
    every = max(1, round(interval / period))
    index = np.arange(0, result.t.size, every)
    model = result.scenario.model()
    frozen = frozen_time(
        result.t[index],
        result.state('V')[index],
        result.state('h')[index],
        lambda k: gains_at_sample(int(index[k])),
        (lambda k: preset(int(index[k]))) if callable(preset) else preset,
        model,
    )
    largest = np.full(index.size, np.nan)
    for k, sample in enumerate(index):
        point, _ = classify(
            result.state('V')[sample], result.state('h')[sample], (-math.inf, math.inf), model
        )
        if point is not None:
            linear = linearize(point)
            gains = gains_at_sample(int(sample))
            mode = result.scenario.mode
            # The integrators that act (one with a zero gain is a pole at 0 that nothing moves).
            acting = acting_integrators(gains, mode)
            closed = closed_loop(linear.A7, linear.B7, gains, mode, integrators=acting)
            largest[k] = float(np.max(closed.poles.real))
    return frozen, interval, largest


def regions_preset(regions: Mapping[str, Any], preferred: Preset) -> Preset:
    """The preset whose stages the regions document of a schedule names (``preferred`` if its
    stages are those; else the first in :data:`gm_tuner.presets.PRESETS`), without its
    report-only alternatives as the schedule was made; ValueError if none."""
    stages = list(regions.get('stages', ()))
    for candidate in (preferred, *PRESETS.values()):
        if [stage_label(spec, candidate.stages) for spec in candidate.stages] == stages:
            return without_alternatives(candidate)
    raise ValueError(f'the schedule regions name stages {stages} that no tuner preset has')


def fly(
    plan: Scenario,
    nominal: Gains,
    schedule: Schedule | None,
    preset: Preset,
    shaping: Shaping | None = None,
    regions: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Offline runs {label: (result, frozen, interval, largest real part)} for the labels of
    :data:`RUNS` (the scheduled ones only with a ``schedule``); ``shaping`` of the shaped
    runs, default :func:`hsv_controller.reference_model.recommended`. The frozen-time poles of
    the fixed gains are held to ``preset``'s regions; the schedule's to the regions achieved
    in the cell in force (``regions``: the document of
    :func:`gm_tuner.scheduling.regions_document`), or to ``preset``'s without it."""
    shaping = shaping or recommended()
    designed = regions_preset(regions, preset) if regions is not None else None
    runs = {}
    for label in labels(schedule is not None):
        uses_schedule, shaped = RUNS[label]
        used = schedule if uses_schedule else None
        result = simulate(plan, gains=nominal, schedule=used, shaping=shaping if shaped else None)
        held: Preset | Callable[[int], Preset] = preset
        if used is None:
            gains_at = lambda k: nominal  # noqa: E731
        else:

            def gains_at(k, result=result, used=used):
                return used.gains(result.state('V')[k], result.state('h')[k])[0]

            if regions is not None and designed is not None:

                def held(k: int, result: SimulationResult = result) -> Preset:
                    speed, altitude = result.state('V')[k], result.state('h')[k]
                    return achieved_preset(designed, regions, speed, altitude)

        runs[label] = (result, *frozen_along(result, gains_at, held))
    return runs


def run_metrics(
    result: SimulationResult, frozen: FrozenTime, interval: float, largest: np.ndarray | None = None
) -> dict[str, Any]:
    metrics: dict[str, Any] = {
        'completed': result.completed,
        'stop': None if result.stop is None else dataclasses.asdict(result.stop),
        'duration_s': float(result.t[-1]) if result.t.size else 0.0,
        'tracking': tracking(result),
        'time_at_limits_s': time_at_limits(result.limited, result.controller.period),
        'throttle': throttle_swing(result),
        'frozen_time': frozen.summary(interval),
        'speed_range': [float(result.state('V').min()), float(result.state('V').max())],
        'altitude_range': [float(result.state('h').min()), float(result.state('h').max())],
    }
    if largest is not None and np.any(np.isfinite(largest)):
        unstable = largest >= 0.0
        metrics['frozen_time']['max_real_part'] = float(np.nanmax(largest))
        metrics['frozen_time']['time_unstable_s'] = float(np.count_nonzero(unstable) * interval)
        metrics['frozen_time']['first_unstable_s'] = (
            float(frozen.t[np.argmax(unstable)]) if unstable.any() else None
        )
    return metrics


def shaping_parameters(shaping: Shaping) -> dict[str, float]:
    """The controller parameters of a :class:`hsv_controller.reference_model.Shaping`."""
    parameters = {}
    for loop in loops.LAW.loop_names:
        for name, value in zip(parameter_names(loop), shaping.of(loop), strict=True):
            parameters[name] = float(value)
    return parameters


def fly_ros(
    plan: Scenario,
    nominal: Gains,
    schedule_file: str | pathlib.Path | None,
    out: pathlib.Path,
    progress: Callable[[str], object] | None = None,
    scenario: str = '',
    shaping: Shaping | None = None,
) -> dict[str, RunOutcome]:
    """The lockstep ROS runs of the labels of :data:`RUNS` (the scheduled ones only with a
    ``schedule_file``), recorded to ``out/bag_<label>``; {label: RunOutcome}. ``scenario``:
    the name or maneuver file the controller node reads (default the plan's name)."""
    from hsv_bringup.ros.session import RunConfig, run_graph

    shaping = shaping or recommended()
    outcomes = {}
    for label in labels(bool(schedule_file)):
        uses_schedule, shaped = RUNS[label]
        if progress:
            progress(f'lockstep ROS run, {label} (recorded to {out / f"bag_{label}"})')
        parameters_file = out / f'controller_{label}.yaml'
        save_gains(parameters_file, nominal, shaping_parameters(shaping) if shaped else None)
        config = RunConfig(
            scenario=scenario or plan.name,
            duration=plan.duration,  # the offline runs' (hsv maneuver --duration shortens it)
            gains_file=str(parameters_file),
            schedule_file=str(schedule_file) if uses_schedule else '',
            record=str(out / f'bag_{label}'),
            quiet=True,
            thrust_law=plan.thrust,
        )
        outcomes[label] = run_graph(config)
    return outcomes


def compare(outcome: RunOutcome, result: SimulationResult) -> dict[str, Any]:
    """Largest differences of the ROS run's states and commands to the offline run's."""
    n = min(outcome.t.size, result.t.size)
    return {
        'samples': [int(outcome.t.size), int(result.t.size)],
        'max_state_difference': float(np.max(np.abs(outcome.x[:n] - result.x[:n])))
        if n
        else math.nan,
        'max_command_difference': float(np.max(np.abs(outcome.u[:n] - result.u[:n])))
        if n
        else math.nan,
    }


def figures(
    runs: Mapping[str, Any], out: pathlib.Path, trim_map: TrimMap | None = None
) -> list[str]:
    """Tracking overlay, frozen-time margins and the trajectories over the envelope."""
    from hsv_bringup import envelope_plot
    from hsv_bringup import figures as run_figures

    results = {label: run[0] for label, run in runs.items()}
    name = next(iter(results.values())).scenario.name
    run_figures.plot_overlay(
        results,
        out / 'maneuver_tracking.png',
        ('h', 'V', 'delta_e', 'beta_c', 'alpha'),
        f'Maneuver {name}: fixed gains and the schedule, with and without shaping',
    )
    plt = envelope_plot._pyplot()
    # Every stage any run is held to (the schedule's preset may tune more stages).
    stages = list(
        dict.fromkeys(stage for _, frozen, *_ in runs.values() for stage in frozen.margins)
    )
    rows = len(stages) + 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 1.8 * rows), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, stage in zip(axes, stages, strict=False):
        for label, (_, frozen, *_) in runs.items():
            if stage in frozen.margins:
                ax.plot(frozen.t, frozen.margins[stage], label=label)
        ax.axhline(0.0, color='k', lw=0.8)
        ax.set_ylabel(f'{stage}\nmargin (rad/s)', fontsize=8)
        ax.set_yscale('symlog', linthresh=1e-3)
        ax.grid(alpha=0.3)
    for label, (_, frozen, _, largest) in runs.items():
        axes[-1].plot(frozen.t, largest, label=label)
    axes[-1].axhline(0.0, color='k', lw=0.8)
    axes[-1].set_ylabel('all loops\nmax Re s (rad/s)', fontsize=8)
    axes[-1].set_yscale('symlog', linthresh=1e-3)
    axes[-1].grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel('t (s)')
    fig.suptitle(
        'Frozen-time poles: margin to the region of each stage (> 0: inside), and the largest '
        'real part with all loops closed (> 0: unstable)',
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out / 'maneuver_margins.png', dpi=110)
    plt.close(fig)
    # Stability alone, on a linear scale: where a run's frozen-time loop turns unstable.
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for label, (_, frozen, _, largest) in runs.items():
        ax.plot(frozen.t, largest, label=label)
    ax.axhline(0.0, color='k', lw=0.8)
    ax.set_xlabel('t (s)')
    ax.set_ylabel('max Re s (rad/s)')
    ax.set_title(
        f'Maneuver {name}: largest real part of the frozen-time poles, all loops closed '
        '(> 0: unstable)',
        fontsize=9,
    )
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / 'maneuver_stability.png', dpi=110)
    plt.close(fig)
    written = ['maneuver_tracking.png', 'maneuver_margins.png', 'maneuver_stability.png']
    if trim_map is not None:

        def layer(ax: Axes) -> None:
            for label, (result, frozen, *_) in runs.items():
                ax.plot(result.state('V'), result.state('h') / 1000.0, lw=1.5, label=label)
                outside = ~frozen.inside
                ax.scatter(
                    frozen.speed[outside],
                    frozen.altitude[outside] / 1000.0,
                    s=10,
                    marker='o',
                    facecolors='none',
                    edgecolors='r',
                )

        envelope_plot.save_envelope_figure(
            out / 'maneuver_envelope.png',
            trim_map,
            'Maneuver over the trim map (red circles: frozen-time poles outside a region)',
            [layer],
        )
        written.append('maneuver_envelope.png')
    return written


def run_maneuver(
    schedule: Schedule | None,
    nominal: Gains,
    preset: Preset,
    out: pathlib.Path,
    schedule_file: str | pathlib.Path | None = None,
    ros: bool = False,
    progress: Callable[[str], object] | None = None,
    trim_map: TrimMap | None = None,
    duration: float | None = None,
    scenario: str = MANEUVER,
    shaping: Shaping | None = None,
    thrust: str = '',
    regions: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Fly the maneuver ``scenario`` (a name or a maneuver file) with the fixed gains
    ``nominal`` and, if given, the ``schedule``, each with and without shaping (offline, and
    through the nodes if ``ros``), on the maneuver's plant or on the thrust law ``thrust``;
    the schedule's frozen-time poles against its achieved ``regions`` (:func:`fly`); write
    the JSON and figures into ``out``; returns the report dict."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = named_scenario(scenario, thrust)
    if duration:
        plan = plan.with_duration(duration)
    shaping = shaping or recommended()
    if progress:
        runs_flown = ', '.join(labels(schedule is not None))
        progress(f'offline runs of {plan.name} ({plan.duration:g} s): {runs_flown}')
    runs = fly(plan, nominal, schedule, preset, shaping, regions)
    report = {
        'scenario': plan.name,
        'description': plan.description,
        'thrust': plan.model().options.thrust,
        'schedule_regions': (
            f'achieved ({regions_preset(regions, preset).name})'
            if regions is not None
            else preset.name
        ),
        'nominal_gains': nominal.as_dict(),
        'shaping': shaping_parameters(shaping),
        'offline': {label: run_metrics(*run) for label, run in runs.items()},
    }
    if ros:
        outcomes = fly_ros(plan, nominal, schedule_file, out, progress, scenario, shaping)
        report['ros'] = {
            label: {
                'completed': outcome.completed,
                'reason': outcome.reason,
                'bag': str(out / f'bag_{label}'),
                **compare(outcome, runs[label][0]),
            }
            for label, outcome in outcomes.items()
        }
    report['figures'] = figures(runs, out, trim_map)
    (out / 'maneuver.json').write_text(json.dumps(report, indent=1))
    return report
