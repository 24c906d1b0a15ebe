"""Measurements run in a checkout of the repository, so that two checkouts compare side by side.

A benchmark that takes ``--baseline DIR`` (another checkout, e.g. one made by
``git archive <commit> | tar -x -C DIR``) runs each measurement in a fresh process with that
checkout's packages first on ``PYTHONPATH`` (node processes inherit it), alternating between
the checkouts: the speed of a shared 2-core VM drifts from minute to minute, so only figures
taken in turn compare.
"""

import json
import os
import pathlib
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
