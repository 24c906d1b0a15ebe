"""A schedule checked on a grid finer than its own design grid (docs/scheduling.md).

    .venv/bin/python benchmarks/check_schedule.py            # the shipped default, 4x finer

At every trimmed point of the design grid refined ``--halvings`` times (2: four times finer)
the interpolated gains' poles, stage by stage, against the loosest region of the cell's corners
(gm_tuner.scheduling.check_schedule), and the whole closed loop's largest real part
(gm_tuner.guarded_domain.closed_loop_abscissa). Prints one JSON line.
"""

import argparse
import collections
import json
import time

from gm_tuner.guarded_domain import closed_loop_abscissa
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.scheduling import check_schedule, refined_axis, without_alternatives
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--schedule', default=str(config_files.schedule_file('default')))
    parser.add_argument(
        '--regions', default=str(config_files.config_file('schedule_default_regions.json'))
    )
    parser.add_argument('--halvings', type=int, default=2)
    parser.add_argument('--preset', default='cascade-integral')
    args = parser.parse_args()
    schedule = load_schedule(args.schedule)
    with open(args.regions) as stream:
        document = json.load(stream)
    node_regions = [
        [tuple(None if r is None else Region.from_mapping(r) for r in node) for node in row]
        for row in document['regions']
    ]
    speeds, altitudes = schedule.speeds, schedule.altitudes
    for _ in range(args.halvings):
        speeds, altitudes = refined_axis(speeds), refined_axis(altitudes)
    started = time.perf_counter()
    chosen = without_alternatives(preset(args.preset))
    check = check_schedule(schedule, speeds, altitudes, chosen, node_regions=node_regions)
    abscissae = [
        closed_loop_abscissa(v, h, schedule.gains(v, h)[0])
        for i, v in enumerate(speeds)
        for j, h in enumerate(altitudes)
        if check.trimmed[i, j]
    ]
    stages = collections.Counter(tuple(s) for s in check.failing_stages.values())
    print(
        json.dumps(
            {
                'grid': [len(speeds), len(altitudes)],
                'trimmed': int(check.trimmed.sum()),
                'inside': int(check.inside.sum()),
                'coverage': check.coverage,
                'unstable': sum(1 for a in abscissae if a >= 0.0),
                'largest_real_part': max(abscissae),
                'failing_stages': [[list(k), n] for k, n in stages.most_common(5)],
                'seconds': time.perf_counter() - started,
            }
        )
    )


if __name__ == '__main__':
    main()
