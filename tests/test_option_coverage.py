"""Every ``hsv`` option and every declared node parameter is exercised by some test.

The options are read from the real argparse parser (every subcommand, nested ones included),
the parameters from the real nodes (declared in this process, each one as its executable
declares it). A test function or fixture covers an option when its source holds, as string
literals, the command's words and the option (``'--max-rtf'`` or ``'--max-rtf=15'``); it covers a
parameter when it holds ``'name:=...'`` (``--ros-args -p``) or the name itself (a parameter
set, a parameter file), or the ``hsv`` option that sets it. A new option or parameter without
a test fails here. ``python tests/test_option_coverage.py`` prints the coverage list.
"""

import argparse
import ast
import pathlib
import sys

import pytest

HERE = pathlib.Path(__file__).resolve().parent
# Parameters rclpy declares on every node.
STANDARD_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
# Parameter names that are also ordinary words of the tests (loop names, file names): only the
# ``name:=`` form or the hsv option that sets them counts.
COMMON_WORDS = {
    'bag',
    'controller',
    'duration',
    'loop',
    'mode',
    'output',
    'preset',
    'rate',
    'scenario',
    'start',
    'topics',
    'variant',
    'altitude',
    'velocity',
}
# What names a node in a test: its name, class, parameter file or the helper that starts it.
NODE_MARKERS = {
    'hsv_plant': ('hsv_plant', 'HsvPlant', 'plant.yaml'),
    'hsv_controller': ('hsv_controller', 'HsvController', 'controller.yaml', 'gains_paper.yaml'),
    'gm_tuner': ('gm_tuner', 'GmTuner', 'tuner.yaml'),
    'hsv_recorder': ('hsv_recorder', 'Recorder', 'start_recorder', 'recorder.yaml'),
    'hsv_replay': ('hsv_replay', 'Replay', 'replay.yaml'),
}
# The hsv options that set a node parameter.
SET_BY_OPTION = {
    ('hsv_plant', 'velocity'): ('up', '--velocity'),
    ('hsv_plant', 'altitude'): ('up', '--altitude'),
    ('hsv_plant', 'variant'): ('up', '--variant'),
    ('hsv_plant', 'duration'): ('up', '--duration'),
    ('hsv_plant', 'real_time_factor'): ('up', '--rtf'),
    ('hsv_plant', 'max_real_time_factor'): ('up', '--max-rtf'),
    ('hsv_plant', 'cl_scale'): ('up', '--cl-scale'),
    ('hsv_plant', 'cd_scale'): ('up', '--cd-scale'),
    ('hsv_controller', 'scenario'): ('up', '--scenario'),
    ('hsv_recorder', 'output'): ('up', '--record'),
    ('hsv_replay', 'bag'): ('replay', 'bag'),
    ('hsv_replay', 'rate'): ('replay', '--rate'),
    ('hsv_replay', 'start'): ('replay', '--start'),
    ('hsv_replay', 'loop'): ('replay', '--loop'),
    ('hsv_replay', 'topics'): ('replay', '--topics'),
    ('hsv_replay', 'setpoints_only'): ('replay', '--setpoints-only'),
    # hsv replay passes the law's setpoint topics; --setpoints-only re-flies exactly those.
    ('hsv_replay', 'setpoints'): ('replay', '--setpoints-only'),
    ('hsv_replay', 'wait_for_subscribers'): ('replay', '--wait-for-subscribers'),
}


# Options and parameters known to have no working test, with the reason; the check fails when
# one of them gets a test (then delete it here) as well as when any other one lacks one. Empty:
# every option and parameter has a test.
KNOWN_GAPS: dict[str, str] = {}
KNOWN_PARAMETER_GAPS: dict[str, str] = {}


# -- what there is -------------------------------------------------------------------------


def cli_options():
    """[(command words, option)] of every hsv subcommand; positionals by their dest."""
    from hsv_bringup.cli import build_parser

    found = []

    def walk(words, parser):
        for action in parser._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    walk((*words, name), sub)
            elif words:
                found.append(
                    (words, action.option_strings[0] if action.option_strings else action.dest)
                )

    walk((), build_parser())
    return found


