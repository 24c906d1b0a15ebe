"""The reproduction report: the paper's numbers beside ours, and Figs. 6-9.

Where and why the reproduction differs: docs/paper_deviations.md.

:func:`write_report` computes everything from the library (trim, linearization, the
guardian-map cascade, the offline closed loop) and writes ``REPORT.md`` with PNG figures
into one directory. Nothing is copied from an earlier run.
"""

import math
import pathlib
from collections.abc import Callable

import numpy as np
from gm_tuner.cascade import build_stage, run_cascade
from gm_tuner.presets import preset
from hsv_controller.closed_loop import closed_loop
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import SCENARIOS
from hsv_controller.simulation import actuator_summary, paper_trim, run_metrics, simulate
from hsv_sim.linearize import linearize
from hsv_sim.vehicle import Uncertainty

from hsv_bringup import figures, gain_presets, report_scheduling, robust_report
from hsv_bringup.root_matching import match_roots, relative_difference
from hsv_sim import paper_values

CORNERS = ((0.5, 0.5), (0.5, 1.5), (1.5, 0.5), (1.5, 1.5))
GAIN_SETS = ('paper', 'tuned', 'tuned-integral')
# The tuner's preset with all six outer gains tuned from zero, shown for comparison: it is not
# the integral law of 'tuned-integral' (see hsv_bringup.gain_presets.integral_gains).
TUNER_INTEGRAL_PRESET = 'paper-integral-all preset'

# Where and why this reproduction differs from the paper (docs/paper_deviations.md).
DIFFERENCES = (
    'Open-loop roots: the model reproduces the published trim to three figures, but its '
    'roots come out a few percent smaller than the published ones; the model is not tuned to '
    'force a match (docs/paper_deviations.md, item 2).',
    'Ka_alpha: the stated region (alpha = 0.01, omega = 10) gives a guarded-interval midpoint '
    'near 15.7, not 4.0368; omega = 5 reproduces the published value, and the tuner reports '
    'both (docs/paper_deviations.md, item 12).',
    'Ka_q: within a few percent of 2.0687 for every reading of the region; not reproduced '
    'exactly (docs/paper_deviations.md, item 13).',
    'Kp_theta, Ki_theta: the fixed point of the iteration lies within about 1 % of the '
    'published values once the structural zero root is deflated and the engine left out; '
    "the paper's long-term roots -0.02 +/- 0.03j lie exactly on its own a = -0.02 boundary "
    '(docs/paper_deviations.md, item 14).',
    'Outer loops: the paper states no region for Kp_h, Kd_h, Kp_V, Kd_V; the tuner uses a '
    "project region, so 'tuned' outer gains differ from the published ones by design "
    '(docs/paper_deviations.md, item 15).',
    'Printing errors: Eq. 3 (half-plane guardian map), Eq. 12 (r < r0 for both bounds), '
    'Eqs. 9 and 11 (max{l_i} for max|l_i|), Eq. 28 (Kah, Kih, KiV named where the results '
    'list Kdh, KdV), Phi and beta for the fuel ratio '
    '(docs/paper_deviations.md, items 7-9, 4, 17).',
    "Outer-loop law: the published Kd_h, Kd_V act on the measured rates h', V' (read as "
    'integral gains they are unstable); Ki_h = Ki_V = 0 in the paper '
    '(docs/paper_deviations.md, item 4).',
    'Actuators: the paper states no limits. Ours (elevator +/-20 deg and 60 deg/s, throttle '
    "0..2) clip only the elevator rate, for a few samples after each step; the paper's "
    'step responses are otherwise unaffected.',
    "Robustness: the paper's Fig. 9 shows small tracking errors under 50 % CL/CD errors. "
    'With the PD law as published, our steady-state errors are not small (see the table: '
    'the altitude error reaches tens of metres), which is what a PD outer loop predicts for '
    'a plant whose trim moves; integral action (an extension) removes them.',
)


def _progress(
    progress: Callable[[str], object] | None, index: int, total: int, message: str
) -> None:
    if progress:
        progress(f'[{index}/{total}] {message}')


