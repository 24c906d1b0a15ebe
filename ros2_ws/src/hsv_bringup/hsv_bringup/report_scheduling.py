"""The report's section on the envelope and gain scheduling (docs/scheduling.md).

On a grid around the paper's point (GRID below, coarser than ``hsv envelope``'s default so that
the report stays a few minutes long): the trim map, the guarded domain of the nominal cascade
design, the schedule from guardian maps checked on a grid twice as fine, and the maneuver
``envelope-transit`` flown offline with the fixed nominal gains and with the schedule.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np
from gm_tuner.cascade import run_cascade
from gm_tuner.guarded_domain import guarded_domain
from gm_tuner.presets import preset
from gm_tuner.scheduling import design_schedule
from hsv_controller.controller import ActuatorLimits
from hsv_controller.scenarios import Scenario
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim
from hsv_sim.trim_map import grid_axis, trim_map

from hsv_bringup import envelope_plot, maneuver

if TYPE_CHECKING:
    from matplotlib.axes import Axes

PRESET = 'cascade'
NOMINAL = (4500.0, 33500.0)
# (low, high, step) of the report's envelope grid, m/s and m.
GRID = {'speeds': (3500.0, 5500.0, 250.0), 'altitudes': (30000.0, 37000.0, 1000.0)}
ROUNDS = 1
STEPS = 3  # progress steps of this section


def scheduling_section(
    out: pathlib.Path, scenarios: Mapping[str, Scenario], step: Callable[[str], object]
) -> tuple[list[str], list[tuple[str, str]]]:
    """(Markdown lines, [(figure, caption)]); ``step(message)`` reports progress."""
    chosen = preset(PRESET)
    step('envelope: trim map and guarded domain of the nominal design')
    grid = trim_map(
        grid_axis(*GRID['speeds'], name='speeds'),
        grid_axis(*GRID['altitudes'], name='altitudes'),
        ActuatorLimits().delta_e,
    )
    nominal = run_cascade(chosen, linearize(trim(*NOMINAL))).gains
    domain = guarded_domain(grid, nominal, chosen)
    step('gain schedule with guardian maps')
    result = design_schedule(grid, chosen, NOMINAL, rounds=ROUNDS)
    step('maneuver across the envelope, fixed and scheduled gains')
    plan = scenarios[maneuver.MANEUVER]
    runs = maneuver.fly(plan, nominal, result.schedule, chosen)
    metrics = {label: maneuver.run_metrics(*run) for label, run in runs.items()}

    designed = [d for d in result.designs if d.gains is not None]

    def layer(ax: Axes) -> None:
        envelope_plot.draw_guarded(ax, domain)
        envelope_plot.draw_design_points(
            ax, [d.speed for d in designed], [d.altitude for d in designed]
        )
        for label, (flown, *_) in runs.items():
            ax.plot(flown.state('V'), flown.state('h') / 1000.0, lw=1.2, label=f'maneuver, {label}')

    envelope_plot.save_envelope_figure(
        out / 'envelope_schedule.png',
        grid,
        'Envelope: guarded domain of the nominal design (green), design points (stars)',
        [layer],
    )
    figures = [('envelope_schedule.png', 'Envelope, guarded domain, design points, maneuver')]
    figures += [
        (name, caption)
        for name, caption in zip(
            maneuver.figures(runs, out),
            (
                'Maneuver: fixed vs scheduled gains',
                'Maneuver: frozen-time margins per stage',
                'Maneuver: frozen-time largest real part (stability)',
            ),
            strict=True,
        )
    ]
    check = result.check
    designed_coverage, designed_points = result.coverage_of_designed_cells()
    counts = grid.counts()
    lines = [
        '## The envelope and gain scheduling (docs/scheduling.md)',
        '',
        f'Grid V {grid.speeds[0]:g}..{grid.speeds[-1]:g} m/s step {GRID["speeds"][2]:g}, '
        f'h {grid.altitudes[0]:g}..{grid.altitudes[-1]:g} m step {GRID["altitudes"][2]:g} '
        f'({grid.status.size} points, {counts["trim"]} trim; no trim: {counts["lift"]} lift, '
        f'{counts["throttle"]} throttle, {counts["elevator"]} elevator). Preset {PRESET!r}.',
        '',
        '| quantity | value |',
        '|---|---|',
        f'| guarded domain of the nominal design | {int(domain.inside.sum())} of '
        f'{int(domain.trimmed.sum())} trimmed points ({domain.fraction:.1%}) |',
        f'| syntheses (cascade runs), failed | {result.syntheses}, '
        f'{sum(1 for d in result.designs if d.gains is None)} |',
        f'| design grid | {result.schedule.shape[0]} x {result.schedule.shape[1]} nodes |',
        f'| check grid | {len(check.speeds)} x {len(check.altitudes)} '
        f'(steps {np.diff(check.speeds).min():g} m/s, {np.diff(check.altitudes).min():g} m) |',
        f'| coverage (all poles in their regions) | {check.coverage:.1%} of '
        f'{int(check.trimmed.sum())} trimmed check points |',
        f'| coverage where the cascade designs all four cell corners | {designed_coverage:.1%} '
        f'of {designed_points} |',
        '',
        f'Maneuver {plan.name} ({plan.duration:g} s): {plan.description}.',
        '',
        '| gains | max abs e_h (m) | max abs e_V (m/s) | frozen-time poles outside (s) '
        '| stages outside | elevator rate limit (s) |',
        '|---|---|---|---|---|---|',
    ]
    for label, m in metrics.items():
        frozen = m['frozen_time']
        lines.append(
            f'| {label} | {m["tracking"]["h"]["max_abs_error"]:.3g} | '
            f'{m["tracking"]["V"]["max_abs_error"]:.3g} | {frozen["time_outside_s"]:g} | '
            f'{", ".join(frozen["stages_outside"]) or "none"} | '
            f'{m["time_at_limits_s"]["delta_e_rate"]:g} |'
        )
    return lines, figures


__all__ = ['STEPS', 'scheduling_section']
