"""The robustness section of the reproduction report (issue 13).

The paper's claim (Fig. 9: the loop tolerates 50 % errors in CL and CD) beside, for the PD
law of the paper and the integral law: the exact guarded interval of every multiplier
(stability and performance regions, nominal-trim linearization, with the re-trimmed one
beside for stability), the verdict on the +-50 % CL-CD box, and Monte Carlo of the
nonlinear closed loop over CL and CD at +-50 % and over all nine multipliers.
"""

import pathlib
from collections.abc import Callable, Mapping
from typing import Any

from gm_tuner.presets import OUTER_REGION
from gm_tuner.region import Region
from gm_tuner.robust import certificate as cert
from gm_tuner.robust.domain import two_parameter_domain
from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import DEFAULT_THRESHOLDS, SamplingSpec
from gm_tuner.robust.multipliers import MULTIPLIER_NAMES, ClosedLoopFamily

from hsv_bringup import robust_figures

# Enough for a zero-failure probability bound below 1e-3 at 95 % (two-sided CP: n >= 3688).
MONTE_CARLO_SAMPLES = 3700
MONTE_CARLO_DURATION = None  # s; None: the scenario's 100 s (tests shorten it)
ALL_SPREAD = 0.2  # uniform +-20 % on all nine multipliers
SEED = 13
GAIN_SETS = ('paper', 'tuned-integral')
STABILITY = Region(alpha=0.0)
# Progress messages the section sends: per gain set, intervals, domains, two Monte Carlo runs.
PROGRESS_STEPS = 4 * len(GAIN_SETS)


def _end(end):
    if end.reason == 'unbounded':
        return '0' if end.value == 0.0 else 'inf'
    if end.reason != 'crossing':
        return f'{end.value:.4g} ({end.reason})'
    return f'{end.value:.4g}'


def _first_out(c):
    parts = []
    for label, end in (('low', c.lower), ('high', c.upper)):
        if end.reason == 'crossing':
            parts.append(f'{label}: {end.part} {end.frequency:.3g} rad/s, zeta {end.damping:.2g}')
    return '; '.join(parts) or '-'


def _probability(entry: Mapping[str, Any]) -> str:
    low, high = entry['ci95']
    return f'{entry["probability"]:.4g} [{low:.2g}, {high:.2g}]'


def robustness_section(
    gain_sets: Mapping[str, Any],
    out: pathlib.Path,
    progress: Callable[[str], object] | None = None,
) -> tuple[list[str], list[tuple[str, str]]]:
    """(markdown lines, [(figure name, caption)]) for the gain sets named in GAIN_SETS."""
    lines = [
        '## Robustness over the model uncertainty',
        '',
        "The paper's claim: the loop tolerates 50 % errors in CL and CD (its Fig. 9, four "
        'corner runs). Below, for each gain set: the exact guarded interval of each '
        'multiplier (k = 1 nominal; the interval is over all k > 0) on the continuous-time '
        'linear closed loop (altitude mode, 7-state plant with the engine), at the nominal '
        'trim (pencil zeros) and re-trimmed at the same V, h (Chebyshev search, ends '
        "marked 'trim' where the vehicle has no level trim), for the stability region "
        f'Re s < 0 and the performance region {OUTER_REGION.describe()}; the pole that '
        'leaves first at each end; the +-50 % CL-CD box verdict; and Monte Carlo of the '
        'nonlinear, sampled, limited loop (100 s altitude-velocity scenario).',
        '',
    ]
    figures = []
    for name in GAIN_SETS:
        gains = gain_sets[name]
        exact, retrimmed = ClosedLoopFamily(gains), ClosedLoopFamily(gains, 'retrimmed')
        if progress:
            progress(f'robustness: intervals of the nine multipliers, {name} gains')
        lines += [
            f'### {name} gains',
            '',
            '| multiplier | stability (nominal trim) | first pole out | stability '
            '(re-trimmed) | performance (nominal trim) | first pole out |',
            '|---|---|---|---|---|---|',
        ]
        for multiplier in MULTIPLIER_NAMES:
            s = cert.exact_interval(exact, multiplier, STABILITY)
            r = cert.chebyshev_interval(retrimmed, multiplier, STABILITY)
            p = cert.exact_interval(exact, multiplier, OUTER_REGION)
            lines.append(
                f'| {multiplier} | ({_end(s.lower)}, {_end(s.upper)}) | {_first_out(s)} | '
                f'({_end(r.lower)}, {_end(r.upper)}) | ({_end(p.lower)}, {_end(p.upper)}) | '
                f'{_first_out(p)} |'
            )
        if progress:
            progress(f'robustness: CL-CD domains, {name} gains')
        domains = [
            two_parameter_domain(exact, ('cl_scale', 'cd_scale'), region)
            for region in (STABILITY, OUTER_REGION)
        ]
        verdicts = ', '.join(
            f'{d.region.describe()}: {"certified inside" if d.box_certified else "NOT inside"}'
            for d in domains
        )
        figure = f'robust_domain_{name}.png'
        robust_figures.plot_domain(exact, domains, out / figure, f'CL-CD domain, {name} gains')
        figures.append((figure, f'CL-CD domain and the +-50 % box, {name} gains'))
        lines += [
            '',
            f'+-50 % CL-CD box: {verdicts} (exact on its edges and on {domains[0].lines} '
            'lines across it; an eigenvalue grid over the box agrees).',
            '',
            '| Monte Carlo | samples | P(unstable) [95 % CI] | P(any requirement violated) | '
            'certificate wrong (stable/unstable) |',
            '|---|---|---|---|---|',
        ]
        for label, spec in (
            (
                'CL, CD uniform +-50 %',
                SamplingSpec(('cl_scale', 'cd_scale'), 'uniform', 0.5, MONTE_CARLO_SAMPLES, SEED),
            ),
            (
                f'all nine uniform +-{ALL_SPREAD * 100:.0f} %',
                SamplingSpec(MULTIPLIER_NAMES, 'uniform', ALL_SPREAD, MONTE_CARLO_SAMPLES, SEED),
            ),
        ):
            if progress:
                progress(f'robustness: Monte Carlo {label}, {name} gains')
            summary = run_montecarlo(spec, gains, duration=MONTE_CARLO_DURATION).summary
            agreement = summary['certificate']
            lines.append(
                f'| {label} | {summary["samples"]} | {_probability(summary["unstable"])} | '
                f'{_probability(summary["any_requirement"])} | '
                f'{agreement["predicted_stable_but_unstable"]} / '
                f'{agreement["predicted_unstable_but_stable"]} |'
            )
        lines.append('')
    thresholds = ', '.join(f'{k} {v:g}' for k, v in DEFAULT_THRESHOLDS.items())
    lines += [
        f'Requirements (SI): {thresholds}. The certificate column counts samples whose '
        'nominal-trim linear loop was stable but the nonlinear run left the envelope, and the '
        'reverse. Reproduce: `hsv robust interval|domain|montecarlo --gains NAME`.',
        '',
    ]
    return lines, figures


__all__ = ['robustness_section']
