"""Time of the guarded domain of the envelope map against another checkout; on demand.

    .venv/bin/python benchmarks/bench_envelope.py --baseline DIR

Prints, for this checkout and for the checkout ``--baseline DIR`` (e.g. one made by
``git archive <commit> | tar -x -C DIR``), measured in the same run and alternating between
the two (benchmarks/checkouts.py):
- the time of one closed-loop evaluation at a flight condition (the tuner's closed loops at
  the nominal (V, h) = (4500 m/s, 33500 m), :func:`gm_tuner.guarded_domain.condition_loops`,
  and every guardian factor of them: the work of one sample of a line's zero search), with
  the nominal design of preset cascade;
- the time of the guarded domain of that design on a small grid (``hsv envelope --speeds
  4000 5000 500 --altitudes 32000 35000 1000``, its trim map made once outside the timing),
  and a hash of the domain, which must be the same in both checkouts;
and the ratios this / baseline of the medians.
"""

from checkouts import checkout_parser, compare, run_in

MEASURE = """
import hashlib, json, time
from gm_tuner.guarded_domain import condition_loops, guarded_domain
from gm_tuner.presets import preset
from hsv_bringup.cli.envelope import NOMINAL, nominal_design
from hsv_controller.controller import ActuatorLimits
from hsv_sim.trim_map import grid_axis, trim_map

chosen = preset('cascade')
gains = nominal_design(chosen)
count = 100
start = time.perf_counter()
for _ in range(count):
    condition_loops(*NOMINAL, chosen).map_factors(gains)
condition = (time.perf_counter() - start) / count
envelope = trim_map(
    grid_axis(4000.0, 5000.0, 500.0), grid_axis(32000.0, 35000.0, 1000.0), ActuatorLimits().delta_e
)
start = time.perf_counter()
domain = guarded_domain(envelope, gains, chosen)
seconds = time.perf_counter() - start
text = json.dumps(domain.as_dict(), sort_keys=True)
print(json.dumps({
    'condition_ms': condition * 1e3,
    'domain_seconds': seconds,
    'domain_sha256': hashlib.sha256(text.encode()).hexdigest(),
}))
"""
FIGURES = (
    ('condition_ms', 'one condition (loops + factors), ms', 'condition'),
    ('domain_seconds', 'guarded domain, small grid, s', 'domain'),
)


def main():
    args = checkout_parser(__doc__.splitlines()[0], repeats=3).parse_args()
    results = compare(
        lambda root: run_in(root, ['-c', MEASURE]), FIGURES, args.baseline, args.repeats
    )
    if args.baseline:
        runs = results['this'] + results['baseline']
        same = {r['domain_sha256'] for r in runs} == {runs[0]['domain_sha256']}
        print(f'guarded domains identical: {same}')


if __name__ == '__main__':
    main()