def _run_plan():
    """The closed-loop runs of the report: (scenario, gain set, CL multiplier, CD multiplier)."""
    keys = [('pitch-step', 'paper', 1.0, 1.0)]
    keys += [('altitude-velocity', name, 1.0, 1.0) for name in GAIN_SETS]
    keys += [('altitude-velocity', 'paper', cl, cd) for cl, cd in CORNERS]
    keys += [('altitude-velocity', 'tuned-integral', cl, cd) for cl, cd in CORNERS]
    keys += [('altitude-velocity', TUNER_INTEGRAL_PRESET, cl, cl) for cl in (1.0, 0.5)]
    return keys


def _format_complex(value: complex) -> str:
    value = complex(value)
    if abs(value.imag) < 1e-12:
        return f'{value.real:.5g}'
    return f'{value.real:.5g} {"+" if value.imag >= 0 else "-"} {abs(value.imag):.5g}j'


def _upper_poles(poles):
    """One of each conjugate pair, sorted slowest last."""
    kept = [p for p in np.asarray(poles, dtype=complex) if p.imag >= -1e-12]
    return sorted(kept, key=lambda p: p.real)


def _roots_table(title, ours, published):
    lines = [f'| {title} ours | paper | rel. diff |', '|---|---|---|']
    for mine, theirs in sorted(match_roots(list(ours), list(published)), key=lambda p: p[0].real):
        if theirs is None:
            lines.append(f'| {_format_complex(mine)} | - | - |')
        else:
            lines.append(
                f'| {_format_complex(mine)} | {_format_complex(theirs)} '
                f'| {relative_difference(mine, theirs):.2%} |'
            )
    return lines


def _trim_section(point):
    paper = paper_values.TRIM
    rows = [
        ('alpha (deg)', math.degrees(point.alpha), math.degrees(paper['alpha'])),
        ('delta_e (deg)', math.degrees(point.delta_e), math.degrees(paper['delta_e'])),
        ('beta_c (-)', point.beta, paper['beta_c']),
    ]
    lines = ['## Trim (V0 = 4500 m/s, h0 = 33 500 m)', '', '| | ours | paper | diff |']
    lines.append('|---|---|---|---|')
    lines += [f'| {n} | {o:.5f} | {p:.3f} | {o - p:+.5f} |' for n, o, p in rows]
    return lines


def _gains_section(gain_sets):
    lines = ['## Gains', '']
    lines.append(f'| gain | paper | tuned | rel. diff | tuned-integral | {TUNER_INTEGRAL_PRESET} |')
    lines.append('|---|---|---|---|---|---|')
    for name in PAPER_GAINS.names:
        paper, tuned = PAPER_GAINS[name], gain_sets['tuned'][name]
        integral = gain_sets['tuned-integral'][name]
        preset_value = gain_sets[TUNER_INTEGRAL_PRESET][name]
        diff = f'{(tuned - paper) / paper:+.2%}' if paper else '-'
        lines.append(
            f'| {name} | {paper:.6g} | {tuned:.6g} | {diff} | {integral:.6g} | {preset_value:.6g} |'
        )
    lines += [
        '',
        "'tuned': the tuner's `paper` cascade. 'tuned-integral': the tuner's `paper-integral` "
        "preset, the paper's gains with Ki_h, Kp_V, Ki_V tuned by the guardian-map iteration on "
        'the outer stage (region Re s < -0.01, damping > 0.4, |s| < 6). The `paper-integral-all` '
        'preset tunes all six outer gains from zero; its large Kp_h leaves the envelope under '
        "CL x0.5 (see the step-response table), which is why the integral law keeps the paper's "
        'Kp_h.',
    ]
    return lines


