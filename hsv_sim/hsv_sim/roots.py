"""Bracketed scalar roots: Brent's method, bit for bit as ``scipy.optimize.brentq``.

The trim needs one bracketed root at every start of the plant, and importing
``scipy.optimize`` costs a node process about half a second of CPU (it loads the whole
optimization library, linear programming included) for a loop of a few dozen flops. This is
the same algorithm as scipy's C ``brentq`` (Brent 1973, "Algorithms for Minimization without
Derivatives", ch. 4, in Charles Harris's formulation), with the same floating-point operations
in the same order, so that it returns the same double (tests/test_roots.py compares the two).
"""

import math
from collections.abc import Callable

# scipy.optimize.brentq's defaults and its smallest accepted relative tolerance (4 eps).
XTOL = 2e-12
RTOL = 4 * 2.220446049250313e-16
MAXITER = 100


def brentq(
    f: Callable[[float], float],
    a: float,
    b: float,
    xtol: float = XTOL,
    rtol: float = RTOL,
    maxiter: int = MAXITER,
) -> float:
    """Root of ``f`` in the bracket [a, b] by Brent's method (inverse quadratic interpolation,
    secant steps and bisection).

    Parameters
    ----------
    f : callable
        f(x) -> float; f(a) and f(b) of opposite signs.
    a, b : float
        The bracket's ends.
    xtol, rtol : float
        The root is returned once it is known to within ``xtol + rtol |x|`` (xtol > 0,
        rtol >= 4 eps, as scipy requires).
    maxiter : int
        Iterations before giving up.

    Returns
    -------
    float
        The root, the same double as ``scipy.optimize.brentq(f, a, b, xtol, rtol, maxiter)``.

    Raises
    ------
    ValueError
        A bad tolerance, f(a) and f(b) of the same sign, or f returning NaN.
    RuntimeError
        No convergence in ``maxiter`` iterations.
    """
    if not xtol > 0.0:
        raise ValueError(f'xtol too small ({xtol:g} <= 0)')
    if not rtol >= RTOL:
        raise ValueError(f'rtol too small ({rtol:g} < {RTOL:g})')

    def value(x: float) -> float:
        y = float(f(x))
        if math.isnan(y):
            raise ValueError(f'the function value at x={x} is NaN; solver cannot continue.')
        return y

    x_previous, x_current = float(a), float(b)
    x_block = f_block = step_previous = step_current = 0.0
    f_previous, f_current = value(x_previous), value(x_current)
    if f_previous == 0.0:
        return x_previous
    if f_current == 0.0:
        return x_current
    if math.copysign(1.0, f_previous) == math.copysign(1.0, f_current):
        raise ValueError('f(a) and f(b) must have different signs')
    for _ in range(maxiter):
        if (
            f_previous != 0.0
            and f_current != 0.0
            and math.copysign(1.0, f_previous) != math.copysign(1.0, f_current)
        ):
            x_block, f_block = x_previous, f_previous
            step_previous = step_current = x_current - x_previous
        if abs(f_block) < abs(f_current):
            # Keep the best estimate in x_current: swap it with the bracket's other end.
            x_previous, x_current, x_block = x_current, x_block, x_current
            f_previous, f_current, f_block = f_current, f_block, f_current
        # The tolerance is 2 delta.
        delta = (xtol + rtol * abs(x_current)) / 2
        bisection = (x_block - x_current) / 2
        if f_current == 0.0 or abs(bisection) < delta:
            return x_current
        if abs(step_previous) > delta and abs(f_current) < abs(f_previous):
            if x_previous == x_block:
                trial = -f_current * (x_current - x_previous) / (f_current - f_previous)
            else:
                # Inverse quadratic interpolation through the three points.
                d_previous = (f_previous - f_current) / (x_previous - x_current)
                d_block = (f_block - f_current) / (x_block - x_current)
                trial = (
                    -f_current
                    * (f_block * d_block - f_previous * d_previous)
                    / (d_block * d_previous * (f_block - f_previous))
                )
            if 2 * abs(trial) < min(abs(step_previous), 3 * abs(bisection) - delta):
                step_previous, step_current = step_current, trial
            else:
                step_previous = step_current = bisection
        else:
            step_previous = step_current = bisection
        x_previous, f_previous = x_current, f_current
        if abs(step_current) > delta:
            x_current += step_current
        else:
            x_current += delta if bisection > 0 else -delta
        f_current = value(x_current)
    raise RuntimeError(f'Failed to converge after {maxiter} iterations, value is {x_current}')
