"""``hsv schedule``: gain scheduling over the envelope with guardian maps (docs/scheduling.md).

From the nominal design (4500 m/s, 33.5 km) design points are added where the guarded domain
of the current design ends (along h = h0 and V = V0), designed on the tensor grid of those
breakpoints with the tuner's cascade, and the bilinearly interpolated gains are checked on a
grid twice as fine as the envelope grid. Writes ``schedule.yaml`` (the controller's parameter
file), ``schedule.json`` and ``schedule.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import signal
import sys
from typing import TYPE_CHECKING

import numpy as np
from gm_tuner.defaults import (  # gm_tuner.scheduling imports SciPy
    DEFAULT_MESH_DESIGN,
    DEFAULT_MESH_NODES,
    DEFAULT_MESH_ROUNDS,
    DEFAULT_ROUNDS,
    MESH_DESIGNS,
)

from hsv_bringup.cli import CliError, common
from hsv_bringup.cli.envelope import (
    NOMINAL,
    add_grid_arguments,
    engine_mapper,
    envelope_from_args,
    preset_from_args,
    progress,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'schedule',
        help='schedule the gains over the envelope with guardian maps',
        description='Design points where the guarded domains end, bilinear gains on (V, h), '
        'checked on a grid twice as fine as the envelope grid.',
    )
    add_grid_arguments(parser)
    parser.set_defaults(out='schedule', preset='cascade-integral')
    parser.add_argument(
        '--rounds',
        type=common.bounded('refinement_rounds'),
        default=DEFAULT_ROUNDS,
        help='rounds of whole rows and columns after the first check (default %(default)s)',
    )
    parser.add_argument(
        '--mesh-rounds',
        type=common.bounded('mesh_rounds'),
        default=DEFAULT_MESH_ROUNDS,
        help='then rounds of local refinement: the cells and triangles that fail at their '
        'sample points are bisected and the new nodes designed (default %(default)s)',
    )
    parser.add_argument(
        '--mesh-nodes',
        type=common.bounded('mesh_nodes'),
        default=DEFAULT_MESH_NODES,
        help='no further round once this many mesh nodes are placed (default %(default)s)',
    )
    parser.add_argument(
        '--mesh-design',
        choices=MESH_DESIGNS,
        default=DEFAULT_MESH_DESIGN,
        help="a new mesh node: 'between' one cascade run in the regions halfway between those "
        'of the two nodes whose edge it bisects, from the mean of their gains (a full design '
        "where they are not met), 'ends' the same in the loosest of their regions, 'full' a "
        'full design (default %(default)s)',
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        '--workers',
        type=common.bounded('workers'),
        help='design the nodes on a local Dask cluster of N workers (results identical)',
    )
    where.add_argument('--scheduler', metavar='ADDRESS', help='a running Dask scheduler')
    parser.add_argument(
        '--certify',
        action='store_true',
        help='also certify every cell between the nodes (guardian maps over each cell; '
        'seconds to minutes per cell)',
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from gm_tuner.cell_certificate import certify_schedule
    from gm_tuner.robust.engine import sigterm_raises
    from gm_tuner.scheduling import (
        ScheduleDesignError,
        ScheduleInterrupted,
        design_schedule,
        regions_document,
        without_alternatives,
    )
    from hsv_controller.schedule import save_schedule

    from hsv_bringup import envelope_plot

    chosen = preset_from_args(args)
    envelope = envelope_from_args(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    try:
        # One cluster for every phase (walks, syntheses, checks).
        with sigterm_raises(), engine_mapper(args) as mapper:
            result = design_schedule(
                envelope,
                chosen,
                NOMINAL,
                rounds=args.rounds,
                progress=progress,
                mapper=mapper,
                mesh_rounds=args.mesh_rounds,
                mesh_nodes=args.mesh_nodes,
                mesh_design=args.mesh_design,
            )
            certificate = None
            if args.certify:
                try:
                    certificate = certify_schedule(
                        result.schedule,
                        result.node_regions,
                        without_alternatives(chosen),
                        elevator_limits=envelope.elevator_limits,
                        mapper=mapper,
                        progress=progress,
                    )
                except KeyboardInterrupt as stop:
                    signum = getattr(stop, 'signum', signal.SIGINT)
                    raise ScheduleInterrupted(result.designs, signum) from None
    except ScheduleInterrupted as stop:
        # Keep what finished: every synthesis, in schedule.json.
        document = {'interrupted': True, 'designs': [d.as_dict() for d in stop.designs]}
        (out / 'schedule.json').write_text(json.dumps(document, indent=1))
        print(
            f'hsv: stopped: kept {len(stop.designs)} finished syntheses in {out / "schedule.json"}',
            file=sys.stderr,
        )
        return stop.exit_code
    except (ScheduleDesignError, RuntimeError) as exc:
        raise CliError(str(exc)) from None
    report = result.as_dict()
    check = result.check
    print(
        f'design grid: {result.schedule.shape[0]} speeds x {result.schedule.shape[1]} altitudes '
        f'({result.syntheses} syntheses, {report["failed_syntheses"]} failed, '
        f'{report["adapted_syntheses"]} in adapted regions) against '
        f'{result.envelope_points} trimmed envelope points'
    )
    for design in result.designs:
        if design.gains is None:
            print(
                f'  no design at V {design.speed:g} m/s, h {design.altitude:g} m: {design.reason}'
            )
    print(
        f'check grid {len(check.speeds)} x {len(check.altitudes)} (steps '
        f'{report["check_steps"][0]:g} m/s, {report["check_steps"][1]:g} m): coverage '
        f'{check.coverage:.1%} ({int(check.inside.sum())} of {int(check.trimmed.sum())}); '
        f'in cells with four designed corners {report["coverage_of_designed_cells"]:.1%} '
        f'(of {report["check_points_in_designed_cells"]})'
    )
    for number, done in enumerate(result.mesh_rounds):
        print(
            f'refinement round {number}: {done.failed_samples} of {done.samples} sample points '
            f'fail in {done.failed_elements} cells and triangles; {done.nodes_added} mesh nodes '
            'added'
        )
    print(
        f'mesh: {report["mesh_nodes"]} nodes ({report["mesh_nodes_without_design"]} without a '
        f'design: the mean of their edge), {report["mesh_triangles"]} triangles'
    )
    title = ''
    if certificate is not None:
        report['certificate'] = certificate.as_dict()
        title = f', certified {certificate.certified_fraction:.1%} of the trimmed area'
        print(
            f'certified between the nodes: {certificate.certified_fraction:.1%} of the trimmed '
            f'area ({report["certificate"]["cells_certified"]} of '
            f'{report["certificate"]["cells_trimmed"]} trimmed cells whole; guardian maps over '
            'every cell, a lower bound)'
        )
    save_schedule(out / 'schedule.yaml', result.schedule)
    (out / 'schedule.json').write_text(json.dumps(report, indent=1))
    (out / 'schedule_regions.json').write_text(json.dumps(regions_document(result)))

    def layer(ax: Axes) -> None:
        if certificate is not None:
            envelope_plot.draw_certificate(ax, certificate)
        failing = np.array(check.failures()).reshape(-1, 2)
        ok = np.argwhere(check.inside)
        ax.scatter(
            check.speeds[ok[:, 0]],
            check.altitudes[ok[:, 1]] / 1000.0,
            s=4,
            c='#2ca02c',
            label='check point: all poles in their regions',
        )
        if failing.size:
            ax.scatter(
                failing[:, 0],
                failing[:, 1] / 1000.0,
                s=10,
                c='#d62728',
                marker='s',
                label='check point: a pole outside its region',
            )
        envelope_plot.draw_mesh(ax, result.schedule)
        envelope_plot.draw_achieved_regions(ax, result.designs, result.labels)

    envelope_plot.save_envelope_figure(
        out / 'schedule.png',
        envelope,
        f'Gain schedule: {result.syntheses} syntheses, coverage {check.coverage:.1%} of the '
        f'check grid {len(check.speeds)} x {len(check.altitudes)}{title}',
        [layer],
    )
    print(
        f'wrote {out / "schedule.yaml"}, {out / "schedule.json"}, '
        f'{out / "schedule_regions.json"} and {out / "schedule.png"}'
    )
    return 0