def _closed_loop_section(linear, cascade):
    lines = ['## Closed-loop roots', '']
    stages = {report.result.stage: report for report in cascade.stages}
    specs = {spec.stage: spec for spec in preset('paper').stages}
    for stage, published, what in (
        ('k_a_q', paper_values.SHORT_PERIOD_ROOTS, 'short period with Ka_alpha, Ka_q'),
        ('pitch', paper_values.LONG_TERM_ROOTS, 'long-term mode with the pitch loop'),
    ):
        structure = build_stage(linear, specs[stage])
        lines.append(f'**{what}** ({structure.model})')
        lines.append('')
        with_paper_gains = structure.poles(PAPER_GAINS)
        slow = sorted(with_paper_gains, key=abs)[: len(published)]
        lines += _roots_table('paper gains,', slow, published)
        lines.append('')
        tuned = stages[stage].final_poles
        lines.append('tuned gains: ' + ', '.join(_format_complex(p) for p in _upper_poles(tuned)))
        lines.append('')
    for mode in ('pitch', 'altitude'):
        poles = closed_loop(linear.A7, linear.B7, PAPER_GAINS, mode).poles
        lines.append(
            f'7-state model with engine, {mode} mode, paper gains: '
            + ', '.join(_format_complex(p) for p in _upper_poles(poles))
        )
        lines.append('')
    return lines


def _metrics_rows(results):
    lines = [
        '| scenario | gains | CL | CD | output | overshoot | settling (2 %) | final error '
        '| delta_e range (deg) | beta_c range | alpha range (deg) | stopped |',
        '|---|---|---|---|---|---|---|---|---|---|---|---|',
    ]
    for (name, gains, cl, cd), result in results.items():
        actuators = actuator_summary(result)
        de, bc, alpha = (actuators[k] for k in ('delta_e_range', 'beta_c_range', 'alpha_range'))
        ranges = (
            f'{math.degrees(de[0]):.2f} .. {math.degrees(de[1]):.2f} | '
            f'{bc[0]:.3f} .. {bc[1]:.3f} | '
            f'{math.degrees(alpha[0]):.2f} .. {math.degrees(alpha[1]):.2f}'
        )
        stopped = '-' if result.completed else f'{result.stop.time:.2f} s: {result.stop.reason}'
        for loop, m in run_metrics(result).items():
            shown = result.controller.law_definition.loop(loop)  # its display unit and size in SI
            unit, final = shown.display_unit, m.final_error / shown.display_factor
            settling = '-' if m.settling_s is None else f'{m.settling_s:.2f} s'
            lines.append(
                f'| {name} | {gains} | {cl:g} | {cd:g} | {loop} ({unit}) | '
                f'{m.overshoot_pct:.1f} % | {settling} | {final:+.4g} | '
                f'{ranges} | {stopped} |'
            )
    return lines


def _figures(results, out):
    get = results.get
    written = []
    figures.plot_run(
        get(('pitch-step', 'paper', 1.0, 1.0)),
        out / 'fig6_pitch_step.png',
        signals=('theta', 'delta_e'),
        title='Fig. 6: pitch step +2 deg at 2 s (paper gains)',
    )
    written.append(('fig6_pitch_step.png', 'Fig. 6: pitch angle and elevator'))
    nominal = get(('altitude-velocity', 'paper', 1.0, 1.0))
    figures.plot_run(
        nominal,
        out / 'fig7_altitude_velocity.png',
        signals=('h', 'V'),
        title='Fig. 7: altitude +50 m, velocity +30 m/s (paper gains)',
    )
    written.append(('fig7_altitude_velocity.png', 'Fig. 7: altitude and velocity'))
    figures.plot_run(
        nominal,
        out / 'fig8_inputs_alpha.png',
        signals=('delta_e', 'beta_c', 'alpha'),
        title='Fig. 8: control inputs and angle of attack (paper gains)',
    )
    written.append(('fig8_inputs_alpha.png', 'Fig. 8: control inputs and angle of attack'))
    signals = ('h', 'V', 'delta_e', 'beta_c', 'alpha')
    columns = {}
    for gains, heading in (('paper', 'PD law (paper gains)'), ('tuned-integral', 'integral law')):
        columns[heading] = {
            f'CL x{cl:g}, CD x{cd:g}': get(('altitude-velocity', gains, cl, cd))
            for cl, cd in CORNERS
        }
    figures.plot_overlay(
        columns['PD law (paper gains)'],
        out / 'fig9_robustness.png',
        signals,
        'Fig. 9: +/-50 % CL and CD, paper gains',
    )
    written.append(('fig9_robustness.png', 'Fig. 9: all four +/-50 % CL/CD combinations'))
    figures.plot_side_by_side(
        columns, out / 'pd_vs_integral.png', ('h', 'V', 'alpha'), 'PD law vs integral law'
    )
    written.append(('pd_vs_integral.png', 'PD law of the paper beside the integral law'))
    return written


