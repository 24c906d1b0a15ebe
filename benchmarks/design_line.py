"""The designs of a preset along a line of the envelope (docs/scheduling.md, between the nodes).

    .venv/bin/python benchmarks/design_line.py --altitude 33500 --speeds 4000 4062.5 4125 4250

At each flight condition the node design of a schedule (gm_tuner.scheduling.design_point, from
zero gains) and its gains: where they change faster than a table's cell can follow, the
bilinear blend of two neighbouring nodes leaves the regions between them. Prints one JSON line
per condition.
"""

import argparse
import json

from gm_tuner.presets import preset
from gm_tuner.scheduling import design_point, without_alternatives


def _design(chosen, altitude, speed):
    design = design_point(chosen, speed, altitude)
    return {
        'V': speed,
        'h': altitude,
        'gains': None if design.gains is None else design.gains.as_dict(),
        'adapted_stages': list(design.adapted),
        'reason': design.reason,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--altitude', type=float, default=33500.0, help='m')
    parser.add_argument('--speeds', type=float, nargs='+', required=True, help='m/s')
    parser.add_argument('--preset', default='cascade-integral')
    args = parser.parse_args()
    chosen = without_alternatives(preset(args.preset))
    for speed in args.speeds:
        print(json.dumps(_design(chosen, args.altitude, speed)), flush=True)


if __name__ == '__main__':
    main()
