"""The maneuver across the envelope, flown with fixed gains and with the schedule.

See docs/scheduling.md. Offline (:func:`hsv_controller.simulation.simulate`) and, if asked,
through the lockstep ROS nodes (:func:`hsv_bringup.session.run_graph`, recorded to a bag).
Metrics per run: tracking errors, time at each actuator limit, and the frozen-time closed-loop
poles every FROZEN_INTERVAL s against the tuner's regions (:mod:`gm_tuner.frozen_time`).
"""

import dataclasses
import json
import math
import pathlib

import numpy as np
from gm_tuner.frozen_time import frozen_time
from hsv_controller.gains import save_gains
from hsv_controller.scenarios import scenario as named_scenario
from hsv_controller.simulation import LIMIT_NAMES, simulate

MANEUVER = 'envelope-transit'
FROZEN_INTERVAL = 2.0  # s between frozen-time samples


def tracking(result):
    """Tracking errors of the loops the run's mode follows (h and V, m and m/s, in altitude
    mode): largest and RMS over the run, SI."""
    metrics = {}
    law = result.controller.law_definition
    for loop in law.mode(result.scenario.mode).follows:
        error = result.measured(loop) - result.reference(loop)
        metrics[loop] = {
            'unit': law.loop(loop).unit,
            'max_abs_error': float(np.max(np.abs(error))),
            'rms_error': float(np.sqrt(np.mean(error**2))),
            'final_error': float(error[-1]),
        }
    return metrics


def time_at_limits(limited, period):
    """Seconds during which each actuator limit clipped the command."""
    return {
        name: float(np.count_nonzero(limited[:, i]) * period) for i, name in enumerate(LIMIT_NAMES)
    }


def frozen_along(result, gains_at_sample, preset, interval=FROZEN_INTERVAL):
    """Frozen-time margins every ``interval`` s of ``result``."""
    period = result.controller.period
    every = max(1, round(interval / period))
    index = np.arange(0, result.t.size, every)
    return frozen_time(
        result.t[index],
        result.state('V')[index],
        result.state('h')[index],
        lambda k: gains_at_sample(int(index[k])),
        preset,
    ), interval


def fly(plan, nominal, schedule, preset):
    """Offline runs {'fixed': ..., 'scheduled': ...}: (result, frozen, interval) each."""
    runs = {}
    for label, used in (('fixed', None), ('scheduled', schedule)):
        result = simulate(plan, gains=nominal, schedule=used)
        if used is None:
            gains_at = lambda k: nominal  # noqa: E731
        else:

            def gains_at(k, result=result, used=used):
                return used.gains(result.state('V')[k], result.state('h')[k])[0]

        runs[label] = (result, *frozen_along(result, gains_at, preset))
    return runs


def run_metrics(result, frozen, interval):
    return {
        'completed': result.completed,
        'stop': None if result.stop is None else dataclasses.asdict(result.stop),
        'duration_s': float(result.t[-1]) if result.t.size else 0.0,
        'tracking': tracking(result),
        'time_at_limits_s': time_at_limits(result.limited, result.controller.period),
        'frozen_time': frozen.summary(interval),
        'speed_range': [float(result.state('V').min()), float(result.state('V').max())],
        'altitude_range': [float(result.state('h').min()), float(result.state('h').max())],
    }


def fly_ros(plan, nominal_gains_file, schedule_file, out, progress=None):
    """The lockstep ROS runs, recorded; {label: RunOutcome}."""
    from hsv_bringup.session import RunConfig, run_graph

    outcomes = {}
    for label, schedule in (('fixed', ''), ('scheduled', str(schedule_file))):
        if progress:
            progress(f'lockstep ROS run, {label} gains (recorded to {out / f"bag_{label}"})')
        config = RunConfig(
            scenario=plan.name,
            duration=plan.duration,  # the offline runs' (hsv maneuver --duration shortens it)
            gains_file=str(nominal_gains_file),
            schedule_file=schedule,
            record=str(out / f'bag_{label}'),
            quiet=True,
        )
        outcomes[label] = run_graph(config)
    return outcomes


def compare(outcome, result):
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


def figures(runs, out, trim_map=None):
    """Tracking overlay, frozen-time margins and the trajectories over the envelope."""
    from hsv_bringup import envelope_plot
    from hsv_bringup import figures as run_figures

    results = {label: run[0] for label, run in runs.items()}
    run_figures.plot_overlay(
        {'fixed nominal gains': results['fixed'], 'scheduled gains': results['scheduled']},
        out / 'maneuver_tracking.png',
        ('h', 'V', 'delta_e', 'beta_c', 'alpha'),
        'Maneuver across the envelope: fixed nominal gains vs the schedule',
    )
    plt = envelope_plot._pyplot()
    stages = list(next(iter(runs.values()))[1].margins)
    fig, axes = plt.subplots(len(stages), 1, figsize=(8, 1.8 * len(stages)), sharex=True)
    for ax, stage in zip(np.atleast_1d(axes), stages, strict=True):
        for label, (_, frozen, _) in runs.items():
            ax.plot(frozen.t, frozen.margins[stage], label=label)
        ax.axhline(0.0, color='k', lw=0.8)
        ax.set_ylabel(f'{stage}\nmargin (rad/s)', fontsize=8)
        ax.set_yscale('symlog', linthresh=1e-3)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel('t (s)')
    fig.suptitle('Frozen-time poles: margin to the region of each stage (> 0: inside)', fontsize=10)
    fig.tight_layout()
    fig.savefig(out / 'maneuver_margins.png', dpi=110)
    plt.close(fig)
    written = ['maneuver_tracking.png', 'maneuver_margins.png']
    if trim_map is not None:

        def layer(ax):
            for label, (result, frozen, _) in runs.items():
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
    schedule,
    nominal,
    preset,
    out,
    schedule_file=None,
    ros=False,
    progress=None,
    trim_map=None,
    duration=None,
):
    """Fly the maneuver both ways (offline, and through the nodes if ``ros``); write the JSON
    and figures into ``out``; returns the report dict."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plan = named_scenario(MANEUVER)
    if duration:
        plan = plan.with_duration(duration)
    if progress:
        progress(f'offline runs of {plan.name} ({plan.duration:g} s), fixed and scheduled')
    runs = fly(plan, nominal, schedule, preset)
    report = {
        'scenario': plan.name,
        'description': plan.description,
        'nominal_gains': nominal.as_dict(),
        'offline': {label: run_metrics(*run) for label, run in runs.items()},
    }
    if ros:
        gains_file = out / 'nominal_gains.yaml'
        save_gains(gains_file, nominal)
        outcomes = fly_ros(plan, gains_file, schedule_file, out, progress)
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
