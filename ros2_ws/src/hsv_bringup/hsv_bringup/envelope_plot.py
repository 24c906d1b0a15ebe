"""PNG figures of the flight envelope: the trim map and what is drawn over it.

One drawing function serves ``hsv envelope`` (trim map, guarded domain of fixed gains),
``hsv schedule`` (design points, check grid) and the maneuver report (trajectory). Axes: speed
(m/s) horizontally, altitude (km) vertically.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable, Iterable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from gm_tuner.cell_certificate import ScheduleCertificate
    from gm_tuner.guarded_domain import GuardedDomain
    from hsv_sim.trim_map import TrimMap
    from matplotlib.axes import Axes

STATUS_STYLE = {
    'lift': ('#d62728', 'x', 'no trim: lift < weight'),
    'throttle': ('#ff7f0e', 'x', 'no trim: throttle beyond [0, 2]'),
    'elevator': ('#9467bd', 'x', 'no trim: elevator beyond its limits'),
}


def _pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def draw_trim_map(ax: Axes, trim_map: TrimMap, shade: str = 'beta') -> None:
    """Trimmed region shaded by the trim throttle (or alpha, deg); untrimmed points crossed."""
    speeds, altitudes_km = trim_map.speeds, trim_map.altitudes / 1000.0
    values = trim_map.beta if shade == 'beta' else np.degrees(trim_map.alpha)
    if speeds.size > 1 and altitudes_km.size > 1:
        mesh = ax.pcolormesh(
            speeds, altitudes_km, values.T, shading='nearest', cmap='Greys', alpha=0.45
        )
        colorbar = ax.figure.colorbar(mesh, ax=ax, pad=0.01)
        colorbar.set_label('trim throttle beta (-)' if shade == 'beta' else 'trim alpha (deg)')
    for status, (color, marker, label) in STATUS_STYLE.items():
        i, j = np.nonzero(trim_map.status == status)
        if i.size:
            ax.scatter(speeds[i], altitudes_km[j], c=color, marker=marker, s=18, label=label)
    ax.set_xlabel('speed V (m/s)')
    ax.set_ylabel('altitude h (km)')


def draw_guarded(
    ax: Axes,
    domain: GuardedDomain,
    color: str = '#2ca02c',
    label: str = 'guarded domain of the gains',
) -> None:
    """Guarded segments of every grid line (ends: guardian-map zeros) and guarded points."""
    first = True
    for line in domain.speed_lines + domain.altitude_lines:
        for low, high, inside in line.segments:
            if not inside:
                continue
            if line.axis == 'V':
                xs, ys = [low, high], [line.fixed / 1000.0] * 2
            else:
                xs, ys = [line.fixed] * 2, [low / 1000.0, high / 1000.0]
            ax.plot(
                xs,
                ys,
                color=color,
                lw=2.5,
                alpha=0.8,
                marker='|',
                ms=6,
                label=label if first else None,
            )
            first = False
    i, j = np.nonzero(domain.inside)
    ax.scatter(domain.speeds[i], domain.altitudes[j] / 1000.0, s=14, c=color, zorder=3)


def draw_abscissa(
    ax: Axes, speeds: np.ndarray, altitudes: np.ndarray, values: np.ndarray, label: str
) -> None:
    """Largest real part of the closed-loop poles (rad/s) at each grid point, coloured around
    0 (red: unstable), the points with a pole in Re s >= 0 ringed."""
    from matplotlib.colors import TwoSlopeNorm

    i, j = np.nonzero(np.isfinite(values))
    if not i.size:
        return
    finite = values[i, j]
    norm = TwoSlopeNorm(0.0, min(finite.min(), -1e-6), max(finite.max(), 1e-6))
    dots = ax.scatter(
        speeds[i], altitudes[j] / 1000.0, c=finite, cmap='coolwarm', norm=norm, s=30, zorder=4
    )
    colorbar = ax.figure.colorbar(dots, ax=ax, pad=0.01)
    colorbar.set_label(f'{label}: max Re s of the closed loop (rad/s)')
    unstable = finite >= 0.0
    if unstable.any():
        ax.scatter(
            speeds[i[unstable]],
            altitudes[j[unstable]] / 1000.0,
            s=70,
            facecolors='none',
            edgecolors='#d62728',
            zorder=4,
            label=f'{label}: unstable closed loop',
        )


def draw_achieved_regions(
    ax: Axes, designs: Iterable[Any], labels: Sequence[str], stage: str = 'pitch'
) -> None:
    """Design points coloured by the decay rate (alpha, rad/s) of ``stage``'s region achieved
    there: stars where the preset's regions were met, diamonds where a region was loosened."""
    if stage not in labels:
        return
    index = labels.index(stage)
    done = [d for d in designs if d.gains is not None and d.regions[index] is not None]
    if not done:
        return
    values = np.array([d.regions[index].alpha for d in done])
    low, high = values.min(), values.max()
    for marker, adapted, label in (('*', False, 'preset regions met'), ('D', True, 'adapted')):
        chosen = [k for k, d in enumerate(done) if bool(d.adapted) == adapted]
        if not chosen:
            continue
        dots = ax.scatter(
            [done[k].speed for k in chosen],
            [done[k].altitude / 1000.0 for k in chosen],
            c=values[chosen],
            cmap='viridis_r',
            vmin=low,
            vmax=high if high > low else low + 1e-6,
            marker=marker,
            s=140 if marker == '*' else 60,
            edgecolors='k',
            zorder=5,
            label=f'design point: {label}',
        )
    colorbar = ax.figure.colorbar(dots, ax=ax, pad=0.01)
    colorbar.set_label(f'achieved {stage} region: Re s < alpha (rad/s)')


