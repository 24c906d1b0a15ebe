"""CPU seconds of the schedule's syntheses on the shipped grid's nodes (docs/scheduling.md).

    .venv/bin/python benchmarks/bench_synthesis.py [--every K] [--offset I] [--mesh] [--json]
    .venv/bin/python benchmarks/bench_synthesis.py --baseline DIR [--rounds 1] [--every K]

Designs every K-th node (default every node: 168) of the grid of the shipped schedule
(speeds and altitudes of ros2_ws/src/hsv_bringup/config/schedule_default_regions.json) with
:func:`gm_tuner.scheduling.design_point` (preset cascade-integral, as `hsv schedule`), one
after the other in this process, and prints the CPU seconds of all of them (trim and
linearization included), the nodes whose continuation adapted a stage, the tuner's runs
(tune_stage calls) and gain updates, and the guardian maps' root tables computed (one per
guarded interval or feasibility test: work that a loaded machine does not inflate).

With ``--baseline DIR`` (another checkout, benchmarks/checkouts.py) it designs the same nodes
in this checkout and in DIR, in turn, in fresh processes, ``--rounds`` times, prints each
round's CPU seconds and their ratio baseline / this, and whether every design is the same
to the last bit (gains, regions, unmet regions, start, reason); where one is not, the node
and the largest relative difference of a gain.

With ``--mesh`` the nodes are the shipped schedule's mesh nodes instead (every K-th of those
whose two ends have a design), each designed as local refinement designs one
(:func:`gm_tuner.scheduling.design_in_regions`, mesh design 'between'): one cascade run in
the regions halfway between its ends' (region_family.halfway), from the mean of their gains
in the shipped table (where an end is a node of the same round, refinement starts from that
end's own mean instead: close, not the same).
"""

import argparse
import functools
import json
import pathlib
import sys
import time

HERE = pathlib.Path(__file__).resolve().parents[1]
GRID = HERE / 'ros2_ws/src/hsv_bringup/config/schedule_default_regions.json'


def grid_nodes(every, offset):
    """(V m/s, h m) of every ``every``-th node of the shipped grid, speed-major."""
    document = json.loads(GRID.read_text())
    nodes = [(v, h) for v in document['speeds'] for h in document['altitudes']]
    return nodes[offset::every]


def mesh_nodes(every, offset):
    """(V m/s, h m, regions per stage, start gains) of every ``every``-th mesh node of the
    shipped schedule whose ends both have a design."""
    from gm_tuner.region_family import halfway
    from gm_tuner.scheduling import loosest_of_nodes, regions_of_document
    from hsv_controller.schedule import load_schedule

    document = json.loads(GRID.read_text())
    schedule = load_schedule(GRID.with_name('schedule_default.yaml'))
    _, node_regions = regions_of_document(document)
    designed = [flag for row in document['designed'] for flag in row]
    designed += document['mesh_designed']
    nodes = []
    for e, ends in enumerate(document['mesh_parents']):
        if not all(designed[n] for n in ends):
            continue
        a, b = (schedule.node_gains(n) for n in ends)
        start = a.replace(**{name: 0.5 * (a[name] + b[name]) for name in a.law.gain_names})
        regions = loosest_of_nodes(schedule, node_regions, ends, halfway)
        nodes.append(
            (float(schedule.mesh_speeds[e]), float(schedule.mesh_altitudes[e]), regions, start)
        )
    return nodes[offset::every]


def measure(every, offset, mesh=False):
    """Design the nodes; the figures and each design's digest (floats as exact reprs)."""
    import gm_tuner.cascade
    import gm_tuner.intervals
    import gm_tuner.iteration
    from gm_tuner.presets import preset
    from gm_tuner.scheduling import design_in_regions, design_point, without_alternatives

    counts = {'runs': 0, 'updates': 0, 'unconverged': 0, 'restarted': 0}
    tune_stage = gm_tuner.iteration.tune_stage

    def counted(stage, region, gains, *args, **kwargs):
        counts['runs'] += 1

        def progress(stage_, sweep, gains_):
            counts['updates'] += len(stage_.gain_names)

        tuned = tune_stage(stage, region, gains, *args, **{**kwargs, 'progress': progress})
        # Runs that ended inside their target without settling (all their sweeps made), and
        # those made again without extrapolation (tune_stage's restart_sweeps).
        counts['unconverged'] += not tuned[1].converged
        counts['restarted'] += 'without extrapolation' in tuned[1].stopped
        return tuned

    gm_tuner.cascade.tune_stage = counted  # the cascade's runs, counted (no other change)
    zero_candidates = getattr(gm_tuner.intervals, '_zero_candidates', None)
    counts['maps'] = 0

    def map_counted(*args):
        counts['maps'] += 1
        return zero_candidates(*args)

    # Root tables of guardian maps: the work that a loaded machine does not change.
    if zero_candidates is not None:
        gm_tuner.intervals._zero_candidates = map_counted
    chosen = without_alternatives(preset('cascade-integral'))
    designs = []
    if mesh:
        jobs = [
            (
                speed,
                altitude,
                functools.partial(
                    design_in_regions, chosen, speed, altitude, regions, initial=start
                ),
            )
            for speed, altitude, regions, start in mesh_nodes(every, offset)
        ]
    else:
        jobs = [
            (speed, altitude, functools.partial(design_point, chosen, speed, altitude))
            for speed, altitude in grid_nodes(every, offset)
        ]
    started = time.process_time()
    for speed, altitude, design_node in jobs:
        design = design_node()
        gains = (
            None
            if design.gains is None
            else {k: repr(float(v)) for k, v in design.gains.values().items()}
        )
        designs.append(
            {
                'V': speed,
                'h': altitude,
                'gains': gains,
                'regions': repr(design.regions),
                'unmet': repr(design.unmet),
                'start': design.start,
                'reason': design.reason,
                'adapted': list(design.adapted),
            }
        )
    cpu = time.process_time() - started
    return {
        'cpu_seconds': cpu,
        'nodes': len(designs),
        'adapted_nodes': sum(bool(d['adapted']) for d in designs),
        'failed_nodes': sum(d['gains'] is None for d in designs),
        **counts,
        'designs': designs,
    }


