"""The type checker of ``make lint`` catches the bug that once made ``hsv up --gains`` die:
a call to a function that does not exist, inside a function without annotations."""

import subprocess
import sys

from conftest import REPO


def test_mypy_with_the_project_config_rejects_a_call_to_a_missing_function(tmp_path):
    module = tmp_path / 'uses_common.py'
    module.write_text(
        'from hsv_bringup.cli import common\n\n\n'
        'def run(args):\n'
        '    common.load_gains_file(args.gains)\n'
        '    return common.gains_from_file(args.gains)\n'
    )
    result = subprocess.run(
        [sys.executable, '-m', 'mypy', '--config-file', str(REPO / 'mypy.ini'), str(module)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
        check=False,
    )
    assert result.returncode == 1, result.stdout + result.stderr
    errors = [line for line in result.stdout.splitlines() if ': error:' in line]
    assert len(errors) == 1, result.stdout
    assert 'has no attribute "load_gains_file"' in errors[0] and ':5:' in errors[0]


def lint_rules():
    """The rule prefixes ruff enables (ruff.toml's [lint] select)."""
    import tomllib

    return tuple(tomllib.loads((REPO / 'ruff.toml').read_text())['lint']['select'])


def unknown_noqa_codes(text, enabled):
    """(line, code) of every ``noqa`` code in ``text`` that names a rule ruff does not run."""
    import re

    return [
        (number, code)
        for number, line in enumerate(text.splitlines(), start=1)
        if (match := re.search(r'#\s*noqa:\s*([A-Z0-9, ]+)', line))
        for code in re.findall(r'[A-Z]+[0-9]+', match.group(1))
        if not any(code.startswith(prefix) and code[len(prefix)].isdigit() for prefix in enabled)
    ]


def test_every_noqa_names_a_rule_that_ruff_runs():
    # A noqa for a rule that is not enabled silences nothing and misleads the reader.
    enabled = lint_rules()
    listed = subprocess.run(
        ['git', 'ls-files', '*.py'], cwd=REPO, capture_output=True, text=True, check=True
    ).stdout.split()
    found = {
        name: codes
        for name in listed
        if (codes := unknown_noqa_codes((REPO / name).read_text(), enabled))
    }
    assert found == {}
    # The check sees one: BLE is not enabled, B (bugbear) is.
    noqa = '# no' + 'qa:'  # split, so that this file holds no such comment itself
    sample = f'x  {noqa} BLE001 - why\ny  {noqa} B018'
    assert unknown_noqa_codes(sample, enabled) == [(1, 'BLE001')]


PACKAGE_DIRECTORIES = (
    'hsv_sim/hsv_sim',
    'hsv_controller/hsv_controller',
    'gm_tuner/gm_tuner',
    'hsv_bag/hsv_bag',
    'ros2_ws/src/hsv_bringup/hsv_bringup',
)


def ruff_on(source, path):
    """ruff's findings (code, line) on ``source`` as if it were the file ``path`` of the repo."""
    import json

    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'ruff',
            'check',
            '--output-format',
            'json',
            '--stdin-filename',
            path,
            '-',
        ],
        input=source,
        capture_output=True,
        text=True,
        cwd=REPO,
        timeout=120,
        check=False,
    )
    return [(f['code'], f['location']['row']) for f in json.loads(result.stdout)]


def test_ruff_requires_the_return_type_of_every_public_function_of_the_packages():
    source = (
        'def public(x: int):\n    return x\n\n\n'
        'class Public:\n    def __init__(self, x: int):\n        self.x = x\n\n'
        '    def method(self):\n        return self.x\n\n\n'
        'def _private(x):\n    return x\n'
    )
    for directory in PACKAGE_DIRECTORIES:
        found = ruff_on(source, f'{directory}/probe.py')
        assert sorted(found) == [('ANN201', 1), ('ANN201', 9), ('ANN204', 6)], directory
    # Tests are not library code: the same file there passes.
    assert ruff_on(source, 'tests/probe.py') == []
