"""Scheduling variables compared by measurement (docs/scheduling.md): syntheses against the
check result, for (V, h), (V, qbar) and (Mach, qbar).

    .venv/bin/python benchmarks/bench_schedule_variables.py --small --workers 2
    .venv/bin/python benchmarks/bench_schedule_variables.py --json

For each pair the design grid is a tensor grid of the pair's variables over the box that
holds the trimmed envelope points (mapped to those variables), refined by midpoints (2, 3, 5
... nodes per axis, nested: every level reuses the designs of the one before). Every node is
designed at its flight condition (gm_tuner.scheduling.design_point), the gains are
interpolated bilinearly in the pair's variables, and checked on the same (V, h) check grid
(the envelope grid with its midpoints) against the regions of their cell's corners. Printed
per pair and level: the syntheses made so far (those at a trimmed condition in brackets), the
nodes, and the coverage of the trimmed check points.
"""

import argparse
import functools
import json

import numpy as np
from gm_tuner.presets import preset
from gm_tuner.robust.engine import cluster, map_ordered
from gm_tuner.scheduling import (
    Designer,
    build_schedule,
    check_schedule,
    refined_axis,
    without_alternatives,
)
from gm_tuner.scheduling_variables import PAIRS, VariableDesigner, variables
from hsv_bringup.cli.envelope import DEFAULT_ALTITUDES, DEFAULT_SPEEDS
from hsv_controller.controller import ActuatorLimits
from hsv_sim.dynamics import Model
from hsv_sim.trim_map import grid_axis, trim_map

SMALL = ((3500.0, 5500.0, 500.0), (31000.0, 37000.0, 1500.0))


def level_axes(low, high, levels):
    """Axes with 2, 3, 5, ... nodes on [low, high], each the one before with its midpoints."""
    axis = np.array([low, high])
    for _ in range(levels):
        yield axis
        axis = refined_axis(axis)


def measure(pair, envelope, chosen, model, mapper, levels):
    """Rows (level nodes, syntheses, trimmed syntheses, coverage) of one pair."""
    trimmed = [
        pair.forward(v, h)
        for i, v in enumerate(envelope.speeds)
        for j, h in enumerate(envelope.altitudes)
        if envelope.trimmed[i, j]
    ]
    xs, ys = np.array(trimmed).T
    designer = Designer(chosen, model, mapper=mapper)
    nodes = VariableDesigner(designer, pair)
    check_speeds, check_altitudes = refined_axis(envelope.speeds), refined_axis(envelope.altitudes)
    rows = []
    for x_axis, y_axis in zip(
        level_axes(xs.min(), xs.max(), levels),
        level_axes(ys.min(), ys.max(), levels),
        strict=True,
    ):
        schedule, _, node_regions = build_schedule(list(x_axis), list(y_axis), nodes)
        check = check_schedule(
            schedule,
            check_speeds,
            check_altitudes,
            chosen,
            model,
            envelope.elevator_limits,
            node_regions=node_regions,
            mapper=mapper,
            variables=pair.forward,
        )
        made = designer.designs.values()
        rows.append(
            {
                'nodes': [x_axis.size, y_axis.size],
                'syntheses': designer.syntheses,
                'trimmed syntheses': sum(1 for d in made if 'trim' not in d.reason.lower()),
                'failed syntheses': designer.failures,
                'coverage': check.coverage,
                'inside': int(check.inside.sum()),
                'check points': int(check.trimmed.sum()),
            }
        )
        print(f'{pair.name:>10} {rows[-1]}', flush=True)
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--workers', type=int, default=0, help='Dask workers (0: in process)')
    parser.add_argument('--small', action='store_true', help='a 5 x 5 envelope grid instead')
    parser.add_argument('--levels', type=int, default=3, help='refinement levels (2, 3, 5 ...)')
    parser.add_argument('--pairs', default=','.join(PAIRS), help='comma-separated pairs')
    parser.add_argument('--preset', default='cascade-integral')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    speeds, altitudes = SMALL if args.small else (DEFAULT_SPEEDS, DEFAULT_ALTITUDES)
    envelope = trim_map(grid_axis(*speeds), grid_axis(*altitudes), ActuatorLimits().delta_e)
    chosen = without_alternatives(preset(args.preset))
    model = Model()
    results = {}
    with cluster(args.workers) as address:
        mapper = functools.partial(map_ordered, scheduler=address)
        for name in args.pairs.split(','):
            pair = variables(name, model)
            results[name] = measure(pair, envelope, chosen, model, mapper, args.levels)
    if args.json:
        print(json.dumps(results))


if __name__ == '__main__':
    main()
