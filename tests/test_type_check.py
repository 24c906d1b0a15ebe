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
