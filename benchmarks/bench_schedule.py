"""Wall time of the gain schedule (docs/scheduling.md), phase by phase.

    .venv/bin/python benchmarks/bench_schedule.py                 # the default envelope
    .venv/bin/python benchmarks/bench_schedule.py --workers 2     # syntheses on 2 workers
    .venv/bin/python benchmarks/bench_schedule.py --small         # a 5 x 5 grid, a minute
    .venv/bin/python benchmarks/bench_schedule.py --refinement    # the local refinement alone

Prints one line per phase (the walks, the syntheses of the design grids, the checks), the
syntheses and their own wall seconds, the total, and the CPU seconds of the run and its
workers (what a loaded machine does not inflate much), as JSON with --json. The default is the
command `hsv schedule` runs (the default grid, no round of whole rows and columns, the default
rounds of local refinement, preset cascade-integral).

With --refinement, only the local refinement (step 8), in this process, of the tensor grid of
the shipped default schedule (its grid nodes' gains and regions, read from
config/schedule_default.yaml and schedule_default_regions.json: the walks and the grid's
syntheses are not redone): per round the samples and the nodes added, and the CPU seconds of
the samples' checks, of the new nodes' designs and of the rest (the mesh, the tables).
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
from gm_tuner.scheduling import (
    Designer,
    design_schedule,
    refine_locally,
    regions_of_document,
    without_alternatives,
)
from hsv_bringup.cli.envelope import DEFAULT_ALTITUDES, DEFAULT_SPEEDS, NOMINAL
from hsv_bringup.ros import config_files
from hsv_controller.controller import ActuatorLimits
from hsv_controller.schedule import Schedule, load_schedule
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
    parser.add_argument('--refinement', action='store_true', help='the local refinement alone')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    figures = refinement(args) if args.refinement else whole_run(args)
    if args.json:
        print(json.dumps(figures))
        return
    for key, value in figures.items():
        print(f'{key:>26}: {value:.4g}' if isinstance(value, float) else f'{key:>26}: {value}')


def whole_run(args):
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
    return figures


def _timed_mapper(cpu):
    """map_ordered in this process, adding each map's CPU seconds to cpu[task name]."""

    def mapper(function, items, **kwargs):
        started = time.process_time()
        results = map_ordered(function, items, **kwargs)
        name = getattr(function, 'func', function).__name__
        cpu[name] = cpu.get(name, 0.0) + time.process_time() - started
        return results

    return mapper


def refinement(args):
    shipped = load_schedule(config_files.schedule_file('default'))
    document = json.loads(config_files.config_file('schedule_default_regions.json').read_text())
    grid_nodes = shipped.speeds.size * shipped.altitudes.size
    grid = Schedule(
        shipped.speeds,
        shipped.altitudes,
        {name: values[:grid_nodes] for name, values in shipped.node_tables.items()},
        shipped.law,
    )
    grid_regions = regions_of_document(document)[1][: shipped.speeds.size]
    cpu: dict[str, float] = {}
    designer = Designer(without_alternatives(preset(args.preset)), mapper=_timed_mapper(cpu))
    started = time.process_time()
    schedule, _, designed, rounds, _ = refine_locally(
        grid,
        grid_regions,
        designer,
        rounds=args.mesh_rounds,
        budget=args.mesh_nodes,
        design=args.mesh_design,
    )
    total = time.process_time() - started
    samples = cpu.get('_sample_chunk', 0.0)
    designs = sum(value for name, value in cpu.items() if name != '_sample_chunk')
    return {
        'grid': list(grid.shape),
        'trimmed samples by round': [r.samples for r in rounds],
        'failing samples by round': [r.failed_samples for r in rounds],
        'nodes added by round': [r.nodes_added for r in rounds],
        'mesh nodes': int(schedule.mesh_speeds.size),
        'without a design': sum(1 for d in designed if not d),
        'samples CPU s': samples,
        'designs CPU s': designs,
        'rest CPU s': total - samples - designs,
        'CPU s': total,
    }


if __name__ == '__main__':
    main()
