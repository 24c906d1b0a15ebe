"""Guardian-map tuner benchmark (on demand, not a test; `make bench`).

    .venv/bin/python benchmarks/bench_tuner.py [--repeats 5] [--cases 300] [--json]
    .venv/bin/python benchmarks/bench_tuner.py --baseline DIR [--rounds 3]

Prints, measured in the same run on this machine:

1. wall (and CPU) time of the whole ``paper`` cascade (trim and linearization excluded),
   median of ``--repeats`` runs;
2. one exact guarded interval (Kp_theta of the pitch stage at its tuned value, 5 x 5
   deflated loop, region alpha -0.02, xi 0.1, omega 5) against a 10 000-point eigenvalue
   scan of the same gain over the same window: the time of each, their ratio, and the
   error of the scan's interval ends against the exact ends (bounded by the grid step);
3. on ``--cases`` seeded random families A0 + r A1 (n = 2..6) and random regions: the
   number of boundary crossings in r in [-3, 3] (exact, from the map's zeros, each checked
   to change the number of poles inside) and how many of them a 100-, 1 000- and 10 000-
   point scan cannot see (two crossings in one grid cell that cancel, or several merged).

With ``--baseline DIR`` (another checkout, see benchmarks/checkouts.py) it measures 1. and 2.
in this checkout and in DIR, in turn, ``--rounds`` times (fresh processes, each checkout's
packages on PYTHONPATH, the scan of this file in both), and prints each round's figures and
the ratios baseline / this of the cascade time and of one exact interval, with whether the
two checkouts give the same bits for the tuned gains and the interval.
"""

import argparse
import json
import pathlib
import statistics
import sys
import time

import numpy as np
from gm_tuner.cascade import paper_linear_model, run_cascade
from gm_tuner.intervals import closed_loop_eigenvalues, guarded_interval, map_zeros
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.stages import affine_in_gain

SCAN_POINTS = 10_000


def time_cascade(repeats):
    linear_model = paper_linear_model()
    walls, cpus = [], []
    result = None
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        result = run_cascade(preset('paper'), linear_model)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return result, statistics.median(walls), statistics.median(cpus)


def scan_interval(A0, A1, r0, region, left, right, points):
    """The run of grid points inside the region that contains r0: (lo, hi) grid estimates."""
    gains = np.linspace(left, right, points)
    inside = region.contains(closed_loop_eigenvalues(A0, A1, gains))
    start = int(np.argmin(np.abs(gains - r0)))
    lo = hi = start
    while lo > 0 and inside[lo - 1]:
        lo -= 1
    while hi < points - 1 and inside[hi + 1]:
        hi += 1
    # The boundary lies between the last inside and the first outside grid point.
    return (gains[max(lo - 1, 0)] + gains[lo]) / 2, (gains[hi] + gains[min(hi + 1, points - 1)]) / 2


def interval_versus_scan(result, repeats=20):
    report = next(r for r in result.stages if r.result.stage == 'pitch')
    name = 'kp_theta'
    A0, A1 = affine_in_gain(report.stage, report.tuned_at, name)
    r0 = report.tuned_at[name]
    region = report.result.region
    started = time.perf_counter()
    for _ in range(repeats):
        exact = guarded_interval(A0, A1, r0, region)
    exact_time = (time.perf_counter() - started) / repeats
    width = exact[1] - exact[0]
    left, right = exact[0] - 0.5 * width, exact[1] + 0.5 * width
    started = time.perf_counter()
    scanned = scan_interval(A0, A1, r0, region, left, right, SCAN_POINTS)
    scan_time = time.perf_counter() - started
    step = (right - left) / (SCAN_POINTS - 1)
    return {
        'gain': name,
        'region': region.describe(),
        'exact_interval': list(exact),
        'scan_interval': list(scanned),
        'scan_step': step,
        'scan_end_errors': [abs(scanned[0] - exact[0]), abs(scanned[1] - exact[1])],
        'exact_seconds': exact_time,
        'scan_seconds': scan_time,
        'scan_over_exact': scan_time / exact_time,
    }


def random_family(rng):
    n = int(rng.integers(2, 7))
    A0 = rng.standard_normal((n, n))
    if rng.random() < 0.5:
        return A0, rng.standard_normal((n, n))
    return A0, np.outer(rng.standard_normal(n), rng.standard_normal(n))


def random_region(rng):
    return Region(
        alpha=rng.uniform(-1.0, 1.0),
        xi=rng.uniform(0.05, 0.95) if rng.random() < 0.6 else None,
        omega=rng.uniform(0.5, 4.0) if rng.random() < 0.6 else None,
    )


def inside_counts(eigenvalues, region, part):
    """Number of poles strictly inside one part of the region (per matrix of a stack)."""
    return region.part_membership(eigenvalues)[part].sum(axis=-1)


