"""What a node process or an ``hsv`` command imports to start (docs/development.md).

A structural check, not a timed one: each entry point is imported in a fresh interpreter and
the heavy libraries it loaded are read from ``sys.modules``. A node imports its numerics, not
those of the services it may answer later (the tuner's cascade and scheduler), nor scipy
(the trim's root is hsv_sim.roots), nor the bag reader and writer unless it records or
replays. benchmarks/bench_startup.py measures what this saves.
"""

import json
import os
import subprocess
import sys

import pytest

# Each costs a node process from 0.1 to 0.6 s of CPU to import.
HEAVY = (
    'dask',
    'matplotlib',
    'numba',
    'scipy.integrate',
    'scipy.interpolate',
    'scipy.linalg',
    'scipy.optimize',
    'scipy.stats',
)
BAG_FILES = ('mcap', 'zstandard', 'hsv_bag.reader', 'hsv_bag.writer')

NODES = {
    'hsv_sim.ros.plant_node': HEAVY + BAG_FILES,
    'hsv_controller.ros.controller_node': HEAVY + BAG_FILES,
    'gm_tuner.ros.tuner_node': HEAVY + BAG_FILES,
    'hsv_sim.ros.recorder_node': HEAVY,
    'hsv_sim.ros.replay_node': HEAVY,
    'hsv_sim.ros.recording_plant': HEAVY,
    'hsv_bringup.ros.foxglove_bridge': HEAVY,
}
# `hsv CMD --help` imports the command's module and builds its parser, as every call does.
COMMANDS = {
    'step': HEAVY + BAG_FILES,
    'bag': HEAVY,
    'tune': HEAVY + BAG_FILES,
    'simulate': HEAVY + BAG_FILES,
}

# Every `hsv --help` and `hsv SUB --help` (parsers only): none of the numerics' libraries,
# nor rclpy (the parsers' defaults come from gm_tuner.defaults, the runs import the rest).
HELP_ONLY = ('dask', 'distributed', 'matplotlib', 'numba', 'rclpy', 'scipy')
HELP = """
from hsv_bringup.cli import SUBCOMMANDS, main
for args in (['--help'], *([name, '--help'] for name in SUBCOMMANDS)):
    try:
        main(args)
    except SystemExit:
        pass
"""

PROBE = """
import json, sys
{code}
print(json.dumps(sorted(sys.modules)))
"""
CLI = """
from hsv_bringup.cli import main
try:
    main([{command!r}, '--help'])
except SystemExit:
    pass
"""


def loaded(code):
    """The modules a fresh interpreter holds after running ``code`` (outside the checkout,
    whose top-level package folders would shadow the installed packages)."""
    result = subprocess.run(
        [sys.executable, '-c', PROBE.format(code=code)],
        capture_output=True,
        text=True,
        cwd=os.path.dirname(sys.executable),
        check=True,
    )
    return set(json.loads(result.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize('module', sorted(NODES))
def test_a_node_module_imports_no_heavy_library(module):
    modules = loaded(f'import {module}')
    assert module in modules
    assert not modules.intersection(NODES[module])


@pytest.mark.parametrize('command', sorted(COMMANDS))
def test_an_hsv_command_imports_no_heavy_library(command):
    modules = loaded(CLI.format(command=command))
    assert f'hsv_bringup.cli.{command}' in modules
    assert not modules.intersection(COMMANDS[command])


def test_the_probe_sees_a_heavy_import():
    """The check can fail: the cascade does import scipy.linalg, the writer mcap."""
    modules = loaded('import gm_tuner.cascade, hsv_bag.writer')
    assert {'scipy.linalg', 'mcap', 'hsv_bag.writer'} <= modules


def test_hsv_help_and_every_subcommand_s_help_import_no_numerics_library_nor_rclpy():
    modules = loaded(HELP)
    assert {f'hsv_bringup.cli.{name}' for name in ('robust', 'schedule', 'up', 'demo')} <= modules
    assert not {name for name in modules if name.split('.')[0] in HELP_ONLY}