def declared_parameters(tmp_path):
    """{node name: parameter names} as the five nodes declare them (real nodes, this process)."""
    import rclpy
    from bag_helpers import write_bag
    from gm_tuner.ros.tuner_node import GmTuner
    from hsv_controller.ros.controller_node import HsvController
    from hsv_sim.ros.plant_node import HsvPlant
    from hsv_sim.ros.recorder_node import Recorder
    from hsv_sim.ros.replay_node import Replay

    bag = tmp_path / 'bag'
    write_bag(bag, steps=3)
    args = ['--ros-args', '-p', f'output:={tmp_path / "recorded"}', '-p', f'bag:={bag}']
    rclpy.init(args=args)
    try:
        declared = {}
        for factory in (HsvPlant, HsvController, GmTuner, Recorder, Replay):
            node = factory()
            try:
                declared[node.get_name()] = sorted(set(node._parameters) - STANDARD_PARAMETERS)
            finally:
                if hasattr(node, 'writer'):
                    node.writer.close()
                node.destroy_node()
        return declared
    finally:
        rclpy.shutdown()


# -- what the tests hold -------------------------------------------------------------------


# Calls whose first string argument names a parameter being set.
PARAMETER_SETTERS = {'Parameter', 'double', 'string', 'set_one', 'assert_refused_and_kept'}
# Helpers that start a node and pass their keyword arguments on as parameters.
NODE_STARTERS = {'start_recorder'}


def _strings(node):
    """String literals; a parameter set by a call, Parameter('rate', ...), also as 'rate:='."""
    for child in ast.walk(node):
        if isinstance(child, ast.Constant) and isinstance(child.value, str):
            yield child.value
        elif isinstance(child, ast.Call):
            function = child.func
            called = (
                function.id if isinstance(function, ast.Name) else getattr(function, 'attr', '')
            )
            if called in NODE_STARTERS:
                yield from (f'{keyword.arg}:=' for keyword in child.keywords if keyword.arg)
            if called in PARAMETER_SETTERS:
                for argument in child.args[:2]:
                    if isinstance(argument, ast.Constant) and isinstance(argument.value, str):
                        yield argument.value + ':='
                        break


def _names(node):
    """Identifiers: names, attributes and keyword arguments (Gains(kp_h=...) sets kp_h)."""
    for child in ast.walk(node):
        if isinstance(child, ast.Name):
            yield child.id
        elif isinstance(child, ast.Attribute):
            yield child.attr
        elif isinstance(child, ast.keyword) and child.arg:
            yield child.arg


def _module_table(tree):
    """{name: node} of a module's top-level functions, classes and constants, and
    {name: (module, name)} of what it imports from the test directory's own modules."""
    own, imported = {}, {}
    local = {path.stem for path in HERE.glob('*.py')}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            own[node.name] = node
        elif isinstance(node, ast.Assign | ast.AnnAssign):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for target in targets:
                if isinstance(target, ast.Name):
                    own[target.id] = node
        elif isinstance(node, ast.ImportFrom) and node.module in local and not node.level:
            for alias in node.names:
                imported[alias.asname or alias.name] = (node.module, alias.name)
    return own, imported


def functions_of_the_tests():
    """{'file::function': its string literals and identifiers} over tests/test_*.py.

    Fixtures count as tests. A function also holds what the module-level helpers and
    constants it names hold, transitively: those of its own file and those it imports from
    the test directory's modules (``run(*args)`` helpers that add the command's name, a
    ``Run`` class that starts ``hsv up --foxglove``, tables of parametrized cases).
    """
    tables = {
        path.stem: _module_table(ast.parse(path.read_text(), filename=str(path)))
        for path in sorted(HERE.glob('*.py'))
    }
    functions = {}
    for path in sorted(HERE.glob('test_*.py')):
        if path.name == pathlib.Path(__file__).name:
            continue
        for name, node in tables[path.stem][0].items():
            if not isinstance(node, ast.FunctionDef):
                continue
            seen, pending, strings, names = set(), [(path.stem, name)], set(), set()
            while pending:
                module, current = pending.pop()
                own, imported = tables[module]
                if current in imported:
                    pending.append(imported[current])
                    continue
                if (module, current) in seen or current not in own:
                    continue
                seen.add((module, current))
                strings.update(_strings(own[current]))
                referenced = set(_names(own[current]))
                names.update(referenced)
                pending.extend((module, n) for n in referenced if n in own or n in imported)
            functions[f'{path.name}::{name}'] = strings | names
    return functions


