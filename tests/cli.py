"""Run the ``hsv`` command line in a subprocess, as a user would."""

import subprocess

from conftest import VENV_BIN


def run_hsv(*args, env=None, timeout=300, check=False):
    """Run ``hsv ARGS``; returns the CompletedProcess (text mode)."""
    result = subprocess.run(
        [str(VENV_BIN / 'hsv'), *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=timeout,
        check=False,
    )
    if check and result.returncode != 0:
        raise AssertionError(f'hsv {args} failed ({result.returncode}):\n{result.stderr}')
    return result


def assert_one_line_error(result, *fragments):
    """A user error: non-zero exit, no traceback, the last stderr line names the problem."""
    assert result.returncode != 0, result.stdout
    assert 'Traceback' not in result.stderr, result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert 'error' in last, result.stderr
    for fragment in fragments:
        assert fragment in last, result.stderr
