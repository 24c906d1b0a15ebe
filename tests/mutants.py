"""Mutation check: put one small plausible bug into a copy of the code, run its tests, repeat.

``make mutants`` (or ``python tests/mutants.py``) samples mutants of three groups of modules,
deterministically (``--seed``), and reports how many the tests kill: ``numerics`` (model,
trim, linearization, integration, control law, controller, guardian maps, tuner), ``bag``
(the bag library) and ``new`` (the code written after those two: Monte Carlo, certificates,
scheduling, the batch simulator and its kernels, the trim map, ranges, launch domains, the
Foxglove bridge's helpers, reference shaping, maneuver files). ``--group new`` samples one
group only; ``--numerics N``, ``--bag N``, ``--new N`` set the sample sizes. A mutant is one
operator changed at one place of the source:

    a + b <-> a - b,  a * b <-> a / b,  -a -> a,  not a -> a,  and <-> or,
    < <-> <=,  > <-> >=,  == <-> !=,  in <-> not in,  integer n -> n + 1

applied to the module's syntax tree and written back with ``ast.unparse`` into a copy of the
packages that comes first on ``PYTHONPATH``; the working tree is never touched. Each mutant
runs the test files of its module (``TARGETS``) with ``pytest -x``; a failure or a time-out
kills it. The unmutated copy is run first, and a test file that fails there is left out (and
said so).

The batch simulator's kernels (:mod:`hsv_sim.compiled`) are compiled by numba from source
generated at run time and cached in ``HSV_KERNEL_CACHE`` under the hash of that source. Every
run here has a kernel cache of its own (never the user's): the unmutated run fills it, and a
mutant of any module whose generated source is unchanged loads the same machine code, which is
right since a kernel file is named by the hash of its whole text. The mutants of the module
that does that naming (``KERNEL_SOURCES``) get an empty cache each: they are compiled from
the mutated source, whatever a mistake in the naming by hash would do.

A mutant that no test can kill because it changes nothing a caller can observe (``<`` and
``<=`` on floats that differ only at exact equality, a cache's size, a hash's length) is
declared on its line, or on a comment line right above it: ``# mutants: equivalent (why)``
covers every mutant of the line, ``# mutants: equivalent LtE -> Lt (why)`` only the one of
that description. A declared mutant is still drawn (the sample of a seed does not change)
but not run: it is reported with its reason and left out of the score.

``--tests DIR`` runs another set of tests (say, an older checkout's ``tests/``) against the
same mutants, to compare two versions of the suite.

Why a script of our own: mutmut and cosmic-ray instrument or rewrite the installed package
and drive pytest themselves; here the packages are ament_python packages installed in
editable mode next to ROS wheels, and the test selection per module matters more than the
tool. The script is small, deterministic, and needs nothing beyond the venv.
"""

