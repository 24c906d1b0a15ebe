"""``hsv demo``: the main job. The paper's altitude and velocity steps through the real nodes.

Starts hsv_plant, hsv_controller, gm_tuner and hsv_recorder in lockstep, tunes the gains with
the /gm_tuner/tune service, flies the 'altitude-velocity' scenario (h +50 m, V +30 m/s, 100 s),
records a bag, prints the step metrics and draws the paper-style figures from the bag.
"""

import argparse
import pathlib
import shutil

from hsv_controller.scenarios import SCENARIOS

from hsv_bringup.cli import CliError, common, paths
from hsv_bringup.cli.up import exit_code, run_and_report
from hsv_bringup.ros import stopping


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        'demo', help="the main job: the paper's scenario through the nodes, a bag and plots"
    )
    parser.add_argument(
        '--out',
        default='results',
        type=paths.output_directory,
        help='output directory (default results)',
    )
    parser.add_argument('--scenario', default='altitude-velocity', choices=sorted(SCENARIOS))
    common.add_domain_argument(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from hsv_bringup.ros import session  # rclpy: not for `hsv --help` (see cli.up)

    out = pathlib.Path(args.out)
    bag = out / 'bag'
    # The previous demo's bag is replaced; a directory of the user's there never is.
    if not paths.replaceable_bag(bag):
        raise CliError(
            f'{bag} exists and is not a bag of hsv (it holds other files): '
            'move it away or choose another --out'
        )
    for name in ('figures', 'logs', 'trajectory.csv'):
        wanted_dir = name != 'trajectory.csv'
        if (out / name).exists() and (out / name).is_dir() != wanted_dir:
            kind = 'a directory' if wanted_dir else 'a file'
            raise CliError(f'{out / name} exists and is not {kind}: choose another --out')
    # Another run in the domain: refused before the old bag is replaced.
    claim = common.claim_domain(args, 'hsv demo')
    try:
        if bag.exists():
            shutil.rmtree(bag)
        out.mkdir(parents=True, exist_ok=True)
    except BaseException:
        claim.release()
        raise
    config = session.RunConfig(
        scenario=args.scenario, tune=True, record=str(bag), log_dir=str(out / 'logs')
    )
    args.csv = str(out / 'trajectory.csv')
    outcome = run_and_report(config, args, claim)
    if not outcome.completed and stopping.received():
        return exit_code(outcome)
    if not outcome.completed:
        raise CliError(f'the run did not complete: {outcome.reason}')
    from hsv_bringup.cli import plot

    plot.run_plot(
        argparse.Namespace(
            bag=bag, out=out / 'figures', title='altitude +50 m, speed +30 m/s', namespace=None
        )
    )
    print(f'bag: {bag}\nfigures: {out / "figures"}\ntrajectory: {args.csv}')
    return 0
