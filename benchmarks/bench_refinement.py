"""CPU seconds of the local refinement of a schedule (docs/scheduling.md, step 8), by part.

    .venv/bin/python benchmarks/bench_refinement.py                # the shipped grid, 5 rounds
    .venv/bin/python benchmarks/bench_refinement.py --mesh-rounds 2

Refines the tensor grid of the shipped default schedule (its grid nodes' gains and regions,
read from config/schedule_default.yaml and schedule_default_regions.json: the walks and the
grid's syntheses are not redone) as ``hsv schedule`` does, in this process, and prints per
round the samples checked and the nodes designed, and the CPU seconds of the samples' checks,
of the new nodes' designs and of the rest (the mesh, the tables), as JSON with --json. On a
shared machine the CPU seconds, not the wall time, are the figures to compare.
"""

import argparse
import json
import time

from gm_tuner.defaults import (
    DEFAULT_MESH_DESIGN,
    DEFAULT_MESH_NODES,
    DEFAULT_MESH_ROUNDS,
    MESH_DESIGNS,
)
from gm_tuner.presets import preset
from gm_tuner.robust.engine import map_ordered
from gm_tuner.scheduling import Designer, refine_locally, regions_of_document, without_alternatives
from hsv_bringup.ros import config_files
from hsv_controller.schedule import Schedule, load_schedule


def _timed_mapper(cpu):
    """map_ordered in this process, adding each map's CPU seconds to cpu[task name]."""

    def mapper(function, items, **kwargs):
        started = time.process_time()
        results = map_ordered(function, items, **kwargs)
        name = getattr(function, 'func', function).__name__
        cpu[name] = cpu.get(name, 0.0) + time.process_time() - started
        return results

    return mapper


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--mesh-rounds', type=int, default=DEFAULT_MESH_ROUNDS)
    parser.add_argument('--mesh-nodes', type=int, default=DEFAULT_MESH_NODES)
    parser.add_argument('--mesh-design', choices=MESH_DESIGNS, default=DEFAULT_MESH_DESIGN)
    parser.add_argument('--preset', default='cascade-integral')
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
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
    figures = {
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
    if args.json:
        print(json.dumps(figures))
        return
    for key, value in figures.items():
        print(f'{key:>26}: {value:.4g}' if isinstance(value, float) else f'{key:>26}: {value}')


if __name__ == '__main__':
    main()
