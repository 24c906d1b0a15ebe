"""Two-multiplier domains: where in the (k1, k2) plane the poles stay in a region (item 2).

On the nominal-trim linearization the closed-loop matrix is affine in each multiplier's
variable t (k, or 1 / k for mass and inertia); for a pair that enters the equations in
separate terms (CL and CD: lift and drag) it is jointly affine,

    A(t1, t2) = A0 + t1 A1 + t2 A2                                     (checked, no t1 t2 term)

so along any straight line of the (t1, t2) plane the guardian map is a polynomial whose
zeros are pencil eigenvalues (:func:`gm_tuner.intervals.map_zeros`). This gives, exactly:

- the zero curves, traced on lines k1 = const (every zero in k2 on each line);
- the distance from the nominal point (1, 1) to the domain boundary along rays;
- the verdict on a box [lo1, hi1] x [lo2, hi2]: *certified* means the nominal point is
  inside and the guardian map has no zero on the four edges and on every one of
  ``lines`` vertical lines across the box (each an exact 1-D statement). Between the lines
  the claim rests on there being no island of the zero set narrower than the line spacing
  that touches neither an edge nor a line; the eigenvalue check of a grid over the box
  backs it up.
"""

import dataclasses
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from ..intervals import closed_loop_eigenvalues, guarded_interval_with_limits, map_zeros
from ..region import Region
from .multipliers import (
    RECIPROCAL,
    ClosedLoopFamily,
    MultiplierError,
    check_range,
    to_multiplier,
    to_variable,
)

AFFINE_TOL = 1e-9


