"""Robustness benchmark (on demand, not a test; `make bench`).

    .venv/bin/python benchmarks/bench_robust.py [--scalar 3] [--batch 2000] [--samples 4000]
                                                [--batch-size 1000] [--json]

Prints, measured in the same run on this machine (ratios are what to read: the machine is
shared and its absolute speed varies; the CPU-time rates are the ones a loaded machine
distorts least, the wall-clock ones are what a user waits):

1. the compiled kernels of the batch simulator (:mod:`hsv_sim.compiled`): seconds to compile
   them into an empty cache, and to load them in a fresh process once cached (what each Dask
   worker pays once), each in its own Python process (imports included);
2. runs per minute of the 100 s altitude-velocity scenario: the scalar offline simulation
   (``hsv_controller.simulation.simulate``, ``--scalar`` runs) against the batch simulator
   (``hsv_controller.batch.simulate_batch``, ``--batch`` samples in one call, CL and CD
   uniform in +-50 %), and their ratio;
3. the Monte Carlo engine (``gm_tuner.robust.engine``, ``--samples`` samples in batches of
   ``--batch-size``) in this process, on a local Dask cluster of one worker and of two,
   side by side: runs per minute wall and per CPU (this process and the workers, whose CPU
   time is counted when they exit), the two-worker speed-up over one worker, and the fixed
   cost of each (the same batches of a 0.01 s scenario: cluster start-up, a kernel load per
   worker, the linear prediction of every sample, scheduling and serialization).

The kernels are cached in a temporary directory for the run (``HSV_KERNEL_CACHE``), so the
figures do not depend on what an earlier run left in ``~/.cache/hsv``.
"""

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

from gm_tuner.robust.engine import run_montecarlo
from gm_tuner.robust.montecarlo import SamplingSpec
from gm_tuner.robust.multipliers import uncertainty
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate

SCENARIO = scenario('altitude-velocity')
PAIR = ('cl_scale', 'cd_scale')
OVERHEAD_DURATION = 0.01  # s: a scenario of one step, to time what does not fly
# A fresh interpreter that builds the batch simulator's kernels (one sample, one step).
FIRST_BATCH = (
    'import time; t = time.perf_counter(); '
    'from hsv_controller.batch import simulate_batch; '
    'from hsv_controller.scenarios import scenario; from hsv_sim.vehicle import Uncertainty; '
    f"simulate_batch(scenario('altitude-velocity').with_duration({OVERHEAD_DURATION}), "
    '[Uncertainty()]); print(time.perf_counter() - t)'
)


def samples(count, seed=0):
    values = SamplingSpec(PAIR, samples=count, seed=seed).draw()
    return [uncertainty(dict(zip(PAIR, row, strict=True))) for row in values]


def runs_per_minute(count, seconds):
    return 60.0 * count / seconds


