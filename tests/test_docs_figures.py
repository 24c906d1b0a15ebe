"""Every figure quoted in README.md and docs/ says where it comes from.

Two kinds of figures are recognised mechanically, section by section (a section runs from one
Markdown heading to the next):

- a **bold figure** (bold text holding a digit, other than an equation, figure or table
  label) is a result: its section names the command that produced it, backticked (``hsv ...``,
  ``make ...``, ``python ...``, ``benchmarks/NAME.py``, ``tests/test_NAME.py``, ``pytest``);
- a **table with figures** (a digit in its body) is a result or a reference table (symbols,
  parameters and their defaults, the paper's data): its section names such a command or the
  source file or module that defines the values, backticked.

A named command must exist (an ``hsv`` subcommand, a script or test file of the repository),
and so must a named source, so that a renamed script or module fails here. Figures in running
prose are not recognised; the convention that results are set in bold or in tables is what
makes them checkable.
"""

import pathlib
import re
import subprocess

import pytest
from hsv_bringup.cli import SUBCOMMANDS
from test_architecture import architecture

ROOT = pathlib.Path(__file__).resolve().parents[1]
PAGES = [ROOT / 'README.md', *sorted((ROOT / 'docs').glob('*.md'))]
HEADING = re.compile(r'^#{1,6} ')
BOLD_FIGURE = re.compile(r'\*\*(?!(?:Eqs?|Figs?|Table)\.? )([^*]*\d[^*]*)\*\*')
BACKTICKED = re.compile(r'`([^`]+)`')
COMMAND = re.compile(r'^(?:\.venv/bin/)?(?:hsv(?:$|\s(?P<sub>[\w-]+))|make\s\w|python\s|pytest\b)')
SCRIPT = re.compile(r'(?:^|[\s/])((?:benchmarks|tests|docs)/[\w-]+\.py)\b')
SOURCE_FILE = re.compile(r'^[\w./-]+\.(?:py|yaml|json|xml)$')
MODULE = re.compile(r'^(?:hsv_sim|hsv_controller|gm_tuner|hsv_bag|hsv_bringup)(?:\.\w+)+(?=\(|$)')
# A backticked path under one of these folders names a file of the repository (other paths are
# files the programs write, such as results/envelope.json).
REPOSITORY_FOLDERS = (
    'hsv_sim/',
    'hsv_controller/',
    'gm_tuner/',
    'hsv_bag/',
    'ros2_ws/',
    'docs/',
    'docker/',
    'benchmarks/',
    'tests/',
)
PACKAGE_FOLDERS = architecture.PACKAGES


def sections(text):
    """[(first line number, lines)] of the sections of a Markdown page."""
    lines = text.split('\n')
    starts = [0] + [i for i, line in enumerate(lines) if HEADING.match(line)] + [len(lines)]
    return [(a + 1, lines[a:b]) for a, b in zip(starts, starts[1:], strict=False) if b > a]


def tables(lines):
    """[(index of the header line, body lines)] of the Markdown tables of some lines."""
    found, index = [], 0
    while index < len(lines):
        if lines[index].startswith('|'):
            end = index
            while end < len(lines) and lines[end].startswith('|'):
                end += 1
            found.append((index, lines[index + 2 : end]))
            index = end
        else:
            index += 1
    return found


def module_exists(dotted):
    """True if a dotted name of the project is a module, or a name defined in one."""
    parts = dotted.split('.')
    if parts[0] not in PACKAGE_FOLDERS:
        return False
    path = PACKAGE_FOLDERS[parts[0]] / parts[0]
    for index, part in enumerate(parts[1:], 1):
        if (path / part).is_dir():
            path = path / part
            continue
        module = path / f'{part}.py'
        if module.is_file():
            names = parts[index + 1 :]
            return not names or re.search(rf'\b{names[0]}\b', module.read_text()) is not None
        init = path / '__init__.py'
        return init.is_file() and re.search(rf'\b{part}\b', init.read_text()) is not None
    return True


TRACKED = subprocess.run(
    ['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True, check=True
).stdout.split()


def file_exists(name):
    """True if ``name`` is a tracked file, by its path or by the end of its path."""
    if (ROOT / name).is_file():
        return True
    return any(path == name or path.endswith('/' + name) for path in TRACKED)


def commands_and_sources(lines):
    """The backticked commands of some lines that exist, the sources that exist, and the named
    ones that do not."""
    commands, sources, missing = [], [], []
    for item in BACKTICKED.findall('\n'.join(lines)):
        item = ' '.join(item.split())
        scripts = SCRIPT.findall(item)
        for script in scripts:
            (commands if (ROOT / script).is_file() else missing).append(script)
        command = COMMAND.match(item)
        if scripts:
            continue
        if command:
            sub = (command.group('sub') or '').strip()
            if sub and not sub.startswith('-'):
                (commands if sub in SUBCOMMANDS else missing).append(item)
            else:
                commands.append(item)
        elif SOURCE_FILE.match(item):
            if file_exists(item):
                sources.append(item)
            elif item.startswith(REPOSITORY_FOLDERS):
                missing.append(item)
        elif MODULE.match(item):
            (sources if module_exists(MODULE.match(item).group(0)) else missing).append(item)
    return commands, sources, missing


def unsourced(text):
    """[(line, what)] of the figures of a page whose section names no command (no source)."""
    found = []
    for first, lines in sections(text):
        commands, sources, _ = commands_and_sources(lines)
        for offset, line in enumerate(lines):
            if BOLD_FIGURE.search(line) and not commands:
                found.append((first + offset, f'bold figure without a command: {line.strip()}'))
        for index, body in tables(lines):
            if any(re.search(r'\d', row) for row in body) and not (commands or sources):
                found.append((first + index, f'table without a command or source: {lines[index]}'))
    return found


@pytest.mark.parametrize('page', PAGES, ids=[page.name for page in PAGES])
def test_every_figure_names_its_command_or_source(page):
    assert unsourced(page.read_text()) == []


@pytest.mark.parametrize('page', PAGES, ids=[page.name for page in PAGES])
def test_every_named_command_and_source_exists(page):
    missing = [
        (first, name)
        for first, lines in sections(page.read_text())
        for name in commands_and_sources(lines)[2]
    ]
    assert missing == []


def test_the_checker_sees_a_figure_without_its_command():
    page = '\n'.join(
        [
            '# A page',
            'The map is guarded at **19 of 339** points.',
            '',
            '## Times (`python benchmarks/no_such_script.py`)',
            '| step | us |',
            '|---|---|',
            '| one | 12 |',
            '## Defaults (`hsv_sim/hsv_sim/no_such_module.py`)',
            '| parameter | default |',
            '|---|---|',
            '| x | 1.0 |',
            '## Named (`hsv trim --json`, `hsv_sim.dynamics.derivatives`)',
            'It prints **4.04**.',
            '| a | b |',
            '|---|---|',
            '| 1 | 2 |',
            '## Not a figure',
            '**Eq. 12 bounds.** and **Fig. 6** are labels.',
        ]
    )
    found = [line for line, _ in unsourced(page)]
    assert found == [2, 5, 9]
    missing = [name for _, lines in sections(page) for name in commands_and_sources(lines)[2]]
    assert missing == ['benchmarks/no_such_script.py', 'hsv_sim/hsv_sim/no_such_module.py']
