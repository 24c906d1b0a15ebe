"""Speed of this checkout against another one, measured in one run (on demand, not a test).

    .venv/bin/python benchmarks/bench_compare.py BASE [--repeats 3] [--samples 200]

BASE is another checkout of the repository, for example the main branch before a change:
``git archive main | tar -x -C /tmp/base``. Its packages are imported first (on PYTHONPATH,
with this venv's dependencies and executables); this checkout's are the venv's own. Every
measurement is a fresh process, and the two checkouts alternate (base, this, base, this, ...)
``--repeats`` times each, so that the drift of a shared machine falls on both alike. Printed
per figure: the median and range of each checkout and the ratio this / base of the medians
(> 1: this checkout is faster):

- offline: real-time factor of the 100 s altitude-velocity scenario simulated offline
  (``hsv_controller.simulation.simulate``);
- batch: runs per minute of the batch simulator on ``--samples`` draws of CL and CD in
  +-50 % (``hsv_controller.batch.simulate_batch``), the same scenario;
- lockstep: real-time factor of the same scenario through the hsv_plant and hsv_controller
  processes in lockstep (``hsv_bringup.session.run_graph``, the launcher collecting nothing).

The lockstep runs start nodes: export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a
ROS_DOMAIN_ID of your own first.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

PACKAGE_DIRS = ('hsv_bag', 'hsv_sim', 'hsv_controller', 'gm_tuner', 'ros2_ws/src/hsv_bringup')

# Run in the child; uses only interfaces that both checkouts have.
MEASURE = """
import json, sys, time
import numpy as np
from hsv_controller.scenarios import scenario
from hsv_controller.gains import PAPER_GAINS
plan = scenario('altitude-velocity')
figure, samples = sys.argv[1], int(sys.argv[2])
if figure == 'offline':
    from hsv_controller.simulation import simulate
    started = time.perf_counter()
    simulate(plan, PAPER_GAINS)
    value = plan.duration / (time.perf_counter() - started)
elif figure == 'batch':
    from hsv_controller.batch import simulate_batch
    from hsv_sim.vehicle import Uncertainty
    draws = np.random.default_rng(0).uniform(0.5, 1.5, size=(samples, 2))
    batch = [Uncertainty(cl=float(a), cd=float(b)) for a, b in draws]
    started = time.perf_counter()
    simulate_batch(plan, batch, gains=PAPER_GAINS)
    value = 60.0 * samples / (time.perf_counter() - started)
else:
    from hsv_bringup.session import RunConfig, run_graph
    outcome = run_graph(RunConfig(scenario=plan.name, quiet=True, collect=False))
    assert outcome.completed, outcome.reason
    value = plan.duration / outcome.run_seconds
print(json.dumps(value))
"""
FIGURES = {
    'offline': 'offline simulation, x real time',
    'batch': 'batch simulation, runs/min',
    'lockstep': 'lockstep ROS run, x real time',
}


def measure(figure, checkout, samples):
    env = dict(os.environ)
    if checkout is not None:
        paths = [str(checkout / d) for d in PACKAGE_DIRS if (checkout / d).is_dir()]
        env['PYTHONPATH'] = os.pathsep.join([*paths, env.get('PYTHONPATH', '')]).rstrip(os.pathsep)
    result = subprocess.run(
        [sys.executable, '-c', MEASURE, figure, str(samples)],
        env=env,
        cwd='/',  # no checkout's top-level directories on the path
        capture_output=True,
        text=True,
        timeout=1800,
    )
    if result.returncode != 0:
        raise RuntimeError(f'{figure} ({checkout or "this checkout"}) failed:\n{result.stderr}')
    return json.loads(result.stdout.strip().splitlines()[-1])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('base', type=pathlib.Path, help='the other checkout')
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--samples', type=int, default=200)
    parser.add_argument('--figures', nargs='+', choices=list(FIGURES), default=list(FIGURES))
    args = parser.parse_args(argv)
    base = args.base.resolve()
    if not (base / 'hsv_sim').is_dir():
        parser.error(f'{base} is not a checkout of the repository (no hsv_sim/)')
    values = {figure: {'base': [], 'this': []} for figure in args.figures}
    for repeat in range(args.repeats):
        for figure in args.figures:
            for label, checkout in (('base', base), ('this', None)):
                value = measure(figure, checkout, args.samples)
                values[figure][label].append(value)
                print(f'  run {repeat + 1} {figure:8s} {label}: {value:.4g}', flush=True)
    print(f'\n{"figure":34s} {"base median [range]":>26s} {"this median [range]":>26s}  ratio')
    for figure, runs in values.items():
        cells = []
        for label in ('base', 'this'):
            v = runs[label]
            cells.append(f'{statistics.median(v):9.4g} [{min(v):.4g}, {max(v):.4g}]')
        ratio = statistics.median(runs['this']) / statistics.median(runs['base'])
        print(f'{FIGURES[figure]:34s} {cells[0]:>26s} {cells[1]:>26s}  {ratio:.3f}')


if __name__ == '__main__':
    main()
