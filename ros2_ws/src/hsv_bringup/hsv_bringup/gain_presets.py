"""Named gain sets for the command line and the report: the paper's, the tuner's, or a file.

- 'paper': the published gains (SPEC.md section 3), PD outer loops, Ki_h = Ki_V = 0;
- 'tuned': the guardian-map tuner's cascade of the paper (package gm_tuner, SPEC.md 5);
- 'tuned-integral': the same cascade with integral action in the altitude and velocity
  loops (an extension of this project, SPEC.md 3);
- anything else is the path of a gains file (ROS 2 parameter file); gains absent from the
  file keep the paper's values.
"""

import functools

from hsv_controller.gains import PAPER_GAINS, load_gains

PRESETS = ('paper', 'tuned', 'tuned-integral')


class GainsError(ValueError):
    """The gain set cannot be had: unknown file, malformed file, or tuner failure."""


@functools.cache
def tuned_gains(integral=False):
    """Gains of the guardian-map cascade at the paper's flight condition (cached per run)."""
    try:
        from gm_tuner import cascade
    except ImportError:
        raise GainsError(
            'tuned gains need the guardian-map cascade (gm_tuner.cascade), '
            'which this installation does not have yet'
        ) from None
    try:
        return cascade.tuned_gains(integral=integral)
    except ValueError as exc:
        raise GainsError(f'guardian-map tuning failed: {exc}') from None


def resolve_gains(name):
    """The Gains for a preset name or a gains-file path; GainsError with a one-line reason."""
    if name == 'paper':
        return PAPER_GAINS
    if name in ('tuned', 'tuned-integral'):
        return tuned_gains(integral=name == 'tuned-integral')
    try:
        return load_gains(name, base=PAPER_GAINS)
    except ValueError as exc:
        raise GainsError(f'{exc} (presets: {", ".join(PRESETS)})') from None
