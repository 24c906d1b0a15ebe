"""CPU seconds of a fixed set of syntheses and of their gain updates (on demand, not a test).

    .venv/bin/python benchmarks/bench_gain_updates.py [--nodes 20] [--json]
    .venv/bin/python benchmarks/bench_gain_updates.py --baseline DIR [--rounds 3] [--nodes 20]

The syntheses: ``design_point`` of the schedule's preset (cascade-integral, as `hsv schedule`
designs it) at ``--nodes`` designed nodes of the shipped default schedule's grid
(config/schedule_default_regions.json), evenly spread over them. Prints their CPU seconds
(time.process_time, which a loaded machine inflates less than wall time), how many gain
updates they made (calls of gm_tuner.iteration._update, which update_gain makes too) and
the CPU seconds per update of those calls and of affine_in_gain (the line each update is
made on). The ``paper`` cascade at
the paper's flight condition is run after them, for its gains only. With ``--lapack`` it also
prints the share of the syntheses' CPU seconds spent in LAPACK's QZ and eigenvalue routines
(timed call by call, which adds a little to the total). With ``--replay`` it also records
the zero searches of every update (the inputs of gm_tuner.iteration._update: the line, r0,
the target, the poles) and, after the syntheses, replays them alone from empty line caches:
their CPU seconds, and a digest of their answers (new gain, interval, limits, region, rule,
to the bit).

With ``--baseline DIR`` (another checkout, see benchmarks/checkouts.py) it runs the same in
this checkout and in DIR, in turn, ``--rounds`` times (fresh processes), prints each round
with its ratios baseline / this and their median over the rounds, and compares the designs:
the gains (largest relative difference), the regions and the start of every node, and the
paper's gains; with ``--replay`` also the replays' ratio and whether their answers agree.
"""

import argparse
import hashlib
import json
import math
import pathlib
import statistics
import sys
import time

import numpy as np

WARM_UP = (4100.0, 33000.0)  # V m/s, h m: between the grid's nodes


def nodes(count):
    """(V m/s, h m) of ``count`` designed nodes of the shipped grid, evenly spread."""
    from hsv_bringup.ros import config_files

    regions = json.loads(config_files.config_file('schedule_default_regions.json').read_text())
    designed = [
        (speed, altitude)
        for i, speed in enumerate(regions['speeds'])
        for j, altitude in enumerate(regions['altitudes'])
        if regions['designed'][i][j]
    ]
    picks = np.unique(np.linspace(0, len(designed) - 1, count).round().astype(int))
    return [designed[k] for k in picks]


def timed(function, spent, counts=0):
    """``function``, adding its CPU seconds to ``spent['seconds']`` and ``counts`` to
    ``spent['calls']`` at every call."""

    def call(*args, **kwargs):
        started = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            spent['seconds'] += time.process_time() - started
            spent['calls'] += counts

    return call


def lapack_timers():
    """Time every call of the LAPACK routines the tuner calls (DGGEV, DGEEV, numpy's
    eigenvalues); returns the dict whose 'seconds' they add up in."""
    import gm_tuner.intervals as intervals
    import gm_tuner.pencil as pencil
    from numpy.linalg import _umath_linalg

    spent = {'seconds': 0.0, 'calls': 0}
    for module, name in ((pencil, '_DGGEV'), (intervals, '_DGEEV'), (_umath_linalg, 'eigvals')):
        setattr(module, name, timed(getattr(module, name), spent))
    return spent


def recorder(function, calls):
    """``function``, appending the arguments of every call to ``calls`` (arrays copied)."""

    def call(A0, A1, r0, target, poles):
        calls.append((np.array(A0), np.array(A1), r0, target, np.array(poles)))
        return function(A0, A1, r0, target, poles)

    return call


def replayed(update, calls):
    """CPU seconds of ``update(*call)`` for every recorded call, from empty line caches, and
    a digest of the answers (floats by their bits, regions by repr)."""
    import gm_tuner.intervals as intervals

    intervals._LINES.clear()
    started = time.process_time()
    answers = [update(*call) for call in calls]
    cpu = time.process_time() - started
    digest = hashlib.sha256()
    for new, interval, limits, region, rule in answers:
        bits = [float(new).hex(), *(float(end).hex() for end in interval)]
        digest.update(repr((bits, limits, repr(region), rule)).encode())
    return cpu, digest.hexdigest()


def measure(count, lapack=False, replay=False):
    """The figures and designs of this process's checkout (its packages on the path)."""
    import gm_tuner.iteration as iteration
    from gm_tuner.cascade import paper_linear_model, run_cascade
    from gm_tuner.presets import preset
    from gm_tuner.scheduling import design_point, without_alternatives

    spent = {'seconds': 0.0, 'calls': 0}
    chosen = without_alternatives(preset('cascade-integral'))
    # Imports and first calls outside the figures, at a condition off the grid (so that no
    # line or matrix remembered there is met again).
    design_point(chosen, *WARM_UP)
    iteration.affine_in_gain = timed(iteration.affine_in_gain, spent)
    # tune_stage calls _update (update_gain with the poles it has) for every gain update.
    update = iteration._update
    iteration._update = timed(update, spent, 1)
    in_lapack = lapack_timers() if lapack else None
    calls: list = []
    if replay:
        iteration._update = recorder(iteration._update, calls)
    started = time.process_time()
    designs = [design_point(chosen, speed, altitude) for speed, altitude in nodes(count)]
    cpu = time.process_time() - started
    iteration._update = update
    replay_cpu, replay_digest = replayed(update, calls) if replay else (None, None)
    paper = run_cascade(preset('paper'), paper_linear_model())
    return {
        'cpu_seconds': cpu,
        'lapack_share': None if in_lapack is None else in_lapack['seconds'] / cpu,
        'replayed_updates': len(calls),
        'replay_cpu_seconds': replay_cpu,
        'replay_digest': replay_digest,
        'updates': spent['calls'],
        'update_cpu_seconds': spent['seconds'] / max(spent['calls'], 1),
        'designs': [
            {
                'V': d.speed,
                'h': d.altitude,
                'gains': None if d.gains is None else d.gains.as_dict(),
                'regions': [None if r is None else r.as_dict() for r in d.regions],
                'start': d.start,
            }
            for d in designs
        ],
        'paper_gains': paper.gains.as_dict(),
    }