import argparse
import ast
import concurrent.futures
import dataclasses
import os
import pathlib
import queue
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
# Module source files (relative to the repository) -> the test files (or FILE::TEST) that guard
# them.
MODEL_TESTS = ('test_model.py', 'test_limits_at_edges.py', 'test_published_numbers.py')
LAW_TESTS = (
    'test_control_law_by_hand.py',
    'test_controller_discrete.py',
    'test_controller_linear.py',
    'test_limits_at_edges.py',
    'test_stage_lines.py',
)
TUNER_TESTS = (
    'test_guardian_bialternate.py',
    'test_guardian_maps.py',
    'test_guardian_intervals.py',
    'test_tuner_regions.py',
    'test_tuner_paper.py',
    'test_limits_at_edges.py',
    'test_stage_lines.py',
)
BAG_TESTS = ('test_bag_files.py', 'test_bag_log_time.py', 'test_time_fields.py')
# The code written after the groups above: Monte Carlo, certificates, scheduling, the batch
# simulator and its compiled kernels, the trim map, input ranges, launch domains, the
# Foxglove bridge's pure helpers. Its guards are offline test files only (``-m 'not ros'``,
# OFFLINE_GROUPS), a few per module, so that one mutant's run stays short.
ROBUST_TESTS = (
    'test_robust_montecarlo.py',
    'test_robust_engine.py',
    'test_engine_sigterm.py',
    'test_engine_cluster.py',
)
DOMAIN_TESTS = (
    'test_domain_edge_zeros.py',
    *(
        f'test_robust_cli.py::test_domain_{name}'
        for name in (
            'json_writes_infinity_only_where_no_boundary_exists',
            'reports_the_box_verdicts',
        )
    ),
)
CERTIFICATE_TESTS = (
    'test_envelope_crossings.py',
    'test_robust_certificates.py',
    'test_certificate_boundary_pole.py',
)
SCHEDULE_TESTS = (
    'test_schedule_parts.py',
    'test_schedule_regions.py',
    'test_guarded_domain_models.py',
    'test_schedule_defaults.py',
    'test_schedule_designer_counts.py',
    'test_schedule_breakpoints.py',
    'test_schedule_walk_limits.py',
    *(f'test_envelope_schedule.py::test_{name}' for name in (
        'guarded_domain_agrees_with_eigenvalues_at_every_point',
        'schedule_interpolates_bilinearly_and_holds_its_edges',
        'schedule_from_guardian_maps_covers_a_small_envelope',
    )),
)  # fmt: skip
BATCH_TESTS = (
    'test_plant_core.py',
    'test_compiled_kernels.py',
    'test_robust_batch.py',
    'test_batch_settling.py',
    'test_compiled_ufuncs.py',
)
TARGETS = {
    'numerics': {
        **{f'hsv_sim/hsv_sim/{m}.py': MODEL_TESTS for m in (
            'atmosphere', 'dynamics', 'trim', 'linearize', 'integrate', 'envelope', 'vehicle',
        )},
        **{f'hsv_controller/hsv_controller/{m}.py': LAW_TESTS for m in (
            'control_law', 'controller', 'closed_loop', 'gains', 'setpoints',
        )},
        **{f'gm_tuner/gm_tuner/{m}.py': TUNER_TESTS for m in (
            'bialternate', 'guardian', 'region', 'pencil', 'intervals', 'deflation', 'stages',
            'iteration',
        )},
    },
    'bag': {
        f'hsv_bag/hsv_bag/{m}.py': BAG_TESTS
        for m in ('cdr', 'definitions', 'flatten', 'log_time', 'metadata', 'qos', 'reader',
                  'writer')
    },
    'new': {
        **{f'gm_tuner/gm_tuner/robust/{m}.py': ROBUST_TESTS for m in ('engine', 'montecarlo')},
        'gm_tuner/gm_tuner/robust/samples.py': ('test_robust_samples.py',),
        'gm_tuner/gm_tuner/robust/domain.py': DOMAIN_TESTS,
        **{f'gm_tuner/gm_tuner/robust/{m}.py': CERTIFICATE_TESTS for m in (
            'chebyshev', 'certificate', 'multipliers',
        )},
        **{f'gm_tuner/gm_tuner/{m}.py': SCHEDULE_TESTS for m in (
            'scheduling', 'guarded_domain', 'region_family',
        )},
        'hsv_sim/hsv_sim/plant.py': BATCH_TESTS,
        'hsv_sim/hsv_sim/compiled.py': BATCH_TESTS,
        'hsv_controller/hsv_controller/batch.py': BATCH_TESTS,
        'hsv_sim/hsv_sim/trim_map.py': (
            'test_trim_map_grid.py',
            'test_envelope_schedule.py::test_trim_map_matches_the_trim_and_says_why_not',
            'test_trim_map_marginal.py',
        ),
        'hsv_sim/hsv_sim/ranges.py': (
            'test_input_checks.py', 'test_limits_at_edges.py',
            'test_attack_numbers.py::test_every_range_is_stated_in_the_ros_interface_document',
        ),
        'ros2_ws/src/hsv_bringup/hsv_bringup/ros/domains.py': ('test_domains_offline.py',),
        'ros2_ws/src/hsv_bringup/hsv_bringup/ros/foxglove_bridge.py': (
            'test_foxglove_bridge_pure.py',
        ),
        'hsv_controller/hsv_controller/reference_model.py': ('test_reference_shaping.py',),
        'hsv_controller/hsv_controller/maneuver_files.py': ('test_maneuver_files.py',),
    },
}  # fmt: skip
# Modules of which only some top-level functions or classes are sampled: the parts an offline
# test can run (the rest needs an rclpy context: nodes, graph probes), or the part that is new.
ONLY = {
    'hsv_sim/hsv_sim/plant.py': ('BatchPlant',),
    'ros2_ws/src/hsv_bringup/hsv_bringup/ros/domains.py': (
        'locks_directory', 'current_domain', 'parse_domain', '_lock', '_close',
        '_vehicle_lock_name', 'DomainClaim', '_in_use', '_starting',
    ),
    'ros2_ws/src/hsv_bringup/hsv_bringup/ros/foxglove_bridge.py': (
        'is_loopback', 'check_settings', 'parameter_name', 'split_parameter_name',
        'foxglove_parameter', 'ros_parameter', 'setpoint_value',
    ),
}  # fmt: skip
OFFLINE_GROUPS = frozenset({'new'})
# The module that names the compiled kernels' files by the hash of their source
# (hsv_sim.compiled): its mutants run with an empty kernel cache of their own, so that each is
# compiled from the mutated source whatever a mistake in the naming would do. The modules that
# only write kernel source (hsv_controller.batch) share the run's cache: the unmutated naming
# gives a mutated source a file of its own, and an unchanged one the same machine code (which
# saves compiling the plant's kernels again for every mutant of the batch controller).
KERNEL_SOURCES = frozenset(('hsv_sim/hsv_sim/compiled.py',))
DEFAULT_SAMPLE = {'numerics': 30, 'bag': 15, 'new': 30}
TIMEOUT = 240.0  # s per mutant: longer is a hang, which counts as killed

