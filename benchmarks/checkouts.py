"""Measurements run in a checkout of the repository, so that two checkouts compare side by side.

A benchmark that takes ``--baseline DIR`` (another checkout, e.g. one made by
``git archive <commit> | tar -x -C DIR``) runs each measurement in a fresh process with that
checkout's packages first on ``PYTHONPATH`` (node processes inherit it), alternating between
the checkouts: the speed of a shared 2-core VM drifts from minute to minute, so only figures
taken in turn compare.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = (
    'hsv_bag',
    'hsv_sim',
    'hsv_controller',
    'gm_tuner',
    'ros2_ws/src/hsv_bringup',
)


def checkout_parser(description, repeats):
    """An argument parser with ``--baseline DIR`` (another checkout to compare) and
    ``--repeats N`` (runs of each checkout, default ``repeats``)."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument('--baseline', type=pathlib.Path, help='another checkout to compare')
    parser.add_argument('--repeats', type=int, default=repeats, help='runs of each checkout')
    return parser


def run_in(root, arguments):
    """Run ``python *arguments`` with the packages of checkout ``root``; the JSON document it
    prints last (one line, or indented with its braces at the start of a line)."""
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join(str(root / p) for p in PACKAGES if (root / p).is_dir())
    out = subprocess.run(
        [sys.executable, *arguments],
        env=env,
        cwd='/',  # no checkout's top-level package directories on the path
        capture_output=True,
        text=True,
    )
    if out.returncode:
        raise RuntimeError(
            f'python {" ".join(map(str, arguments))} in {root} failed ({out.returncode}):\n'
            f'{out.stderr.strip()[-3000:]}'
        )
    text = out.stdout.strip()
    return json.loads(text[text.rfind('\n{') + 1 :])


def summary(values):
    """Median and range of one figure's runs."""
    return f'{statistics.median(values):9.3f} (range {min(values):.3f} .. {max(values):.3f})'


def compare(measure, figures, baseline=None, repeats=5):
    """``measure(root)`` (a dict of figures) ``repeats`` times in this checkout and in
    ``baseline`` (another checkout, or None), in turn; prints per checkout the median and range
    of each of ``figures`` present ((key, title, label) triples), then the ratios this /
    baseline of the medians. Returns the runs per checkout name ('this', 'baseline')."""
    trees = {'this': HERE}
    if baseline:
        trees['baseline'] = pathlib.Path(baseline).resolve()
    results = {name: [] for name in trees}
    for _ in range(repeats):
        for name, root in trees.items():
            results[name].append(measure(root))
    measured = [f for f in figures if f[0] in results['this'][0]]
    for name, runs in results.items():
        print(f'{name:9s} {trees[name]}')
        for key, title, _ in measured:
            print(f'  {title + ":":38s} {summary([r[key] for r in runs])}')
    if baseline:
        this, base = results['this'], results['baseline']
        for key, _, label in measured:
            ratio = statistics.median(r[key] for r in this) / statistics.median(
                r[key] for r in base
            )
            print(f'ratio this / baseline, {label}: {ratio:.3f}')
    return results