def write_report(
    out: pathlib.Path, progress: Callable[[str], object] | None = None
) -> pathlib.Path:
    """Compute the report into directory ``out``; returns the path of REPORT.md."""
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = {}
    plan = _run_plan()
    total = len(plan) + 5 + report_scheduling.STEPS + robust_report.PROGRESS_STEPS
    _progress(progress, 1, total, 'trim and linearization')
    point = paper_trim()
    linear = linearize(point)
    _progress(progress, 2, total, "guardian-map cascade, preset 'paper' (tuned gains)")
    cascade = run_cascade(preset('paper'), linear)
    _progress(progress, 3, total, 'guardian-map tuning of the integral law')
    gain_sets = {
        'paper': PAPER_GAINS,
        'tuned': cascade.gains,
        'tuned-integral': gain_presets.integral_gains(),
    }
    _progress(progress, 4, total, "guardian-map cascade, preset 'paper-integral-all'")
    gain_sets[TUNER_INTEGRAL_PRESET] = run_cascade(preset('paper-integral-all'), linear).gains
    for index, key in enumerate(plan, start=5):
        name, gains, cl, cd = key
        _progress(progress, index, total, f'{name}, {gains} gains, CL x{cl:g} CD x{cd:g}')
        results[key] = simulate(
            SCENARIOS[name],
            gains=gain_sets[gains],
            uncertainty=Uncertainty(cl=cl, cd=cd),
            trim_point=point,
        )
    counter = iter(range(len(plan) + 5, total))

    def scheduling_step(message: str) -> None:
        _progress(progress, next(counter), total, message)

    scheduling_lines, scheduling_figures = report_scheduling.scheduling_section(
        out, SCENARIOS, scheduling_step
    )
    robustness, robustness_figures = robust_report.robustness_section(
        gain_sets, out, scheduling_step
    )
    _progress(progress, total, total, 'figures')
    written = _figures(results, out) + scheduling_figures + robustness_figures

    eig5 = np.linalg.eigvals(linear.A5)
    lines = [
        '# Reproduction report: Liu, Liu, Sun 2014 (guardian maps, winged-cone HSV)',
        '',
        'Every number below is computed by this run from the model, the tuner and the '
        'offline closed loop (100 Hz controller, RK4 plant, actuator limits). SI units, '
        'angles in degrees where labelled.',
        '',
        *_trim_section(point),
        '',
        '## Open-loop roots (5-state model)',
        '',
        *_roots_table('', eig5, paper_values.OPEN_LOOP_ROOTS),
        '',
        *_gains_section(gain_sets),
        '',
        *_closed_loop_section(linear, cascade),
        '## Step responses',
        '',
        'The paper publishes figures, not metrics, for its scenarios: it reports that the '
        'pitch angle follows the command rapidly (Fig. 6), that altitude and velocity track '
        'their commands without undesirable oscillation (Figs. 7-8), and small tracking '
        'errors under 50 % CL/CD errors (Fig. 9). Final error = output minus command at '
        'the end of the run.',
        '',
        *_metrics_rows(results),
        '',
        *scheduling_lines,
        '',
        *robustness,
        '## Figures',
        '',
        *[f'![{caption}]({name})' for name, caption in written],
        '',
        '## Where and why we differ',
        '',
        *[f'- {item}' for item in DIFFERENCES],
        '',
    ]
    path = out / 'REPORT.md'
    path.write_text('\n'.join(lines))
    return path
