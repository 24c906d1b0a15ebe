"""``hsv report``: the reproduction report (Markdown and PNG figures) into a directory."""

import argparse
import sys

from hsv_bringup.cli import CliError, paths


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'report',
        help='write the reproduction report (paper vs ours, Figs. 6-9)',
        description="Side by side, the paper's published numbers and ours (trim, open-loop "
        'roots, gains, closed-loop roots, step metrics), the figures equivalent to the '
        "paper's Figs. 6-9, the PD law beside the integral law under +/-50 %% CL/CD, and "
        'where and why we differ. Progress goes to stderr.',
    )
    parser.add_argument(
        '--out', required=True, metavar='DIR', type=paths.output_directory, help='output directory'
    )
    parser.set_defaults(func=run)


def progress(message: str) -> None:
    print(f'hsv report: {message}', file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    from hsv_bringup import gain_presets, report  # matplotlib and the tuner only when used

    try:
        path = report.write_report(args.out, progress=progress)
    except gain_presets.GainsError as exc:
        raise CliError(str(exc)) from None
    except OSError as exc:
        raise CliError(f'cannot write the report to {args.out}: {exc.strerror}') from None
    print(path)
    return 0
