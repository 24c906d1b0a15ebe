"""Named gain sets for the command line and the report: the paper's, the tuner's, or a file.

- 'paper': the published gains (docs/control_law.md), PD outer loops, Ki_h = Ki_V = 0;
- 'tuned': the guardian-map tuner's cascade of the paper (package gm_tuner, docs/tuning.md);
- 'tuned-integral': integral action in the altitude and velocity loops (an extension of
  this project, docs/paper_deviations.md): the paper's gains, with Ki_h, Kp_V and Ki_V set by the
  guardian-map iteration (gm_tuner) on the outer stage (7-state model with the engine and
  the h, V integrators) in the project's outer region gm_tuner.presets.OUTER_REGION
  (Re s < -0.01, damping > 0.4, |s| < 6). See :func:`integral_gains` for why these three;
- anything else is the path of a gains file (ROS 2 parameter file, read as the controller
  node reads it); gains absent from the file keep the paper's values.
"""

import functools

from hsv_controller.gains import PAPER_GAINS, Gains, load_gains

PRESETS = ('paper', 'tuned', 'tuned-integral')


class GainsError(ValueError):
    """The gain set cannot be had: unknown file, malformed file, or tuner failure."""


def _tuner():
    try:
        from gm_tuner import cascade, iteration, presets, stages
    except ImportError:
        raise GainsError(
            'tuned gains need the guardian-map tuner (package gm_tuner), which is not installed'
        ) from None
    return cascade, iteration, presets, stages


@functools.cache
def tuned_gains() -> Gains:
    """The tuner's ``paper`` cascade at the paper's flight condition (cached per process)."""
    cascade, iteration, _, _ = _tuner()
    try:
        return cascade.tuned_gains(integral=False)
    except iteration.InfeasibleRegionError as exc:
        raise GainsError(f'guardian-map tuning failed: {exc}') from None


@functools.cache
def integral_gains() -> Gains:
    """The integral law: the tuner's ``paper-integral`` preset (cached per process).

    The paper's gains plus integral action, with Ki_h, Kp_V and Ki_V tuned by guardian maps.
    Why not all six outer gains from zero (preset ``paper-integral-all``): the midpoints of
    their guarded intervals give Kp_h ~ 0.0034, which commands ~10 deg of pitch for the 50 m
    step; with CL x0.5 alpha then leaves the envelope (20 deg) within 2.5 s. Keeping the
    paper's Kp_h, Kd_h, Kd_V keeps the paper's altitude response. Why Kp_V as well: with the
    paper's Kp_V = 0.01 no Ki_V puts the velocity integrator's pole left of about
    -0.019 rad/s, and V misses its command by ~0.8 m/s at t = 100 s.
    """
    cascade, iteration, _, _ = _tuner()
    try:
        return cascade.tuned_gains(integral=True)
    except iteration.InfeasibleRegionError as exc:
        raise GainsError(f'guardian-map tuning of the integral law failed: {exc}') from None


def resolve_gains(name: str, namespace: str = '/') -> Gains:
    """The Gains for a preset name or a gains-file path; GainsError with a one-line reason.

    A file is read as the controller node in ``namespace`` reads it (hsv_sim.contract.params_file).
    """
    if name == 'paper':
        return PAPER_GAINS
    if name == 'tuned':
        return tuned_gains()
    if name == 'tuned-integral':
        return integral_gains()
    try:
        return load_gains(name, base=PAPER_GAINS, namespace=namespace)
    except ValueError as exc:
        raise GainsError(f'{exc} (presets: {", ".join(PRESETS)})') from None
