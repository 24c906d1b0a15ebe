"""CPU time of the schedule's evaluations of fixed gains at many flight conditions; on demand.

    .venv/bin/python benchmarks/bench_evaluations.py
    .venv/bin/python benchmarks/bench_evaluations.py --baseline DIR [--repeats 3]

The three parts of `hsv schedule` that evaluate fixed gains at many flight conditions (trim,
linearization, the tuner's closed loops at each, their poles or guardian-map factors), each
on a fixed piece of the shipped default schedule (config/schedule_default.yaml and
schedule_default_regions.json), in this process:

- walks: the guarded segment (gm_tuner.guarded_domain.guarded_segment: a Chebyshev zero
  search of the guardian-map factors along the line) of the gains of grid node (4500 m/s,
  33500 m) in its own regions, along h across the node's neighbouring cells;
- samples: the local refinement's sample checks (scheduling._sample_chunk: the margin to the
  loosest regions of the element's nodes, the whole loop's abscissa) of every 50th sample of
  the shipped schedule's elements;
- checks: the row V = 5100 m/s of the schedule check (scheduling._check_row), 37 altitudes.

Prints the CPU seconds of each part and a digest (sha256) of its results. With
``--baseline DIR`` (another checkout, e.g. ``git archive <commit> | tar -x -C DIR``; see
benchmarks/checkouts.py) each measurement runs in a fresh process of each checkout in turn,
then the medians, the ratios this / baseline and whether every digest is the same in both
checkouts (the evaluations must agree to the bit).
"""

import statistics

from checkouts import checkout_parser, compare, run_in

MEASURE = """
import hashlib, json, time
import numpy as np
from gm_tuner import scheduling
from gm_tuner.guarded_domain import guarded_segment
from gm_tuner.presets import preset
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule
from hsv_sim.dynamics import Model

shipped = load_schedule(config_files.schedule_file('default'))
document = json.loads(config_files.config_file('schedule_default_regions.json').read_text())
node_regions = scheduling.regions_of_document(document)[1]
chosen = scheduling.without_alternatives(preset('cascade-integral'))
model = Model()
n_h = shipped.altitudes.size


def digest(value):
    return hashlib.sha256(repr(value).encode()).hexdigest()


def walks():
    results = []
    for axis, i, j in (('h', 6, 6),):
        node = i * n_h + j
        gains = shipped.node_gains(node)
        regions = scheduling.node_region(shipped, node_regions, node)
        achieved = scheduling.with_stage_regions(chosen, regions)
        grid, k, fixed = (
            (shipped.speeds, i, shipped.altitudes[j]) if axis == 'V'
            else (shipped.altitudes, j, shipped.speeds[i])
        )
        run = (float(grid[k - 1]), float(grid[k + 1]))
        segment = guarded_segment(axis, float(fixed), float(grid[k]), run, gains, achieved, model)
        results.append(segment)
    return results


def samples():
    elements, points = scheduling.refinement_samples(shipped)
    chosen_samples = [
        (float(v), float(h), scheduling.element_nodes(shipped, element))
        for (v, h), element in list(zip(points.tolist(), elements))[::50]
    ]
    return scheduling._sample_chunk(shipped, chosen, model, None, node_regions, chosen_samples)


def checks():
    altitudes = np.linspace(26000.0, 44000.0, 37)
    return [
        scheduling._check_row(shipped, altitudes, chosen, model, None, node_regions, None, speed)
        for speed in (5100.0,)
    ]


figures = {}
samples()  # imports and first calls outside the figures
for name, part in (('walks', walks), ('samples', samples), ('checks', checks)):
    started = time.process_time()
    result = part()
    figures[name + '_cpu_s'] = time.process_time() - started
    figures[name + '_sha256'] = digest(result)
print(json.dumps(figures))
"""
PARTS = ('walks', 'samples', 'checks')
FIGURES = tuple((f'{part}_cpu_s', f'{part}, CPU s', part) for part in PARTS)


def main():
    args = checkout_parser(__doc__.splitlines()[0], repeats=3).parse_args()
    results = compare(
        lambda root: run_in(root, ['-c', MEASURE]), FIGURES, args.baseline, args.repeats
    )
    runs = [run for each in results.values() for run in each]
    total = {
        name: statistics.median(sum(run[f'{part}_cpu_s'] for part in PARTS) for run in each)
        for name, each in results.items()
    }
    print(f'all three parts, CPU s (median): {total["this"]:.3f}')
    if args.baseline:
        print(f'ratio baseline / this, all three parts: {total["baseline"] / total["this"]:.3f}')
        same = all(
            run[f'{part}_sha256'] == runs[0][f'{part}_sha256'] for run in runs for part in PARTS
        )
        print(f'results identical in both checkouts: {same}')


if __name__ == '__main__':
    main()