_SWAPS = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.Lt: ast.LtE,
    ast.LtE: ast.Lt,
    ast.Gt: ast.GtE,
    ast.GtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.In: ast.NotIn,
    ast.NotIn: ast.In,
    ast.And: ast.Or,
    ast.Or: ast.And,
}


@dataclasses.dataclass(frozen=True)
class Mutant:
    path: str  # relative to the repository
    index: int  # the mutation point's position in ast.walk order
    line: int
    description: str


def _docstring_nodes(tree):
    """Constant nodes that are docstrings (never mutated)."""
    nodes = set()
    for node in ast.walk(tree):
        body = getattr(node, 'body', None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            if isinstance(body[0].value, ast.Constant):
                nodes.add(id(body[0].value))
    return nodes


def _nodes_of(tree, names):
    """ids of the nodes inside the module's top-level functions and classes ``names``."""
    inside = set()
    for statement in tree.body:
        if isinstance(statement, ast.FunctionDef | ast.ClassDef) and statement.name in names:
            inside.update(id(node) for node in ast.walk(statement))
    return inside


def mutation_points(tree, only=None):
    """[(index, node, description)] of every place an operator can be changed (in the
    top-level functions and classes named ``only``, if given)."""
    points = []
    skip = _docstring_nodes(tree)
    inside = None if only is None else _nodes_of(tree, only)
    for index, node in enumerate(ast.walk(tree)):
        if inside is not None and id(node) not in inside:
            continue
        if isinstance(node, ast.BinOp | ast.AugAssign) and type(node.op) in _SWAPS:
            new = _SWAPS[type(node.op)].__name__
            points.append((index, node, f'{type(node.op).__name__} -> {new}'))
        elif isinstance(node, ast.BoolOp) and type(node.op) in _SWAPS:
            points.append(
                (index, node, f'{type(node.op).__name__} -> {_SWAPS[type(node.op)].__name__}')
            )
        elif isinstance(node, ast.Compare) and type(node.ops[0]) in _SWAPS:
            old = type(node.ops[0])
            points.append((index, node, f'{old.__name__} -> {_SWAPS[old].__name__}'))
        elif isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.Not):
            points.append((index, node, f'drop {type(node.op).__name__}'))
        elif isinstance(node, ast.Constant) and type(node.value) is int and id(node) not in skip:
            points.append((index, node, f'{node.value} -> {node.value + 1}'))
    return points