def draw_mesh(ax: Axes, schedule: Any) -> None:
    """The triangles of a schedule's refined cells (thin lines; h in km)."""
    if not len(schedule.mesh_triangles):
        return
    ax.triplot(
        schedule.node_speeds,
        schedule.node_altitudes / 1000.0,
        schedule.mesh_triangles,
        color='0.35',
        linewidth=0.5,
        zorder=4,
        label=f'refined cells: {len(schedule.mesh_triangles)} triangles',
    )


CERTIFICATE_STYLE = {
    'certified': ('#2ca02c', 'certified: the guardian maps vanish nowhere, poles inside'),
    'crossing': ('#d62728', 'a pole crosses its region boundary in the piece'),
    'outside': ('#ff7f0e', 'certified outside: a pole outside its region all over'),
    'unresolved': ('#7f7f7f', 'not resolved at the finest piece'),
    'boundary': ('#bcbd22', 'cut by the trim boundary at the finest piece'),
}


def draw_certificate(ax: Axes, certificate: ScheduleCertificate) -> None:
    """The pieces of every cell of a schedule's certificate
    (gm_tuner.cell_certificate.ScheduleCertificate), shaded by their status: rectangles of
    the plain cells, the pieces of the triangulated cells' triangles (their polygons)."""
    from matplotlib.patches import Polygon

    labelled = set()
    for piece in certificate.pieces():
        if piece.status not in CERTIFICATE_STYLE:
            continue
        color, label = CERTIFICATE_STYLE[piece.status]
        corners = np.asarray(piece.polygon, dtype=float) / (1.0, 1000.0)  # altitude in km
        ax.add_patch(
            Polygon(
                corners,
                closed=True,
                facecolor=color,
                edgecolor=color,
                alpha=0.25,
                linewidth=0.5,
                label=None if piece.status in labelled else f'cell piece: {label}',
                zorder=2,
            )
        )
        labelled.add(piece.status)


def draw_design_points(
    ax: Axes,
    speeds: Sequence[float],
    altitudes: Sequence[float],
    label: str = 'design points (syntheses)',
) -> None:
    ax.scatter(
        speeds,
        np.asarray(altitudes) / 1000.0,
        marker='*',
        s=140,
        c='#1f77b4',
        edgecolors='k',
        zorder=5,
        label=label,
    )


def save_envelope_figure(
    path: str | pathlib.Path,
    trim_map: TrimMap,
    title: str,
    layers: Iterable[Callable[[Axes], None]] = (),
) -> str | pathlib.Path:
    """Write the trim map with ``layers`` (callables ax -> None) drawn over it; returns path."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.5, 6.2))
    draw_trim_map(ax, trim_map)
    for layer in layers:
        layer(ax)
    ax.set_title(title, fontsize=10)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=8, loc='lower right')
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
