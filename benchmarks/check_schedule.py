"""A schedule checked on a grid finer than its own design grid (docs/scheduling.md).

    .venv/bin/python benchmarks/check_schedule.py            # the shipped default, 4x finer
    .venv/bin/python benchmarks/check_schedule.py --certify --workers 2   # and every cell

At every trimmed point of the design grid (the tensor grid; not the mesh nodes a schedule adds
inside it) refined ``--halvings`` times (2: four times finer) the interpolated gains' poles,
stage by stage, against the loosest region of the nodes they are interpolated from (a plain
cell's corners, a triangle's vertices)
(gm_tuner.scheduling.check_schedule), and the whole closed loop's largest real part
(gm_tuner.guarded_domain.closed_loop_abscissa). With --certify, also the certificate of every
cell of the table (gm_tuner.cell_certificate: guardian maps over each cell, edges and interior),
written whole to --certificate. Prints one JSON line.
"""

import argparse
import collections
import functools
import json
import pathlib
import sys
import time

from gm_tuner.cell_certificate import certify_schedule
from gm_tuner.guarded_domain import closed_loop_abscissa
from gm_tuner.presets import preset
from gm_tuner.robust.engine import map_ordered
from gm_tuner.scheduling import (
    check_schedule,
    refined_axis,
    regions_of_document,
    without_alternatives,
)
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
    parser.add_argument('--certify', action='store_true', help='certify every cell as well')
    parser.add_argument('--workers', type=int, default=0, help='Dask workers for --certify')
    parser.add_argument('--certificate', default='certificate.json', help='--certify writes it')
    parser.add_argument('--no-check', action='store_true', help='only --certify')
    args = parser.parse_args()
    schedule = load_schedule(args.schedule)
    with open(args.regions) as stream:
        document = json.load(stream)
    _, node_regions = regions_of_document(document)  # with the mesh nodes' row, if any
    speeds, altitudes = schedule.speeds, schedule.altitudes
    for _ in range(args.halvings):
        speeds, altitudes = refined_axis(speeds), refined_axis(altitudes)
    chosen = without_alternatives(preset(args.preset))
    figures = {}
    if args.certify:
        started = time.perf_counter()
        mapper = functools.partial(map_ordered, workers=args.workers)
        certificate = certify_schedule(
            schedule,
            node_regions,
            chosen,
            mapper=mapper,
            progress=lambda line: print(line, file=sys.stderr, flush=True),
        )
        document = certificate.as_dict()
        pathlib.Path(args.certificate).write_text(json.dumps(document, indent=1))
        figures = {
            'certified_fraction': certificate.certified_fraction,
            'area_by_status': document['area_by_status'],
            'cells_certified': document['cells_certified'],
            'cells_trimmed': document['cells_trimmed'],
            'triangles': document['triangles'],  # of the triangulated cells, each certified
            'evaluations': document['evaluations'],
            'certify_seconds': time.perf_counter() - started,
        }
    if args.no_check:
        print(json.dumps(figures))
        return
    started = time.perf_counter()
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
                **figures,
            }
        )
    )


if __name__ == '__main__':
    main()
