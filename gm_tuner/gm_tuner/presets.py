"""Tuning presets: which region each stage is tuned against, and the readings adopted.

Regions are Omega(alpha [rad/s], xi [-], omega [rad/s]) (docs/tuning.md).

The paper's stated regions (section 5) and the readings (docs/paper_deviations.md):

- ``k_a_alpha``: stated alpha = 0.01, omega = 10. The midpoint of that guarded interval is
  Ka_alpha = 15.76, not the published 4.0368; omega = 5 reproduces it (4.0402, +0.08 %).
  The ``paper`` preset tunes with omega = 5 and reports the literal region's value beside.
- ``k_a_q``: alpha = -1, xi = 0.35, omega = 10 on the short-period model: 2.1188 (+2.4 %).
- ``pitch``: alpha = -0.02, xi = 0.1, omega = 5, structural zero deflated, engine left out.
  From the published augmentation gains the fixed point is Kp_theta 3.9521 (+0.7 %),
  Ki_theta 13.305 (+1.1 %); from the tuned ones (Ka_q 2.4 % high) it moves to 4.1715
  (+6.3 %) and 13.633 (+3.6 %) (``cascade``).
- ``outer``: the paper states no region. This project uses alpha = -0.01, xi = 0.4,
  omega = 6: every pole of the 7-state loop at least 0.4 damped (the pitch loop's own pair
  sits at ~0.45; xi = 0.5 is not met with the outer gains alone), the slowest pair
  at ~0.47 rad/s and 0.68 damping, and the engine poles (|s| = 5) kept inside the disk.

Upstream gains: ``paper`` tunes each stage with the gains of the stages before it at the
paper's published values (each stage reproduced on its own, the docs/tuning.md reading);
``cascade`` uses the values tuned in the earlier stages (a design from the model alone).
"""

import dataclasses
from collections.abc import Mapping, Sequence

from hsv_controller.gains import PAPER_GAINS
from hsv_controller.loops import LawDefinition

from hsv_controller import loops

from .region import Region

# The stages and the gains each tunes by default follow from the law's definition (the
# paper's: 'k_a_alpha', 'k_a_q', 'pitch', 'outer'; pitch tunes Kp_theta, Ki_theta, outer the PD
# gains). The presets below are the paper's stages, on the law the programs fly.
stage_gains = loops.LAW.stage_gains
OUTER_WITH_INTEGRALS = ('kp_h', 'kd_h', 'ki_h', 'kp_v', 'kd_v', 'ki_v')
# The integral law (an extension, docs/paper_deviations.md): the paper's gains, with Ki_h, Kp_V and
# Ki_V tuned in the outer region.
INTEGRAL_LAW_GAINS = ('ki_h', 'kp_v', 'ki_v')
OUTER_INTEGRAL_GAINS = ('ki_h', 'ki_v')
UPSTREAM_CHOICES = ('published', 'tuned')

# The paper's stated regions, section 5 (the first one literally).
LITERAL_REGIONS = {
    'k_a_alpha': Region(alpha=0.01, omega=10.0),
    'k_a_q': Region(alpha=-1.0, xi=0.35, omega=10.0),
    'pitch': Region(alpha=-0.02, xi=0.1, omega=5.0),
}
REPRODUCTION_REGION_K_A_ALPHA = Region(alpha=0.01, omega=5.0)
OUTER_REGION = Region(alpha=-0.01, xi=0.4, omega=6.0)


@dataclasses.dataclass(frozen=True)
class StageSpec:
    """How one stage is tuned.

    Attributes
    ----------
    stage : str
        One of the law's stage_names.
    region : Region or None
        Target region; None holds the stage's gains at ``fixed`` (reported, not tuned).
    gain_names : tuple of str
        Gains tuned, in sweep order.
    fixed : dict
        Gain values held when ``region`` is None.
    alternatives : dict
        label -> Region tuned for the report only (e.g. the literal region).
    note : str
        The reading adopted, in words.
    """

    stage: str
    region: Region | None
    gain_names: tuple
    fixed: dict = dataclasses.field(default_factory=dict)
    alternatives: dict = dataclasses.field(default_factory=dict)
    note: str = ''


@dataclasses.dataclass(frozen=True)
class Preset:
    """A named set of stage specifications and the upstream-gains rule."""

    name: str
    description: str
    stages: tuple
    upstream: str
    # The law whose stages it tunes (their gains, models and integrators).
    law: LawDefinition = dataclasses.field(default=loops.LAW, repr=False, compare=False)

    def with_regions(self, regions: Mapping[str, Region]) -> 'Preset':
        """Copy with the target region of some stages replaced ({stage: Region})."""
        names = self.law.stage_names
        unknown = sorted(set(regions) - set(names))
        if unknown:
            raise ValueError(f'unknown stage(s) {unknown}; stages are {list(names)}')
        stages = tuple(
            _user_region(spec, regions[spec.stage], self.law) if spec.stage in regions else spec
            for spec in self.stages
        )
        return dataclasses.replace(self, stages=stages)


