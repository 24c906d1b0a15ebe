"""A first install is quiet: the editable install of `make venv` prints no warning block.

setuptools reports each editable install of a package in this flat layout with a 12-line
"Editable installation" block (a warning that says nothing to act on here, see the Makefile);
`make venv` filters that one message. This installs one package as `make venv` does (pip's
build isolation, so the setuptools pip builds with, the newest on the index), into a
temporary venv of its own (this one's packages stay as they are), with the Makefile's filter
and without it (the control: the block is there to be filtered, and the check can see it).
"""

import os
import pathlib
import re
import shlex
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow


def makefile_filter():
    """The environment assignment the Makefile puts before its editable install."""
    text = (ROOT / 'Makefile').read_text()
    value = re.search(r'^QUIET_EDITABLE := (.*)$', text, re.MULTILINE).group(1)
    assert re.search(r'^\t\$\(QUIET_EDITABLE\) \$\(PY\) -m pip install .*-e ', text, re.MULTILINE)
    name, _, setting = value.partition('=')
    return {name: shlex.split(setting)[0]}


def editable_install(tmp_path, extra_env):
    venv = tmp_path / 'venv'
    subprocess.run([sys.executable, '-m', 'venv', '--without-pip', venv], check=True)
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONWARNINGS'} | extra_env
    # This venv's pip, installing into the other one (--python).
    command = [sys.executable, '-m', 'pip', '--python', str(venv / 'bin' / 'python')]
    command += ['install', '--quiet', '--disable-pip-version-check', '--no-deps']
    command += ['-e', str(ROOT / 'hsv_bag')]
    done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return done.stdout + done.stderr


def test_the_editable_install_prints_nothing(tmp_path):
    assert editable_install(tmp_path, makefile_filter()) == ''


def test_without_the_filter_setuptools_prints_its_block(tmp_path):
    output = editable_install(tmp_path, {})
    assert 'Editable installation' in output
