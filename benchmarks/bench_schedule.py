"""Wall time of the gain schedule (docs/scheduling.md), phase by phase.

    .venv/bin/python benchmarks/bench_schedule.py                 # the default envelope
    .venv/bin/python benchmarks/bench_schedule.py --workers 2     # syntheses on 2 workers
    .venv/bin/python benchmarks/bench_schedule.py --small         # a 5 x 5 grid, a minute

Prints one line per phase (the walks, the syntheses of the design grids, the checks), the
syntheses and their own wall seconds, the total, and the CPU seconds of the run and its
workers (what a loaded machine does not inflate much), as JSON with --json. The default is the
command `hsv schedule` runs (the default grid, no round of whole rows and columns, the default
rounds of local refinement, preset cascade-integral).
"""

import argparse
import functools
import json
import resource
import time

from gm_tuner.defaults import (
    DEFAULT_MESH_DESIGN,
    DEFAULT_MESH_NODES,
    DEFAULT_MESH_ROUNDS,
    DEFAULT_ROUNDS,
    MESH_DESIGNS,
)
from gm_tuner.presets import preset
from gm_tuner.robust.engine import cluster, map_ordered
from gm_tuner.scheduling import design_schedule
from hsv_bringup.cli.envelope import DEFAULT_ALTITUDES, DEFAULT_SPEEDS, NOMINAL
from hsv_controller.controller import ActuatorLimits
from hsv_sim.trim_map import grid_axis, trim_map

SMALL = ((3500.0, 5500.0, 500.0), (31000.0, 37000.0, 1500.0))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--workers', type=int, default=0, help='Dask workers (0: in process)')
    parser.add_argument('--small', action='store_true', help='a 5 x 5 grid instead')
    parser.add_argument('--rounds', type=int, default=DEFAULT_ROUNDS)
    parser.add_argument('--mesh-rounds', type=int, default=DEFAULT_MESH_ROUNDS)
    parser.add_argument('--mesh-nodes', type=int, default=DEFAULT_MESH_NODES)
    parser.add_argument('--mesh-design', choices=MESH_DESIGNS, default=DEFAULT_MESH_DESIGN)
    parser.add_argument('--preset', default='cascade-integral')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    speeds, altitudes = SMALL if args.small else (DEFAULT_SPEEDS, DEFAULT_ALTITUDES)
    started = time.perf_counter()
    envelope = trim_map(grid_axis(*speeds), grid_axis(*altitudes), ActuatorLimits().delta_e)
    trimmed = time.perf_counter() - started
    with cluster(args.workers) as address:  # one cluster for every phase
        mapper = functools.partial(map_ordered, scheduler=address)
        result = design_schedule(
            envelope,
            preset(args.preset),
            NOMINAL,
            rounds=args.rounds,
            mapper=mapper,
            mesh_rounds=args.mesh_rounds,
            mesh_nodes=args.mesh_nodes,
            mesh_design=args.mesh_design,
        )
    total = time.perf_counter() - started
    # CPU of this process and of its finished children (the local cluster's workers, closed
    # above): on a shared machine the figure that does not depend on the others' load.
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = time.process_time() + children.ru_utime + children.ru_stime
    figures = {
        'grid': [envelope.speeds.size, envelope.altitudes.size],
        'workers': args.workers,
        'trim map s': trimmed,
        **{f'{phase} s': value for phase, value in result.seconds.items()},
        'syntheses': result.syntheses,
        'mesh nodes': int(result.schedule.mesh_speeds.size),
        'failing samples by round': [r.failed_samples for r in result.mesh_rounds],
        'failed syntheses': sum(1 for d in result.designs if d.gains is None),
        'synthesis CPU s (sum)': sum(d.seconds for d in result.designs),
        'coverage': result.check.coverage,
        'total s': total,
        'CPU s (with workers)': cpu,
    }
    if args.json:
        print(json.dumps(figures))
        return
    for key, value in figures.items():
        print(f'{key:>24}: {value:.4g}' if isinstance(value, float) else f'{key:>24}: {value}')


if __name__ == '__main__':
    main()