def missed_crossings(cases, grids, half_width=3.0, seed=1):
    """Exact crossings in [-half_width, half_width] and, per grid size, how many a scan misses."""
    rng = np.random.default_rng(seed)
    total = 0
    missed = dict.fromkeys(grids, 0)
    for _ in range(cases):
        A0, A1 = random_family(rng)
        region = random_region(rng)
        zeros = map_zeros(A0, A1, region)
        scans = {}
        for points in grids:
            gains = np.linspace(-half_width, half_width, points)
            scans[points] = (gains, closed_loop_eigenvalues(A0, A1, gains))
        for part in region.parts:
            exact = []
            for crossing in zeros.crossings:
                r = crossing.gain
                if crossing.part != part or abs(r) >= half_width:
                    continue
                eps = 1e-7 * (1.0 + abs(r))
                counts = inside_counts(
                    closed_loop_eigenvalues(A0, A1, np.array([r - eps, r + eps])),
                    region,
                    part,
                )
                if counts[0] != counts[1]:
                    exact.append((r, int(counts[1] - counts[0])))
            total += len(exact)
            for points, (gains, eigenvalues) in scans.items():
                counts = inside_counts(eigenvalues, region, part)
                cells = np.searchsorted(gains, [r for r, _ in exact]) - 1
                for cell in set(cells.tolist()):
                    in_cell = [
                        change for (r, change), c in zip(exact, cells, strict=True) if c == cell
                    ]
                    seen = abs(int(counts[cell + 1] - counts[cell]))
                    # The scan sees one event where the net change is nonzero; all others in
                    # the cell are invisible to it.
                    missed[points] += len(in_cell) - (1 if seen else 0)
    return total, missed


def compare(baseline, rounds, repeats):
    """Figures 1. and 2. of this checkout and ``baseline``, in turn, ``rounds`` times."""
    from checkouts import HERE, run_in

    trees = {'this': HERE, 'baseline': baseline.resolve()}
    arguments = [__file__, '--json', '--cases', '0', '--repeats', str(repeats)]
    results: dict = {name: [] for name in trees}
    for round_index in range(1, rounds + 1):
        for name, root in trees.items():
            figures = run_in(root, arguments)
            results[name].append(figures)
            versus = figures['interval_versus_scan']
            print(
                f'round {round_index} {name:8s}: cascade {figures["cascade_wall_seconds"]:.3f} s '
                f'wall ({figures["cascade_cpu_seconds"]:.3f} s CPU); exact interval '
                f'{versus["exact_seconds"] * 1e3:.3f} ms, scan {versus["scan_seconds"] * 1e3:.1f} '
                f'ms, scan / exact {versus["scan_over_exact"]:.0f}',
                flush=True,
            )
        this, base = results['this'][-1], results['baseline'][-1]
        cascade = base['cascade_wall_seconds'] / this['cascade_wall_seconds']
        exact = (
            base['interval_versus_scan']['exact_seconds']
            / this['interval_versus_scan']['exact_seconds']
        )
        print(
            f'round {round_index} baseline / this: cascade {cascade:.2f}, exact interval '
            f'{exact:.2f}',
            flush=True,
        )
    first = results['this'][0]
    same = all(
        r['cascade_gains'] == first['cascade_gains']
        and r['interval_versus_scan']['exact_interval']
        == first['interval_versus_scan']['exact_interval']
        for r in results['this'] + results['baseline']
    )
    print(f'tuned gains and exact interval bit-identical between the checkouts: {same}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--cases', type=int, default=300)
    parser.add_argument('--json', action='store_true')
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--rounds', type=int, default=3, help='turns of each checkout')
    args = parser.parse_args()
    if args.baseline:
        compare(args.baseline, args.rounds, args.repeats)
        return

    result, wall, cpu = time_cascade(args.repeats)
    versus = interval_versus_scan(result)
    grids = (100, 1_000, SCAN_POINTS)
    total, missed = missed_crossings(args.cases, grids)
    figures = {
        'cascade_wall_seconds': wall,
        'cascade_cpu_seconds': cpu,
        'cascade_gains': result.gains.as_dict(),
        'cascade_sweeps': {r.result.stage: r.result.sweeps for r in result.stages},
        'interval_versus_scan': versus,
        'random_cases': args.cases,
        'random_crossings': total,
        'scan_missed': {str(points): count for points, count in missed.items()},
    }
    if args.json:
        json.dump(figures, sys.stdout, indent=2)
        print()
        return
    print(f'paper cascade: {wall:.3f} s wall, {cpu:.3f} s CPU (median of {args.repeats})')
    for report in result.stages:
        stage = report.result
        print(f'  {stage.stage:<10} {stage.sweeps:>3} sweeps ({stage.accelerated} accelerated)')
    print(
        f'one guarded interval ({versus["gain"]}, {versus["region"]}): '
        f'exact {versus["exact_seconds"] * 1e3:.2f} ms, {SCAN_POINTS}-point scan '
        f'{versus["scan_seconds"] * 1e3:.1f} ms, scan / exact = {versus["scan_over_exact"]:.0f}'
    )
    lo, hi = versus['exact_interval']
    print(
        f'  exact ({lo:.10g}, {hi:.10g}); scan end errors '
        f'{versus["scan_end_errors"][0]:.2e}, {versus["scan_end_errors"][1]:.2e} '
        f'(grid step {versus["scan_step"]:.2e})'
    )
    print(f'random families: {args.cases} cases, {total} exact boundary crossings in [-3, 3]')
    for points in grids:
        print(f'  {points:>6}-point scan misses {missed[points]}')


if __name__ == '__main__':
    main()