def joint_affine(
    family: ClosedLoopFamily, first: str, second: str
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """(A0, A1, A2) with A = A0 + t1 A1 + t2 A2; MultiplierError if not jointly affine."""
    if first == second:
        raise MultiplierError(f'the two multipliers must differ, not {first} twice')

    def at(t1: float, t2: float) -> npt.NDArray[np.float64]:
        return family.matrix({first: to_multiplier(first, t1), second: to_multiplier(second, t2)})

    base = at(1.0, 1.0)
    A1 = at(2.0, 1.0) - base
    A2 = at(1.0, 2.0) - base
    A0 = base - A1 - A2
    mismatch = np.linalg.norm(at(2.0, 2.0) - (A0 + 2.0 * A1 + 2.0 * A2))
    scale = np.linalg.norm(A0) + np.linalg.norm(A1) + np.linalg.norm(A2)
    # mutants: equivalent Gt -> GtE (differs only at a mismatch of exactly 1e-9 of the scale)
    if mismatch > AFFINE_TOL * scale:
        raise MultiplierError(
            f'the closed loop is not jointly affine in {first} and {second} (they multiply '
            f'each other, relative mismatch {mismatch / scale:.2g}); choose another pair'
        )
    return A0, A1, A2


@dataclasses.dataclass(frozen=True)
class Domain:
    """The zero curves, ray distances and box verdict of one pair (see the module doc)."""

    multipliers: tuple
    region: Region
    curves: np.ndarray  # (m, 2) points (k1, k2) where a factor vanishes
    rays: list  # dicts: angle (rad), direction (k1, k2), distance, boundary point, part
    box: tuple  # ((lo1, hi1), (lo2, hi2))
    box_certified: bool
    box_edge_zeros: list  # points on the box edges where the map vanishes
    box_line_zeros: int  # zeros found on the vertical lines inside the box
    lines: int
    grid_inside_fraction: float  # of the eigenvalue grid over the box
    grid_agrees: bool  # every grid point of the box inside the region iff certified

    def as_dict(self) -> dict[str, Any]:
        return {
            'multipliers': list(self.multipliers),
            'region': self.region.as_dict(),
            'region_text': self.region.describe(),
            'rays': self.rays,
            'box': [list(b) for b in self.box],
            'box_certified': self.box_certified,
            'box_edge_zeros': self.box_edge_zeros,
            'box_line_zeros': self.box_line_zeros,
            'lines': self.lines,
            'grid_inside_fraction': self.grid_inside_fraction,
            'grid_agrees': self.grid_agrees,
        }


def _zeros_on_line(A0, A1, A2, origin, direction, region):
    """Parameters s of the zeros of the map along t = origin + s direction (t-plane)."""
    base = A0 + origin[0] * A1 + origin[1] * A2
    slope = direction[0] * A1 + direction[1] * A2
    return map_zeros(base, slope, region).gains, base, slope


def _segment_zeros(A0, A1, A2, region, names, k_start, k_end):
    """Points (k1, k2) on the straight k-segment from k_start to k_end where the map vanishes.

    Edges of a box are straight in t only where each multiplier is linear or held fixed
    along them, which is the case for axis-parallel edges.
    """
    t_start = np.array([to_variable(n, k) for n, k in zip(names, k_start, strict=True)])
    t_end = np.array([to_variable(n, k) for n, k in zip(names, k_end, strict=True)])
    s, _, _ = _zeros_on_line(A0, A1, A2, t_start, t_end - t_start, region)
    points = []
    for value in s[(s >= 0.0) & (s <= 1.0)]:
        t = t_start + value * (t_end - t_start)
        points.append([to_multiplier(n, ti) for n, ti in zip(names, t, strict=True)])
    return points


def two_parameter_domain(
    family: ClosedLoopFamily,
    names: tuple[str, str],
    region: Region,
    box: tuple[tuple[float, float], ...] = ((0.5, 1.5), (0.5, 1.5)),
    plot_range: tuple[tuple[float, float], ...] = ((0.05, 5.0), (0.05, 5.0)),
    lines: int = 101,
    rays: int = 24,
    grid: int = 41,
) -> Domain:
    """The domain of the pair ``names`` on the nominal-trim ``family`` (module doc)."""
    if family.linearization != 'nominal-trim':
        raise MultiplierError('two-parameter domains use the nominal-trim linearization')
    first, second = names
    box = tuple(check_range(n, *b) for n, b in zip(names, box, strict=True))
    plot_range = tuple(check_range(n, *b) for n, b in zip(names, plot_range, strict=True))
    A0, A1, A2 = joint_affine(family, first, second)
    nominal = closed_loop_eigenvalues(A0 + A1 + A2, np.zeros_like(A0), 0.0)
    if not region.contains(nominal):
        raise MultiplierError(
            f'the nominal closed loop is outside the region ({region.describe()})'
        )

    # Zero curves: every zero on lines k1 = const (in k2) and k2 = const (in k1).
    curves = []
    for axis, (fixed_name, free_name) in enumerate(((first, second), (second, first))):
        along = (A2, A1)[axis]
        across = (A1, A2)[axis]
        low, high = plot_range[axis]
        for k_fixed in np.linspace(low, high, lines):
            t_fixed = to_variable(fixed_name, k_fixed)
            for t_free in map_zeros(A0 + t_fixed * across, along, region).gains:
                if free_name in RECIPROCAL and t_free <= 0.0:
                    continue
                k_free = to_multiplier(free_name, t_free)
                if plot_range[1 - axis][0] <= k_free <= plot_range[1 - axis][1]:
                    curves.append((k_fixed, k_free) if axis == 0 else (k_free, k_fixed))

    # Rays from the nominal point, in the k-plane: straight in t only for linear pairs, so
    # the distance is taken along the t-line through (1, 1) with the same direction.
    ray_list = []
    for angle in np.linspace(0.0, 2.0 * math.pi, rays, endpoint=False):
        direction = np.array([math.cos(angle), math.sin(angle)])
        base = A0 + A1 + A2
        slope = direction[0] * A1 + direction[1] * A2
        (s_minus, s_plus), (_, part) = guarded_interval_with_limits(base, slope, 0.0, region)
        # The boundary point as it lies: a crossing at a multiplier <= 0 (beyond the physical
        # vehicle) is given by its value and marked, not written as an infinity, which would
        # read as "no boundary"; infinite only at t = 0 of a reciprocal multiplier.
        point, physical = None, None
        if math.isfinite(s_plus):
            t = np.array([1.0, 1.0]) + s_plus * direction
            point = [
                to_multiplier(n, ti) if ti != 0.0 or n not in RECIPROCAL else math.inf
                for n, ti in zip(names, t, strict=True)
            ]
            physical = bool(np.all(t > 0.0))
        ray_list.append(
            {
                'angle_deg': math.degrees(angle),
                'direction': direction.tolist(),
                'distance': s_plus,
                'boundary_point': point,
                'physical': physical,
                'part': part,
            }
        )

    # The box: its four edges, then vertical lines across it.
    (lo1, hi1), (lo2, hi2) = box
    corners = [(lo1, lo2), (hi1, lo2), (hi1, hi2), (lo1, hi2)]
    edge_zeros = []
    for a, b in zip(corners, corners[1:] + corners[:1], strict=True):
        edge_zeros += _segment_zeros(A0, A1, A2, region, names, a, b)
    line_zeros = 0
    for k1 in np.linspace(lo1, hi1, lines):
        line_zeros += len(_segment_zeros(A0, A1, A2, region, names, (k1, lo2), (k1, hi2)))
    certified = not edge_zeros and line_zeros == 0
    # Eigenvalue grid over the box (independent check).
    k1s, k2s = np.meshgrid(np.linspace(lo1, hi1, grid), np.linspace(lo2, hi2, grid))
    t1s = np.vectorize(lambda k: to_variable(first, k))(k1s)
    t2s = np.vectorize(lambda k: to_variable(second, k))(k2s)
    stack = A0 + t1s[..., None, None] * A1 + t2s[..., None, None] * A2
    inside = region.contains(np.linalg.eigvals(stack))
    fraction = float(np.mean(inside))
    return Domain(
        multipliers=tuple(names),
        region=region,
        curves=np.array(curves).reshape(-1, 2),
        rays=ray_list,
        box=box,
        box_certified=bool(certified),
        box_edge_zeros=[list(map(float, p)) for p in edge_zeros],
        box_line_zeros=int(line_zeros),
        lines=int(lines),
        grid_inside_fraction=fraction,
        grid_agrees=bool(certified == bool(np.all(inside))),
    )


def membership_grid(
    family: ClosedLoopFamily,
    names: tuple[str, str],
    region: Region,
    plot_range: tuple[tuple[float, float], tuple[float, float]],
    points: int = 121,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """(k1 grid, k2 grid, inside (points, points)) by eigenvalues, for the figure's shading."""
    A0, A1, A2 = joint_affine(family, *names)
    (low1, high1), (low2, high2) = plot_range
    k1 = np.linspace(low1, high1, points)
    k2 = np.linspace(low2, high2, points)
    K1, K2 = np.meshgrid(k1, k2)
    T1 = np.vectorize(lambda k: to_variable(names[0], k))(K1)
    T2 = np.vectorize(lambda k: to_variable(names[1], k))(K2)
    inside = np.asarray(
        region.contains(np.linalg.eigvals(A0 + T1[..., None, None] * A1 + T2[..., None, None] * A2))
    )
    return k1, k2, inside
