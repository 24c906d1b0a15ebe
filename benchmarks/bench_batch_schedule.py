"""Speed of the batch simulator's schedule lookup against another checkout; on demand.

    .venv/bin/python benchmarks/bench_batch_schedule.py [--batch 200] [--repeats 5]
    git archive main | tar -x -C /tmp/main
    .venv/bin/python benchmarks/bench_batch_schedule.py --baseline /tmp/main

Prints runs per minute (CPU time of the call; the machine is shared: read the ratios) of
``hsv_controller.batch.simulate_batch`` on the 100 s altitude-velocity scenario, ``--batch``
samples (CL and CD uniform in +-50 %) a call, with

- the paper's fixed gains,
- the shipped default schedule (plain cells: bilinear),
- the same schedule with every cell triangulated (a mesh node at each centre, four triangles
  a cell, tests/mesh_schedules.py: every lookup searches its cell's triangles; nan for a
  checkout whose batch refuses a mesh),

for this checkout and, with ``--baseline DIR``, for another, measured in turn in fresh
processes (benchmarks/checkouts.py; the kernels compiled or loaded before the timing), with
the ratios this / baseline of the medians.
"""

import argparse
import os
import pathlib
import tempfile

from checkouts import compare, run_in

MEASURE = """
import json, sys, time
sys.path.insert(0, sys.argv[2])
from mesh_schedules import triangulated
from gm_tuner.robust.montecarlo import SamplingSpec
from gm_tuner.robust.multipliers import uncertainty
from hsv_bringup.ros import config_files
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import ScheduleError, load_schedule

plan = scenario('altitude-velocity')
pair = ('cl_scale', 'cd_scale')
draws = SamplingSpec(pair, samples=int(sys.argv[1]), seed=0).draw()
samples = [uncertainty(dict(zip(pair, row))) for row in draws]
plain = load_schedule(config_files.schedule_file('default'))
cells = [(i, j) for i in range(plain.speeds.size - 1) for j in range(plain.altitudes.size - 1)]
flown = {'fixed': None, 'plain': plain, 'mesh': triangulated(plain, cells)}
figures = {}
for key, schedule in flown.items():
    try:
        simulate_batch(plan, samples[:1], gains=PAPER_GAINS, schedule=schedule)
    except ScheduleError:  # a batch that refuses a mesh
        figures[key] = float('nan')
        continue
    start = time.process_time()
    simulate_batch(plan, samples, gains=PAPER_GAINS, schedule=schedule)
    figures[key] = 60.0 * len(samples) / (time.process_time() - start)
print(json.dumps(figures))
"""
FIGURES = (
    ('fixed', 'fixed gains, CPU runs per minute', 'fixed gains'),
    ('plain', 'plain schedule, CPU runs per minute', 'plain schedule'),
    ('mesh', 'mesh schedule, CPU runs per minute', 'mesh schedule'),
)
TESTS = pathlib.Path(__file__).resolve().parents[1] / 'tests'


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--repeats', type=int, default=5, help='runs of each checkout')
    parser.add_argument('--batch', type=int, default=200, help='samples a call (default 200)')
    args = parser.parse_args()
    os.environ['HSV_KERNEL_CACHE'] = tempfile.mkdtemp(prefix='bench-batch-schedule-')
    compare(
        lambda root: run_in(root, ['-c', MEASURE, str(args.batch), str(TESTS)]),
        FIGURES,
        args.baseline,
        args.repeats,
    )


if __name__ == '__main__':
    main()
