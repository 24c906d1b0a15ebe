"""Benchmark of the control law and the simulations against another checkout; on demand.

Prints, for this checkout and for the checkout ``--baseline DIR`` (e.g. one made by
``git archive <commit> | tar -x -C DIR``), measured in the same run and alternating between
the two (the speed of a shared 2-core VM drifts from minute to minute; benchmarks/checkouts.py):
- the real-time factor and the time of the offline simulation of the 100 s
  altitude-velocity scenario, and whether its whole trajectory is bit-identical between
  the checkouts (a hash of every recorded column);
- the time of one ``Controller.update`` (the law, the limits, the anti-windup);
- with ``--batch N``: runs per minute of the batch simulator (``simulate_batch``) on N draws
  of CL and CD in +-50 %, the same scenario;
- with ``--lockstep``: the real-time factor of the same scenario through the hsv_plant and
  hsv_controller processes in lockstep (``run_graph``, the launcher collecting nothing;
  export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a ROS_DOMAIN_ID of your own first);
and the ratios this / baseline of the medians. Each measurement runs in a fresh process with
that checkout's packages first on ``PYTHONPATH`` (node processes inherit it). Without
``--baseline`` only this checkout.
"""

import argparse
import pathlib

from checkouts import compare, run_in

MEASURE = """
import hashlib, json, sys, time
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
trajectory = hashlib.sha256()
for column in (run.t, run.x, run.u, run.unsaturated, run.references, run.theta_command):
    trajectory.update(np.ascontiguousarray(column).tobytes())
figures = {
    'offline_rtf': offline,
    'offline_seconds': plan.duration / offline,
    'update_us': update * 1e6,
    'final_h': float(run.state('h')[-1]),
    'trajectory_sha256': trajectory.hexdigest(),
}
batch, lockstep = int(sys.argv[1]), sys.argv[2] == '1'
if batch:
    from hsv_controller.batch import simulate_batch
    from hsv_sim.vehicle import Uncertainty
    draws = np.random.default_rng(0).uniform(0.5, 1.5, size=(batch, 2))
    samples = [Uncertainty(cl=float(a), cd=float(b)) for a, b in draws]
    start = time.perf_counter()
    simulate_batch(plan, samples, gains=PAPER_GAINS)
    figures['batch_runs_per_min'] = 60.0 * batch / (time.perf_counter() - start)
if lockstep:
    from hsv_bringup.ros.session import RunConfig, run_graph
    outcome = run_graph(RunConfig(scenario=plan.name, quiet=True, collect=False))
    assert outcome.completed, outcome.reason
    figures['lockstep_rtf'] = plan.duration / outcome.run_seconds
print(json.dumps(figures))
"""
FIGURES = (
    ('offline_rtf', 'offline simulation, real-time factor', 'offline RTF'),
    ('offline_seconds', 'offline simulation, s', 'offline time'),
    ('update_us', 'Controller.update, us', 'update time'),
    ('batch_runs_per_min', 'batch simulation, runs per minute', 'batch runs/min'),
    ('lockstep_rtf', 'lockstep ROS run, real-time factor', 'lockstep RTF'),
)


def measure(root, batch=0, lockstep=False):
    return run_in(root, ['-c', MEASURE, str(batch), '1' if lockstep else '0'])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--repeats', type=int, default=5, help='runs of each checkout')
    parser.add_argument('--batch', type=int, default=0, help='samples of a batch run (0: none)')
    parser.add_argument('--lockstep', action='store_true', help='also a lockstep ROS run')
    args = parser.parse_args()
    results = compare(
        lambda root: measure(root, args.batch, args.lockstep), FIGURES, args.baseline, args.repeats
    )
    if args.baseline:
        this, base = results['this'], results['baseline']
        same = {r['trajectory_sha256'] for r in this + base} == {this[0]['trajectory_sha256']}
        print(f'offline trajectories (t, x, u, commands, setpoints) bit-identical: {same}')


if __name__ == '__main__':
    main()
