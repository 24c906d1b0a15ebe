"""Benchmark of the control law against another checkout; run on demand.

Prints, for this checkout and for the checkout ``--baseline DIR`` (e.g. one made by
``git archive <commit> | tar -x -C DIR``), measured in the same run and alternating between
the two (the speed of a shared 2-core VM drifts from minute to minute):
- the real-time factor of the offline simulation of the 100 s altitude-velocity scenario;
- the time of one ``Controller.update`` (the law, the limits, the anti-windup);
and the ratios this / baseline of the medians. Each measurement runs in a fresh process with
that checkout's packages first on ``PYTHONPATH``. Without ``--baseline`` only this checkout.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ('hsv_sim', 'hsv_controller', 'gm_tuner', 'ros2_ws/src/hsv_bringup')
MEASURE = """
import json, time
import numpy as np
from hsv_controller.controller import Controller, trim_values
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import paper_trim, simulate

plan = scenario('altitude-velocity')
start = time.perf_counter()
run = simulate(plan, PAPER_GAINS)
offline = plan.duration / (time.perf_counter() - start)
point = paper_trim()
controller = Controller(trim_values(point), PAPER_GAINS, 'altitude')
x, x_dot = np.array(point.x, dtype=float), np.zeros(len(point.x))
count = 20000
start = time.perf_counter()
for _ in range(count):
    controller.update(x, x_dot)
update = (time.perf_counter() - start) / count
print(json.dumps({'offline_rtf': offline, 'update_us': update * 1e6,
                  'final_h': float(run.state('h')[-1])}))
"""


def measure(root):
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(str(root / p) for p in PACKAGES)
    out = subprocess.run(
        [sys.executable, '-c', MEASURE], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def summary(values):
    return f'{statistics.median(values):9.3f} (range {min(values):.3f} .. {max(values):.3f})'


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--repeats', type=int, default=5, help='runs of each checkout')
    args = parser.parse_args()
    trees = {'this': HERE}
    if args.baseline:
        trees['baseline'] = args.baseline.resolve()
    results = {name: [] for name in trees}
    for _ in range(args.repeats):
        for name, root in trees.items():
            results[name].append(measure(root))
    for name, runs in results.items():
        print(f'{name:9s} {trees[name]}')
        rtf, update = [r['offline_rtf'] for r in runs], [r['update_us'] for r in runs]
        print(f'  offline simulation, real-time factor: {summary(rtf)}')
        print(f'  Controller.update, us:                {summary(update)}')
    if args.baseline:
        this, base = results['this'], results['baseline']
        for key, label in (('offline_rtf', 'offline RTF'), ('update_us', 'update time')):
            ratio = statistics.median(r[key] for r in this) / statistics.median(
                r[key] for r in base
            )
            print(f'ratio this / baseline, {label}: {ratio:.3f}')
        same = this[0]['final_h'] == base[0]['final_h']
        print(f'final altitude bit-identical to the baseline: {same}')


if __name__ == '__main__':
    main()