def mutate(source, index):
    """The source with the mutation at ``index`` applied (ast.unparse of the changed tree)."""
    tree = ast.parse(source)
    parents = {}
    for node in ast.walk(tree):
        for child in ast.iter_child_nodes(node):
            parents[id(child)] = node
    for position, node in enumerate(ast.walk(tree)):
        if position != index:
            continue
        if isinstance(node, ast.BinOp | ast.AugAssign | ast.BoolOp):
            node.op = _SWAPS[type(node.op)]()
        elif isinstance(node, ast.Compare):
            node.ops[0] = _SWAPS[type(node.ops[0])]()
        elif isinstance(node, ast.UnaryOp):
            parent = parents[id(node)]
            for field, value in ast.iter_fields(parent):
                if value is node:
                    setattr(parent, field, node.operand)
                elif isinstance(value, list):
                    setattr(parent, field, [node.operand if v is node else v for v in value])
        elif isinstance(node, ast.Constant):
            node.value += 1
        return ast.unparse(ast.fix_missing_locations(tree))
    raise IndexError(index)


PRAGMA = re.compile(r'#\s*mutants:\s*equivalent\b\s*(?P<what>[^(]*?)\s*\((?P<why>.*)\)\s*$')


def equivalent_reason(lines, mutant):
    """The reason given by a ``# mutants: equivalent`` pragma (module doc) that covers
    ``mutant`` in the module's source ``lines``, else None."""
    own = lines[mutant.line - 1] if 0 < mutant.line <= len(lines) else ''
    above = lines[mutant.line - 2] if mutant.line > 1 else ''
    candidates = [own]
    if above.lstrip().startswith('#'):
        candidates.append(above)
    for line in candidates:
        match = PRAGMA.search(line)
        if match and match['what'] in ('', mutant.description):
            return match['why']
    return None


def mutants_at(group, places):
    """Every mutant at the PATH:LINE ``places`` of ``group``'s modules (no sampling)."""
    chosen = []
    for path in TARGETS[group]:
        file = REPO / path
        if not file.is_file():
            continue
        for index, node, description in mutation_points(
            ast.parse(file.read_text()), ONLY.get(path)
        ):
            mutant = Mutant(path, index, getattr(node, 'lineno', 0), description)
            if f'{path}:{mutant.line}' in places:
                chosen.append(mutant)
    return sorted(chosen, key=lambda m: (m.path, m.line, m.index))


def sample_mutants(group, count, seed):
    candidates = []
    for path in TARGETS[group]:
        file = REPO / path
        if not file.is_file():
            continue
        tree = ast.parse(file.read_text())
        for index, node, description in mutation_points(tree, ONLY.get(path)):
            candidates.append(Mutant(path, index, getattr(node, 'lineno', 0), description))
    chosen = random.Random(f'{seed}-{group}').sample(candidates, min(count, len(candidates)))
    return sorted(chosen, key=lambda m: (m.path, m.line, m.index)), len(candidates)


def package_directories():
    """The directories of the packages (those holding a package.xml), ros2_ws's included
    (where the others are links to the top-level ones)."""
    manifests = [*REPO.glob('*/package.xml'), *REPO.glob('ros2_ws/src/*/package.xml')]
    return sorted({manifest.parent for manifest in manifests if not manifest.parent.is_symlink()})


def package_copy(destination):
    """Copies of every package's Python tree under ``destination`` (one sys.path entry), and
    links to its data directories beside them (hsv_bringup's config, launch and layouts,
    which it finds next to its Python tree when it is not installed)."""
    for package in package_directories():
        source = package / package.name
        if source.is_dir():
            shutil.copytree(
                source, destination / package.name, ignore=shutil.ignore_patterns('__pycache__')
            )
        for data in package.iterdir():
            skip = data == source or data.name == 'resource' or data.suffix == '.egg-info'
            if data.is_dir() and not skip and not (destination / data.name).exists():
                (destination / data.name).symlink_to(data)