def largest_difference(this, base):
    """Largest relative difference of a gain between two designs' digests (inf: one failed)."""
    if this['gains'] is None or base['gains'] is None:
        return 0.0 if this['gains'] == base['gains'] else float('inf')
    worst = 0.0
    for name, value in this['gains'].items():
        a, b = float(value), float(base['gains'][name])
        worst = max(worst, abs(a - b) / max(abs(a), abs(b), 1e-300))
    return worst


def compare(baseline, rounds, every, offset, mesh=False):
    sys.path.insert(0, str(HERE / 'benchmarks'))
    from checkouts import run_in

    trees = {'this': HERE, 'baseline': baseline.resolve()}
    arguments = [str(HERE / 'benchmarks/bench_synthesis.py'), '--json']
    arguments += ['--every', str(every), '--offset', str(offset)] + ['--mesh'] * mesh
    for round_index in range(1, rounds + 1):
        results = {name: run_in(root, arguments) for name, root in trees.items()}
        this, base = results['this'], results['baseline']
        print(
            f'round {round_index}: {this["nodes"]} nodes; CPU this {this["cpu_seconds"]:.1f} s, '
            f'baseline {base["cpu_seconds"]:.1f} s, baseline / this '
            f'{base["cpu_seconds"] / this["cpu_seconds"]:.2f}; tuner runs {this["runs"]} / '
            f'{base["runs"]} (unconverged {this["unconverged"]} / {base["unconverged"]}, '
            f'restarted {this["restarted"]} / {base["restarted"]}), '
            f'gain updates {this["updates"]} / {base["updates"]}, guardian-map '
            f'root tables {this["maps"]} / {base["maps"]}'
        )
    differ = [
        (d['V'], d['h'], largest_difference(d, b))
        for d, b in zip(this['designs'], base['designs'], strict=True)
        if {**d, 'adapted': 0} != {**b, 'adapted': 0} or d['adapted'] != b['adapted']
    ]
    if not differ:
        print(f'every design the same to the last bit ({this["nodes"]} nodes)')
    for speed, altitude, worst in differ:
        print(
            f'differs: V {speed:.6g} m/s, h {altitude:.6g} m: '
            f'largest relative gain change {worst:.3g}'
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--every', type=int, default=1, help='every K-th node of the grid')
    parser.add_argument('--offset', type=int, default=0, help='the first node (0-based)')
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--rounds', type=int, default=1)
    parser.add_argument('--mesh', action='store_true', help="the shipped schedule's mesh nodes")
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args()
    if args.baseline:
        compare(args.baseline, args.rounds, args.every, args.offset, args.mesh)
        return
    figures = measure(args.every, args.offset, args.mesh)
    if args.json:
        print(json.dumps(figures))
        return
    print(
        f'{figures["nodes"]} {"mesh nodes" if args.mesh else "nodes"} of the shipped '
        f'{"schedule" if args.mesh else "grid"}: CPU {figures["cpu_seconds"]:.1f} s '
        f'({figures["cpu_seconds"] / figures["nodes"]:.3f} s a node); '
        f'{figures["adapted_nodes"]} adapted, {figures["failed_nodes"]} without a design; '
        f'{figures["runs"]} tuner runs ({figures["unconverged"]} ended unconverged inside '
        f'their target, {figures["restarted"]} restarted without extrapolation), '
        f'{figures["updates"]} gain updates, '
        f'{figures["maps"]} guardian-map root tables'
    )


if __name__ == '__main__':
    main()