def largest_relative_difference(these, those):
    """max |a - b| / |b| over the gains of two runs' designs (0 where both are 0)."""
    largest = 0.0
    pairs = [(a['gains'], b['gains']) for a, b in zip(these, those, strict=True)]
    for mine, theirs in pairs:
        if mine is None or theirs is None:
            if mine is not theirs:
                return math.inf
            continue
        for name, value in theirs.items():
            difference = abs(mine[name] - value)
            largest = max(largest, difference / abs(value) if value else difference)
    return largest


def compare(baseline, rounds, count, replay=False):
    from checkouts import HERE, run_in

    trees = {'this': HERE, 'baseline': pathlib.Path(baseline).resolve()}
    runs: dict = {name: [] for name in trees}
    keys = ['cpu_seconds', 'update_cpu_seconds'] + (['replay_cpu_seconds'] if replay else [])
    arguments = [__file__, '--json', '--nodes', str(count)] + (['--replay'] if replay else [])
    for round_index in range(1, rounds + 1):
        for name, root in trees.items():
            figures = run_in(root, arguments)
            runs[name].append(figures)
            replayed_part = (
                f'; {figures["replayed_updates"]} updates replayed alone: '
                f'{figures["replay_cpu_seconds"]:.2f} s CPU'
                if replay
                else ''
            )
            print(
                f'round {round_index} {name:8s}: {figures["cpu_seconds"]:.2f} s CPU, '
                f'{figures["updates"]} gain updates, '
                f'{figures["update_cpu_seconds"] * 1e3:.3f} ms CPU each{replayed_part}',
                flush=True,
            )
        this, base = runs['this'][-1], runs['baseline'][-1]
        print(
            f'round {round_index} baseline / this: syntheses '
            f'{base["cpu_seconds"] / this["cpu_seconds"]:.2f}, one gain update '
            f'{base["update_cpu_seconds"] / this["update_cpu_seconds"]:.2f}'
            + (
                f', the replayed zero searches '
                f'{base["replay_cpu_seconds"] / this["replay_cpu_seconds"]:.2f}'
                if replay
                else ''
            ),
            flush=True,
        )
    # The machine's speed drifts between rounds: the ratios of one round compare.
    ratios = {
        key: statistics.median(
            b[key] / t[key] for t, b in zip(runs['this'], runs['baseline'], strict=True)
        )
        for key in keys
    }
    print(
        f'baseline / this, median of the {rounds} rounds: syntheses '
        f'{ratios["cpu_seconds"]:.2f}, one gain update {ratios["update_cpu_seconds"]:.2f}'
        + (f', the replayed zero searches {ratios["replay_cpu_seconds"]:.2f}' if replay else '')
    )
    if replay:
        digests = {r['replay_digest'] for r in runs['this'] + runs['baseline']}
        print(f'replayed answers the same in every run, to the bit: {len(digests) == 1}')
    mine, theirs = runs['this'][0], runs['baseline'][0]
    same_regions = all(
        (a['regions'], a['start']) == (b['regions'], b['start'])
        for a, b in zip(mine['designs'], theirs['designs'], strict=True)
    )
    difference = largest_relative_difference(
        [*mine['designs'], {'gains': mine['paper_gains']}],
        [*theirs['designs'], {'gains': theirs['paper_gains']}],
    )
    identical = all(r['designs'] == mine['designs'] for r in runs['this'] + runs['baseline'])
    print(
        f'{len(mine["designs"])} nodes and the paper cascade: largest relative gain difference '
        f'{difference:.3g}; regions and starts the same: {same_regions}; every run '
        f'bit-identical: {identical}'
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--nodes', type=int, default=20, help='nodes of the default grid')
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--rounds', type=int, default=3, help='turns of each checkout')
    parser.add_argument('--lapack', action='store_true', help='also the share spent in LAPACK')
    parser.add_argument(
        '--replay', action='store_true', help='also replay the zero searches of the updates alone'
    )
    args = parser.parse_args()
    if args.nodes < 1:
        parser.error('--nodes must be at least 1')
    if args.baseline:
        compare(args.baseline, args.rounds, args.nodes, args.replay)
        return
    figures = measure(args.nodes, args.lapack, args.replay)
    if args.json:
        json.dump(figures, sys.stdout)
        print()
        return
    print(
        f'{len(figures["designs"])} syntheses of the default grid: '
        f'{figures["cpu_seconds"]:.2f} s CPU; {figures["updates"]} gain updates, '
        f'{figures["update_cpu_seconds"] * 1e3:.3f} ms CPU each'
    )
    if args.lapack:
        print(f'  in LAPACK (QZ, eigenvalues): {figures["lapack_share"]:.0%} of the CPU seconds')
    if args.replay:
        print(
            f'  their {figures["replayed_updates"]} zero searches replayed alone: '
            f'{figures["replay_cpu_seconds"]:.2f} s CPU (answers {figures["replay_digest"][:12]})'
        )


if __name__ == '__main__':
    main()
