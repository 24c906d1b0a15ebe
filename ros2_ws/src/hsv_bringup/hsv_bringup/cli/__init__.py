"""The ``hsv`` command line: one entry point, one module per subcommand.

Each subcommand module defines ``add_parser(subparsers)`` which registers its parser and sets
``func`` to a callable ``func(args) -> int``. Errors meant for the user are raised as
:class:`CliError` and printed as one line (``hsv: error: ...``) with exit code 2; no traceback.
SIGINT, SIGTERM and SIGHUP stop every subcommand cleanly (:mod:`hsv_bringup.ros.stopping`): one
line ``hsv: stopped by SIG...``, exit code 128 + the signal's number.
"""

import argparse
import importlib
import sys
from collections.abc import Iterable, Sequence
from typing import NoReturn

from hsv_bringup.ros import stopping

# Subcommand modules, in the order ``hsv --help`` lists them. A module that is missing is
# skipped so that the command line stays usable while packages are being developed.
SUBCOMMANDS = (
    'trim',
    'envelope',
    'schedule',
    'maneuver',
    'tune',
    'simulate',
    'robust',
    'report',
    'up',
    'step',
    'replay',
    'bag',
    'plot',
    'demo',
)


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 2 (or ``exit_code``)."""

    def __init__(self, message: str, exit_code: int = 2) -> None:
        super().__init__(message)
        self.exit_code = exit_code


class _Parser(argparse.ArgumentParser):
    """argparse's errors as one line too, naming the option and where to read about it."""

    def error(self, message: str) -> NoReturn:
        raise CliError(f'{message} (see {self.prog} --help)')


def build_parser(names: Iterable[str] = SUBCOMMANDS) -> argparse.ArgumentParser:
    """The parser with the subcommands ``names`` (importing only their modules)."""
    parser = _Parser(
        prog='hsv',
        description='Hypersonic vehicle longitudinal simulator (Liu, Liu, Sun 2014).',
    )
    subparsers = parser.add_subparsers(dest='command', metavar='COMMAND')
    subparsers.required = True
    for name in names:
        try:
            module = importlib.import_module(f'{__name__}.{name}')
        except ModuleNotFoundError as exc:
            if exc.name == f'{__name__}.{name}':
                continue
            raise
        module.add_parser(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        with stopping.installed():
            # Import only the chosen subcommand's module: the others pull in scipy, matplotlib
            # or rclpy, which would make every call (``hsv step`` above all) slow to start.
            chosen = argv[0] if argv and argv[0] in SUBCOMMANDS else None
            # A stop signal while the modules load is acted on once they have: raised inside
            # an extension module's initialization it would come out as that library's
            # ImportError and its traceback.
            with stopping.deferred():
                parser = build_parser((chosen,) if chosen else SUBCOMMANDS)
            args = parser.parse_args(argv)
            return int(args.func(args) or 0)
    except CliError as exc:
        print(f'hsv: error: {exc}', file=sys.stderr)
        return exc.exit_code
    except stopping.Stopped as exc:
        print(f'hsv: stopped by {exc.name}', file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print('hsv: interrupted', file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader went away (``hsv trim | head``): stop quietly, as Unix tools do.
        sys.stderr.close()
        return 0


if __name__ == '__main__':
    sys.exit(main())