def children_cpu():
    """CPU seconds of this process's children that have exited (the Dask workers)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(function):
    """(result, wall s, CPU s of this process and its exited children) of function()."""
    wall, cpu, children = time.perf_counter(), time.process_time(), children_cpu()
    result = function()
    cpu = time.process_time() - cpu + children_cpu() - children
    return result, time.perf_counter() - wall, cpu


def first_batch_seconds():
    """(wall s, CPU s) of a fresh process's first batch (imports, then compile or load the
    kernels)."""
    cpu = children_cpu()
    output = subprocess.run(
        [sys.executable, '-c', FIRST_BATCH], capture_output=True, text=True, check=True
    )
    return float(output.stdout.split()[-1]), children_cpu() - cpu


def time_kernels():
    cold, cold_cpu = first_batch_seconds()  # the cache is empty: numba compiles
    warm, warm_cpu = first_batch_seconds()  # a second process finds the machine code
    return {'compile_s': cold, 'compile_cpu_s': cold_cpu, 'load_s': warm, 'load_cpu_s': warm_cpu}


def time_scalar(count):
    batch = samples(count)
    _, wall, cpu = timed(lambda: [simulate(SCENARIO, PAPER_GAINS, uncertainty=s) for s in batch])
    return runs_per_minute(count, wall), runs_per_minute(count, cpu)


def time_batch(count):
    batch = samples(count)
    _, wall, cpu = timed(lambda: simulate_batch(SCENARIO, batch, gains=PAPER_GAINS))
    return runs_per_minute(count, wall), runs_per_minute(count, cpu)


def time_engine(count, batch_size, workers, duration=None):
    spec = SamplingSpec(PAIR, samples=count, seed=1)
    result, wall, cpu = timed(
        lambda: run_montecarlo(
            spec, PAPER_GAINS, batch_size=batch_size, workers=workers, duration=duration
        )
    )
    return {
        'runs_per_min': runs_per_minute(count, wall),
        'runs_per_cpu_min': runs_per_minute(count, cpu),
        'wall_s': wall,
        'cpu_s': cpu,
        'engine': result.engine,
        'unstable': result.summary['unstable']['failures'],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--scalar', type=int, default=3, help='scalar runs (default 3)')
    parser.add_argument('--batch', type=int, default=2000, help='batch samples (default 2000)')
    parser.add_argument('--samples', type=int, default=4000, help='Monte Carlo samples')
    parser.add_argument('--batch-size', type=int, default=1000, help="the engine's batches")
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    os.environ['HSV_KERNEL_CACHE'] = tempfile.mkdtemp(prefix='bench-robust-kernels-')

    def say(text):  # each figure as soon as it is measured (the whole run takes minutes)
        if not args.json:
            print(text, flush=True)

    say('100 s altitude-velocity scenario, CL and CD uniform in +-50 %, paper gains')
    figures: dict[str, object] = {'kernels': time_kernels()}
    kernels = figures['kernels']
    say(
        f'compiled kernels, a new process (imports included), wall / CPU s: '
        f'{kernels["compile_s"]:.1f} / {kernels["compile_cpu_s"]:.1f} to compile (empty '
        f'cache), {kernels["load_s"]:.1f} / {kernels["load_cpu_s"]:.1f} to load (cached)'
    )
    say('                            wall runs/min   CPU runs/min')
    scalar = figures['scalar_runs_per_min'], figures['scalar_runs_per_cpu_min'] = time_scalar(
        args.scalar
    )
    say(f'  scalar simulate:          {scalar[0]:10.0f}   {scalar[1]:10.0f}')
    batch = figures['batch_runs_per_min'], figures['batch_runs_per_cpu_min'] = time_batch(
        args.batch
    )
    say(f'  batch ({args.batch:5d} samples):  {batch[0]:10.0f}   {batch[1]:10.0f}')
    figures['batch_over_scalar'] = batch[0] / scalar[0]
    figures['batch_over_scalar_cpu'] = batch[1] / scalar[1]
    say(
        f'  batch over scalar:        {figures["batch_over_scalar"]:9.0f}x   '
        f'{figures["batch_over_scalar_cpu"]:9.0f}x'
    )
    say(f'Monte Carlo engine, {args.samples} samples in batches of {args.batch_size}:')
    say(
        '                wall runs/min   CPU runs/min   fixed cost wall / CPU s'
        '   CPU runs/min less the fixed cost'
    )
    engines = {}
    for label, workers in (('in-process', None), ('1 worker', 1), ('2 workers', 2)):
        entry = time_engine(args.samples, args.batch_size, workers)
        fixed = time_engine(args.samples, args.batch_size, workers, OVERHEAD_DURATION)
        entry['fixed_wall_s'], entry['fixed_cpu_s'] = fixed['wall_s'], fixed['cpu_s']
        # The flying alone: the run less its fixed cost.
        entry['flying_runs_per_cpu_min'] = runs_per_minute(
            args.samples, entry['cpu_s'] - entry['fixed_cpu_s']
        )
        engines[label] = entry
        say(
            f'  {label:12s} {entry["runs_per_min"]:10.0f}   {entry["runs_per_cpu_min"]:12.0f}'
            f'   {entry["fixed_wall_s"]:10.1f} / {entry["fixed_cpu_s"]:<8.1f}'
            f'   {entry["flying_runs_per_cpu_min"]:10.0f}   ({entry["engine"]})'
        )
    figures['engines'] = engines
    one, two = engines['1 worker'], engines['2 workers']
    figures['two_over_one_worker'] = two['runs_per_min'] / one['runs_per_min']
    figures['two_over_one_worker_cpu'] = two['runs_per_cpu_min'] / one['runs_per_cpu_min']
    figures['two_over_one_worker_flying'] = (one['wall_s'] - one['fixed_wall_s']) / (
        two['wall_s'] - two['fixed_wall_s']
    )
    say(
        f'  two workers over one: {figures["two_over_one_worker"]:.2f}x wall, '
        f'{figures["two_over_one_worker_cpu"]:.2f}x per CPU, '
        f'{figures["two_over_one_worker_flying"]:.2f}x wall less the fixed cost'
    )
    load = figures['load_average'] = os.getloadavg()
    say(f'load average at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} (2 cores: free < 2)')
    if args.json:
        json.dump(figures, sys.stdout, indent=2)
        print()
    return 0


if __name__ == '__main__':
    sys.exit(main())
