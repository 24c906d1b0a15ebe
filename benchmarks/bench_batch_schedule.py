"""Speed of the batch simulator's schedule lookup (on demand, not a test; `make bench`).

    .venv/bin/python benchmarks/bench_batch_schedule.py [--batch 200] [--repeats 3]
    git show main:hsv_controller/hsv_controller/batch.py > /tmp/batch_main.py
    .venv/bin/python benchmarks/bench_batch_schedule.py --baseline /tmp/batch_main.py

Prints runs per minute (wall and CPU) of ``hsv_controller.batch.simulate_batch`` on the 100 s
altitude-velocity scenario, ``--batch`` samples (CL and CD uniform in +-50 %) per call, with

- the paper's fixed gains,
- the shipped default schedule (plain cells: bilinear),
- the same schedule with every cell triangulated (a mesh node at each centre, four
  triangles a cell: every lookup searches a cell's triangles),

measured in turn ``--repeats`` times, the best of each kept (the machine is shared: read the
ratios). ``--baseline FILE`` adds the same figures of another version of the batch module
(a file), measured in the same rounds, and the ratios of this version to it; a version that
refuses a mesh prints 'refused'. The kernels are compiled before the rounds (not timed).
"""

import argparse
import importlib.util
import os
import pathlib
import sys
import tempfile
import time

from gm_tuner.robust.montecarlo import SamplingSpec
from gm_tuner.robust.multipliers import uncertainty
from hsv_bringup.ros import config_files
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import ScheduleError, load_schedule

from hsv_controller import batch as batch_module

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / 'tests'))
from mesh_schedules import triangulated  # noqa: E402 (the tests' triangulated schedules)

SCENARIO = scenario('altitude-velocity')
PAIR = ('cl_scale', 'cd_scale')


def module_from(path):
    spec = importlib.util.spec_from_file_location('_baseline_batch', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def runs_per_minute(module, schedule, samples):
    """(wall, CPU) runs per minute of one call, or None if ``module`` refuses ``schedule``."""
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        module.simulate_batch(SCENARIO, samples, gains=PAPER_GAINS, schedule=schedule)
    except ScheduleError:
        return None
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return 60.0 * len(samples) / wall, 60.0 * len(samples) / cpu


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--batch', type=int, default=200, help='samples per call (default 200)')
    parser.add_argument('--repeats', type=int, default=3, help='rounds (default 3)')
    parser.add_argument('--baseline', help='another batch module (a .py file) to compare')
    args = parser.parse_args(argv)
    os.environ['HSV_KERNEL_CACHE'] = tempfile.mkdtemp(prefix='bench-batch-schedule-')
    plain = load_schedule(config_files.schedule_file('default'))
    cells = [(i, j) for i in range(plain.speeds.size - 1) for j in range(plain.altitudes.size - 1)]
    flown = {
        'fixed gains': None,
        'plain schedule': plain,
        'mesh schedule': triangulated(plain, cells),
    }
    versions = {'this': batch_module}
    if args.baseline:
        versions['baseline'] = module_from(args.baseline)
    draws = SamplingSpec(PAIR, samples=args.batch, seed=0).draw()
    samples = [uncertainty(dict(zip(PAIR, row, strict=True))) for row in draws]
    for module in versions.values():  # compile every kernel first
        for schedule in flown.values():
            runs_per_minute(module, schedule, samples[:1])
    best: dict = {}
    for _ in range(args.repeats):
        for label, schedule in flown.items():
            for version, module in versions.items():
                rates = runs_per_minute(module, schedule, samples)
                kept = best.get((version, label))
                if rates is None or kept is None or rates[1] > kept[1]:
                    best[(version, label)] = rates
    mesh = f'{len(cells)} cells triangulated, {len(cells)} mesh nodes'
    print(f'100 s altitude-velocity scenario, {args.batch} samples a call, best of {args.repeats}')
    print(f'shipped schedule {plain.shape[0]} x {plain.shape[1]}; mesh: {mesh}')
    print(f'{"":16s}' + ''.join(f'{v + " wall/CPU runs/min":>32s}' for v in versions))
    for label in flown:
        row = f'{label:16s}'
        for version in versions:
            rates = best[(version, label)]
            row += f'{"refused":>32s}' if rates is None else f'{rates[0]:22.0f} / {rates[1]:7.0f}'
        this, baseline = best[('this', label)], best.get(('baseline', label))
        if this is not None and baseline is not None:
            row += f'   this/baseline CPU {this[1] / baseline[1]:.3f}'
        print(row)
    fixed = best[('this', 'fixed gains')][1]
    for label in ('plain schedule', 'mesh schedule'):
        print(f'{label} over fixed gains (this, CPU): {best[("this", label)][1] / fixed:.3f}')
    load = os.getloadavg()
    print(f'load average at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} (2 cores)')
    return 0


if __name__ == '__main__':
    sys.exit(main())