def _holds(strings, literal, prefix_separator):
    return literal in strings or any(s.startswith(literal + prefix_separator) for s in strings)


def option_coverage(options, functions):
    """{(words, option): [tests]}; a positional is covered by running its command."""
    coverage = {}
    for words, option in options:
        coverage[(words, option)] = [
            name
            for name, strings in functions.items()
            if all(word in strings for word in words)
            and (not option.startswith('-') or _holds(strings, option, '='))
        ]
    return coverage


def parameter_coverage(declared, functions, options_covered):
    """{(node, parameter): [tests]}: set by name in a test that names the node, or by the hsv
    option that sets it."""
    coverage = {}
    for node, names in declared.items():
        markers = NODE_MARKERS.get(node, (node,))
        for name in names:
            tests = [
                test
                for test, strings in functions.items()
                if _holds(strings, name, ':=')
                and (name not in COMMON_WORDS or any(s.startswith(name + ':=') for s in strings))
                and any(marker in item for item in strings for marker in markers)
            ]
            option = SET_BY_OPTION.get((node, name))
            if option is not None:
                words, flag = (option[0],), option[1]
                tests += [
                    f'via hsv {option[0]} {flag}: {t}' for t in options_covered[(words, flag)]
                ]
            coverage[(node, name)] = tests
    return coverage


# -- the checks ----------------------------------------------------------------------------


@pytest.fixture(scope='module')
def functions():
    return functions_of_the_tests()


def test_the_parser_is_read_whole():
    options = cli_options()
    commands = {words for words, _ in options}
    assert {('up',), ('step',), ('bag', 'info'), ('bag', 'export'), ('demo',)} <= commands
    assert (('up',), '--max-rtf') in options and (('step',), 'loop') in options


def test_every_hsv_option_has_a_test(functions):
    coverage = option_coverage(cli_options(), functions)
    missing = sorted(
        ' '.join((*words, option)) for (words, option), tests in coverage.items() if not tests
    )
    assert missing == sorted(KNOWN_GAPS)


def test_every_node_parameter_has_a_test(functions, ros_env, tmp_path):
    declared = declared_parameters(tmp_path)
    assert set(declared) == {
        'hsv_plant',
        'hsv_controller',
        'gm_tuner',
        'hsv_recorder',
        'hsv_replay',
    }
    options = option_coverage(cli_options(), functions)
    coverage = parameter_coverage(declared, functions, options)
    missing = sorted(f'{node} {name}' for (node, name), tests in coverage.items() if not tests)
    assert missing == sorted(KNOWN_PARAMETER_GAPS)


def test_the_matcher_tells_covered_from_not():
    functions = {
        'a::test_up': {'up', '--max-rtf=15', 'queue_depth:=5', 'start_recorder'},
        'b::test_other': {'--rtf', 'output:=x'},
    }
    options = option_coverage([(('up',), '--max-rtf'), (('up',), '--rtf')], functions)
    assert options == {(('up',), '--max-rtf'): ['a::test_up'], (('up',), '--rtf'): []}
    parameters = parameter_coverage(
        {'hsv_recorder': ['queue_depth', 'output']}, functions, {(('up',), '--record'): []}
    )
    assert parameters == {
        ('hsv_recorder', 'queue_depth'): ['a::test_up'],
        ('hsv_recorder', 'output'): [],
    }


def main():
    import os
    import tempfile

    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    functions = functions_of_the_tests()
    options = option_coverage(cli_options(), functions)
    for (words, option), tests in options.items():
        print(f'hsv {" ".join(words)} {option}: {", ".join(tests) or "NOT COVERED"}')
    with tempfile.TemporaryDirectory() as tmp:
        declared = declared_parameters(pathlib.Path(tmp))
    for (node, name), tests in parameter_coverage(declared, functions, options).items():
        print(f'{node} {name}: {", ".join(tests[:3]) or "NOT COVERED"}')


if __name__ == '__main__':
    sys.path.insert(0, str(HERE))
    main()
