"""CPU seconds of the tuner's stage matrices along one gain, replayed (on demand, not a test).

    .venv/bin/python benchmarks/bench_stage_lines.py [--nodes 8] [--repeats 3]
    .venv/bin/python benchmarks/bench_stage_lines.py --baseline DIR [--rounds 5] [--nodes 8]

Records the stage matrices the syntheses ask for: ``design_point`` of the schedule's preset
(cascade-integral, as `hsv schedule` designs it) at ``--nodes`` designed nodes of the shipped
grid (as benchmarks/bench_gain_updates.py picks them), every ``affine_in_gain`` (the line an
update is made on), ``Stage.matrix`` (the poles after a sweep, a guarded domain's maps) and
``Stage.along`` call, with the linear models its stages were built on. Then replays them
``--repeats`` times on fresh stages (stage_for, as the cascade builds them; building them is
not timed) and prints the CPU seconds (time.process_time) of the calls, and a digest of
every matrix they returned.

With ``--baseline DIR`` (another checkout, see benchmarks/checkouts.py) the calls are
recorded once in this checkout, then replayed in this checkout and in DIR in turn, in fresh
processes, ``--rounds`` times; it prints each round, the ratio baseline / this per round and
their median, and whether every replay returned the same bytes.
"""

import argparse
import dataclasses
import hashlib
import pathlib
import pickle
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))


def record(count, path):
    """Record the stage calls of ``count`` syntheses into ``path`` (a pickle)."""
    import gm_tuner.cascade as cascade
    import gm_tuner.iteration as iteration
    from bench_gain_updates import WARM_UP, nodes
    from gm_tuner.presets import preset
    from gm_tuner.scheduling import design_point, without_alternatives

    chosen = without_alternatives(preset('cascade-integral'))
    design_point(chosen, *WARM_UP)  # first calls and imports, outside the record
    stages, calls, index_of = [], [], {}
    inside = []  # an affine_in_gain is under way: its along is part of it
    build, affine = cascade.stage_for, iteration.affine_in_gain

    def recorded(linear_model, stage, gain_names=None, law=None):
        made = build(linear_model, stage, gain_names, *(() if law is None else (law,)))
        index = len(stages)
        model = {k: getattr(linear_model, k) for k in ('A5', 'B5', 'A7', 'B7')}
        stages.append((model, stage, None if gain_names is None else tuple(gain_names)))

        def matrix(gains):
            if not inside:
                calls.append((index, 'matrix', gains.as_dict()))
            return made.matrix(gains)

        def along(gains, name, values):
            if not inside:
                calls.append((index, 'along', gains.as_dict(), name, tuple(values)))
            return made.along(gains, name, values)

        wrapped = dataclasses.replace(made, matrix=matrix, matrices_along=along)
        index_of[id(wrapped)] = (index, wrapped)  # (the stage kept: its id is not reused)
        return wrapped

    def affine_in_gain(stage, gains, name):
        calls.append((index_of[id(stage)][0], 'affine', gains.as_dict(), name))
        inside.append(True)
        try:
            return affine(stage, gains, name)
        finally:
            inside.pop()

    cascade.stage_for = recorded
    iteration.affine_in_gain = affine_in_gain
    for speed, altitude in nodes(count):
        design_point(chosen, speed, altitude)
    pathlib.Path(path).write_bytes(pickle.dumps({'stages': stages, 'calls': calls}))
    return len(calls)


def replay(path, repeats):
    """Replay the record ``repeats`` times: CPU seconds of each, calls, digest."""
    from gm_tuner.stages import affine_in_gain, stage_for
    from hsv_controller.gains import Gains

    document = pickle.loads(pathlib.Path(path).read_bytes())

    class Model:
        def __init__(self, arrays):
            self.__dict__.update(arrays)

    calls = [
        (index, kind, Gains(**gains), *rest) for index, kind, gains, *rest in document['calls']
    ]
    seconds, digests = [], set()
    for _ in range(repeats):
        stages = [stage_for(Model(m), s, names) for m, s, names in document['stages']]
        digest = hashlib.sha256()
        started = time.process_time()
        results = []
        for index, kind, gains, *rest in calls:
            stage = stages[index]
            if kind == 'affine':
                results.append(affine_in_gain(stage, gains, *rest))
            elif kind == 'matrix':
                results.append(stage.matrix(gains))
            else:
                results.append(stage.along(gains, *rest))
        seconds.append(time.process_time() - started)
        for result in results:
            for matrix in result if isinstance(result, tuple) else (result,):
                digest.update(matrix.tobytes())
        digests.add(digest.hexdigest())
    return {'seconds': min(seconds), 'calls': len(calls), 'digest': sorted(digests)}


def compare(baseline, rounds, count):
    from checkouts import HERE, run_in

    trees = {'this': HERE, 'baseline': pathlib.Path(baseline).resolve()}
    with tempfile.TemporaryDirectory() as directory:
        path = pathlib.Path(directory) / 'calls.pickle'
        recorded = run_in(HERE, [__file__, '--record', str(path), '--nodes', str(count)])
        print(f'{recorded["calls"]} calls recorded from {count} syntheses', flush=True)
        runs: dict = {name: [] for name in trees}
        for round_index in range(1, rounds + 1):
            for name, root in trees.items():
                figures = run_in(root, [__file__, '--replay', str(path)])
                runs[name].append(figures)
                print(f'round {round_index} {name:8s}: {figures["seconds"]:.3f} s CPU', flush=True)
            ratio = runs['baseline'][-1]['seconds'] / runs['this'][-1]['seconds']
            print(f'round {round_index} baseline / this: {ratio:.2f}', flush=True)
    ratios = [
        b['seconds'] / t['seconds'] for t, b in zip(runs['this'], runs['baseline'], strict=True)
    ]
    digests = {d for r in runs['this'] + runs['baseline'] for d in r['digest']}
    print(
        f'baseline / this, median of the {rounds} rounds: {statistics.median(ratios):.2f}; '
        f'every replay returned the same bytes: {len(digests) == 1}'
    )


def main():
    import json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--nodes', type=int, default=8, help='nodes of the default grid')
    parser.add_argument('--repeats', type=int, default=3, help='replays (the fastest counts)')
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--rounds', type=int, default=5, help='turns of each checkout')
    parser.add_argument('--record', type=pathlib.Path, help=argparse.SUPPRESS)
    parser.add_argument('--replay', type=pathlib.Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.nodes < 1:
        parser.error('--nodes must be at least 1')
    if args.record:
        print(json.dumps({'calls': record(args.nodes, args.record)}))
    elif args.replay:
        print(json.dumps(replay(args.replay, args.repeats)))
    elif args.baseline:
        compare(args.baseline, args.rounds, args.nodes)
    else:
        with tempfile.TemporaryDirectory() as directory:
            path = pathlib.Path(directory) / 'calls.pickle'
            calls = record(args.nodes, path)
            figures = replay(path, args.repeats)
        print(
            f'{calls} stage calls of {args.nodes} syntheses replayed: '
            f'{figures["seconds"]:.3f} s CPU (fastest of {args.repeats}); digest '
            f'{figures["digest"][0][:16]}'
        )


if __name__ == '__main__':
    main()