def copy_of(path, source_root):
    """Where the module ``path`` (relative to the repository) is in the copy."""
    for package in package_directories():
        relative = package.relative_to(REPO)
        if pathlib.Path(path).is_relative_to(relative):
            return source_root / pathlib.Path(path).relative_to(relative)
    raise ValueError(f'{path} is in no package')


def run_tests(tests_dir, files, timeout, kernels, offline, source_root, unmutated=False):
    """'passed', 'failed', 'timeout' (or 'untested': no file) for ``files`` of ``tests_dir``
    on the copy; with ``unmutated``, every test runs and the answer is the list of ``files``
    with a failing test.

    kernels: the ``HSV_KERNEL_CACHE`` of the run (module doc); offline: only the tests
    marked neither ``ros`` nor ``container``.
    """
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(source_root), env.get('PYTHONPATH', '')])
    env['PYTHONDONTWRITEBYTECODE'] = '1'
    markers = ['-m', 'not ros and not container'] if offline else []
    command = [
        sys.executable, '-m', 'pytest', '-rfE' if unmutated else '-x', '-q',
        '-p', 'no:cacheprovider', '-o', 'addopts=', *markers, '--rootdir', str(tests_dir),
        *(str(tests_dir / f) for f in files),
    ]  # fmt: skip
    env['HSV_KERNEL_CACHE'] = str(kernels)
    if not files:
        return 'untested'  # pytest without a file would run the whole directory
    try:
        result = subprocess.run(
            command, cwd=tests_dir, env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return 'timeout'
    if unmutated:
        failed = {line.split()[1].split(' ')[0] for line in result.stdout.splitlines()
                  if line.startswith(('FAILED ', 'ERROR '))}  # fmt: skip
        return [f for f in files if any(_covers(f, node) for node in failed)]
    return 'passed' if result.returncode == 0 else 'failed'


def _covers(entry, node):
    """Whether the test ``node`` (FILE::TEST[PARAMS]) is one of the guard ``entry``'s."""
    return node == entry or node.startswith((f'{entry}::', f'{entry}['))


def run_mutant(mutant, guards, kernels, args, offline, source_root):
    """'passed', 'failed' or 'timeout' of ``guards`` with ``mutant`` applied in the copy
    ``source_root`` (restored afterwards)."""
    target = copy_of(mutant.path, source_root)
    original = target.read_text()
    target.write_text(mutate((REPO / mutant.path).read_text(), mutant.index))
    try:
        with tempfile.TemporaryDirectory(dir=kernels.parent) as fresh:
            cache = fresh if mutant.path in KERNEL_SOURCES else kernels
            tests_dir = args.tests.resolve()
            return run_tests(tests_dir, guards, args.timeout, cache, offline, source_root)
    finally:
        target.write_text(original)


def timed(mutant, guards, kernels, args, offline, source_root):
    """(run_mutant's outcome, seconds it took)."""
    started = time.monotonic()
    outcome = run_mutant(mutant, guards, kernels, args, offline, source_root)
    return outcome, time.monotonic() - started


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seed', default='0', help='sampling seed (default 0)')
    parser.add_argument('--numerics', type=int, default=DEFAULT_SAMPLE['numerics'])
    parser.add_argument('--bag', type=int, default=DEFAULT_SAMPLE['bag'])
    parser.add_argument('--new', type=int, default=DEFAULT_SAMPLE['new'])
    parser.add_argument(
        '--group',
        action='append',
        choices=tuple(TARGETS),
        help='sample only this group (repeatable; default: every group)',
    )
    parser.add_argument('--tests', type=pathlib.Path, default=REPO / 'tests')
    parser.add_argument('--timeout', type=float, default=TIMEOUT)
    parser.add_argument(
        '--jobs', type=int, default=1, help='mutants run at once, each in its own copy'
    )
    parser.add_argument(
        '--reverse',
        action='store_true',
        help='run the sample from its last mutant (a second run that meets the first halfway)',
    )
    parser.add_argument(
        '--trust-unmutated',
        action='store_true',
        help='skip the unmutated run (an earlier run of the same checkout found the guards green)',
    )
    parser.add_argument(
        '--at',
        action='append',
        metavar='PATH:LINE',
        help='run every mutant at PATH:LINE, sampled or not (repeatable; to check that a new '
        'test kills the mutants of a line)',
    )
    parser.add_argument(
        '--select',
        action='append',
        metavar='PATH:LINE',
        help='run only the sampled mutants at PATH:LINE (repeatable; to rerun, say, the ones '
        'that timed out with a longer --timeout)',
    )
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    tests_dir = args.tests.resolve()
    totals = {}
    with tempfile.TemporaryDirectory(prefix='hsv_mutants_') as tmp:
        kernels = pathlib.Path(tmp) / 'kernels'
        roots = queue.SimpleQueue()
        for job in range(max(1, args.jobs)):
            package_copy(pathlib.Path(tmp) / f'src{job}')
            roots.put(pathlib.Path(tmp) / f'src{job}')
        pool = concurrent.futures.ThreadPoolExecutor(max(1, args.jobs))

        def on_a_copy(function, *arguments):
            """function(*arguments, copy) on a copy of the packages no other job uses."""
            root = roots.get()
            try:
                return function(*arguments, root)
            finally:
                roots.put(root)

        counts = {'numerics': args.numerics, 'bag': args.bag, 'new': args.new}
        for group in args.group or tuple(TARGETS):
            offline = group in OFFLINE_GROUPS
            mutants, population = sample_mutants(group, counts[group], args.seed)
            if args.select:
                mutants = [m for m in mutants if f'{m.path}:{m.line}' in args.select]
            if args.at:
                mutants = mutants_at(group, args.at)
            sources = {m.path: (REPO / m.path).read_text().splitlines() for m in mutants}
            reasons = {m: equivalent_reason(sources[m.path], m) for m in mutants}
            equivalent = [m for m in mutants if reasons[m] is not None]
            mutants = [m for m in mutants if reasons[m] is None]
            files = sorted({f for m in mutants for f in TARGETS[group][m.path]})
            usable = [f for f in files if (tests_dir / f.split('::')[0]).is_file()]

            # The unmutated copy: every usable file in one run (a file that fails is left out).
            root = roots.get()
            failing = (
                []
                if args.trust_unmutated
                else run_tests(tests_dir, usable, 3600, kernels, offline, root, unmutated=True)
            )
            roots.put(root)
            good = [] if failing == 'timeout' else [f for f in usable if f not in failing]
            for name in sorted(set(files) - set(good)):
                why = 'absent' if name not in usable else 'fails unmutated'
                print(f'{group}: {name} left out ({why})', file=sys.stderr)
            print(
                f'{group}: {len(mutants) + len(equivalent)} mutants of {population} points, '
                f'tests: {good}'
            )
            for mutant in equivalent:
                print(
                    f'[equivalent]      {mutant.path}:{mutant.line} {mutant.description} '
                    f'(not run: {reasons[mutant]})'
                )

            running = {}
            for mutant in reversed(mutants) if args.reverse else mutants:
                guards = [f for f in TARGETS[group][mutant.path] if f in good]
                running[pool.submit(on_a_copy, timed, mutant, guards, kernels, args, offline)] = (
                    mutant
                )
            killed = timeouts = 0
            for done, future in enumerate(concurrent.futures.as_completed(running), start=1):
                mutant, (outcome, seconds) = running[future], future.result()
                survived = outcome in ('passed', 'untested')
                verdict = outcome if outcome == 'untested' else 'survived'
                verdict = verdict if survived else f'killed ({outcome})'
                killed += not survived
                timeouts += outcome == 'timeout'
                print(
                    f'[{done}/{len(mutants)}] {verdict:17} {mutant.path}:{mutant.line} '
                    f'{mutant.description} ({seconds:.0f} s)',
                    flush=True,
                )
            totals[group] = (killed, timeouts, len(mutants), len(equivalent))
        pool.shutdown()
    for group, (killed, timeouts, total, equivalent_count) in totals.items():
        print(
            f'{group}: {killed}/{total} killed ({100.0 * killed / max(total, 1):.0f} %; '
            f'{timeouts} by a time-out), {total - killed} survived, '
            f'{equivalent_count} declared equivalent (not run, not counted)'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