def stage_label(spec: StageSpec, specs: Sequence[StageSpec]) -> str:
    """A stage's name in reports, with its gains where ``specs`` tune the same stage twice."""
    if sum(1 for other in specs if other.stage == spec.stage) < 2:
        return spec.stage
    return f'{spec.stage} ({", ".join(spec.gain_names)})'


def _user_region(spec, region, law):
    # A stage held at fixed gains becomes a tuned one with its default gains.
    gain_names = spec.gain_names if spec.region is not None else law.stage_gains(spec.stage)
    return dataclasses.replace(
        spec, region=region, gain_names=gain_names, fixed={}, alternatives={}, note='user region'
    )


def _paper_inner_stages():
    return (
        StageSpec(
            'k_a_alpha',
            REPRODUCTION_REGION_K_A_ALPHA,
            stage_gains('k_a_alpha'),
            alternatives={'literal region (alpha 0.01, omega 10)': LITERAL_REGIONS['k_a_alpha']},
            note='omega = 5 reproduces the published 4.0368; the stated omega = 10 gives ~15.7',
        ),
        StageSpec('k_a_q', LITERAL_REGIONS['k_a_q'], stage_gains('k_a_q'), note='stated region'),
        StageSpec('pitch', LITERAL_REGIONS['pitch'], stage_gains('pitch'), note='stated region'),
    )


def _outer_tuned(gain_names=None):
    gain_names = stage_gains('outer') if gain_names is None else gain_names
    return StageSpec('outer', OUTER_REGION, gain_names, note='project region (paper states none)')


def _outer_published():
    # Ki_h = Ki_V = 0: the PD structure, without the h and V integrators.
    held = stage_gains('outer') + ('ki_h', 'ki_v')
    fixed = {name: PAPER_GAINS[name] for name in held}
    return StageSpec(
        'outer', None, stage_gains('outer'), fixed=fixed, note='published gains, not tuned'
    )


def _published(stage):
    fixed = {name: PAPER_GAINS[name] for name in stage_gains(stage)}
    return StageSpec(stage, None, stage_gains(stage), fixed=fixed, note='published gains')


def _outer_integral_law():
    held = {name: PAPER_GAINS[name] for name in ('kp_h', 'kd_h', 'kd_v')}
    return StageSpec(
        'outer',
        OUTER_REGION,
        INTEGRAL_LAW_GAINS,
        fixed=held,
        note="integral law: the paper's Kp_h, Kd_h, Kd_V held; Ki_h, Kp_V, Ki_V tuned",
    )


def _outer_integrals():
    return StageSpec(
        'outer',
        OUTER_REGION,
        OUTER_INTEGRAL_GAINS,
        note='Ki_h, Ki_V tuned with the tuned PD gains held: h and V integrators closed',
    )


PRESETS = {
    preset.name: preset
    for preset in (
        Preset(
            'paper',
            "paper's regions (Ka_alpha with omega = 5), upstream gains at the published values, "
            'outer PD loops tuned in the project region',
            _paper_inner_stages() + (_outer_tuned(),),
            upstream='published',
        ),
        Preset(
            'cascade',
            'same regions, each stage tuned with the gains tuned before it',
            _paper_inner_stages() + (_outer_tuned(),),
            upstream='tuned',
        ),
        Preset(
            'cascade-integral',
            'cascade, then the outer integral gains Ki_h and Ki_V tuned in the outer region with '
            'the PD gains held (ramps followed without a standing lag; the schedule default)',
            _paper_inner_stages() + (_outer_tuned(), _outer_integrals()),
            upstream='tuned',
        ),
        Preset(
            'paper-published-outer',
            'paper preset with the published outer gains (Kp_h 0.001, Kd_h 0.004, '
            'Kp_V 0.01, Kd_V 0.005, Ki 0)',
            _paper_inner_stages() + (_outer_published(),),
            upstream='published',
        ),
        Preset(
            'paper-integral',
            "the integral law: the paper's published gains, with Ki_h, Kp_V and Ki_V tuned in "
            'the project outer region (an extension: it removes the offsets that CL/CD '
            'errors leave with the PD law)',
            tuple(_published(stage) for stage in ('k_a_alpha', 'k_a_q', 'pitch'))
            + (_outer_integral_law(),),
            upstream='published',
        ),
        Preset(
            'paper-integral-all',
            'paper preset with all six outer gains tuned from zero (PID outer loops); for '
            'comparison: its Kp_h drives alpha out of the envelope with CL x0.5',
            _paper_inner_stages() + (_outer_tuned(OUTER_WITH_INTEGRALS),),
            upstream='published',
        ),
    )
}


def preset(name: str) -> Preset:
    """The named preset, or ValueError listing the choices."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f'unknown preset {name!r}; choose one of {sorted(PRESETS)}') from None
