"""The trimmed nodes of a schedule without a design, designed again (docs/scheduling.md).

    .venv/bin/python benchmarks/stalled_nodes.py --copy /tmp/stalled --around

For every trimmed node the schedule (default: the shipped one) has no design for, the design
from the open loop alone (gm_tuner.scheduling.design_point, second_start=False) and with the
second start from the nominal design, side by side in one run: designed or not, the start,
the regions, the whole closed loop's largest real part (gm_tuner.guarded_domain.
closed_loop_abscissa; without a design, of the gains the node took from its neighbour) and
the seconds per synthesis. With --around, also the conditions half a grid step from each such
node (towards its eight neighbours): how many each rule designs. With --copy DIR, writes
DIR/schedule.yaml and DIR/schedule_regions.json: the schedule with those nodes redesigned and
the nodes without trim filled again from the nearest designed node (the rest unchanged), for
benchmarks/check_schedule.py --schedule DIR/schedule.yaml --regions DIR/schedule_regions.json.
Prints one JSON line per node, then a summary line.
"""

import argparse
import json
import pathlib

import numpy as np
from gm_tuner.guarded_domain import closed_loop_abscissa
from gm_tuner.presets import preset
from gm_tuner.scheduling import design_point, fill_missing, without_alternatives
from hsv_bringup.ros import config_files
from hsv_controller.schedule import Schedule, load_schedule, save_schedule
from hsv_sim.trim import TrimError, trim


def _summary(design, fallback_gains):
    gains = design.gains if design.gains is not None else fallback_gains
    return {
        'designed': design.gains is not None,
        'start': design.start if design.gains is not None else None,
        'regions': [None if r is None else r.describe() for r in design.regions],
        'largest_real_part': closed_loop_abscissa(design.speed, design.altitude, gains),
        'seconds': design.seconds,
        'reason': design.reason,
    }


def _around(schedule, i, j):
    """Conditions half a grid step from node (i, j) towards its neighbours."""
    speeds, altitudes = schedule.speeds, schedule.altitudes
    points = []
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            a, b = i + di, j + dj
            if (di, dj) != (0, 0) and 0 <= a < speeds.size and 0 <= b < altitudes.size:
                points.append((0.5 * (speeds[i] + speeds[a]), 0.5 * (altitudes[j] + altitudes[b])))
    return points


def _trimmed(speed, altitude):
    try:
        trim(speed, altitude)
    except TrimError:
        return False
    return True


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--schedule', default=str(config_files.schedule_file('default')))
    parser.add_argument(
        '--regions', default=str(config_files.config_file('schedule_default_regions.json'))
    )
    parser.add_argument('--preset', default='cascade-integral')
    parser.add_argument('--copy', help='directory for the schedule with the nodes redesigned')
    parser.add_argument('--around', action='store_true', help='also the half steps around')
    args = parser.parse_args()
    schedule = load_schedule(args.schedule)
    if schedule.mesh_speeds.size:
        parser.error('the schedule has mesh nodes: this reads a plain grid')
    document = json.loads(pathlib.Path(args.regions).read_text())
    chosen = without_alternatives(preset(args.preset))
    designed = np.array(document['designed'], dtype=bool)
    redesigned = {}
    around = {'open loop': 0, 'with the second start': 0, 'trimmed': 0}
    for i, j in np.argwhere(~designed):
        speed, altitude = float(schedule.speeds[i]), float(schedule.altitudes[j])
        if not _trimmed(speed, altitude):
            continue
        shipped = schedule.node_gains(i, j)
        before = design_point(chosen, speed, altitude, second_start=False)
        after = design_point(chosen, speed, altitude)
        line = {
            'V': speed,
            'h': altitude,
            'open_loop_only': _summary(before, shipped),
            'with_second_start': _summary(after, shipped),
        }
        if after.gains is not None:
            redesigned[(int(i), int(j))] = after
        print(json.dumps(line), flush=True)
        if args.around:
            for v, h in _around(schedule, i, j):
                if _trimmed(v, h):
                    around['trimmed'] += 1
                    first = design_point(chosen, v, h, second_start=False)
                    around['open loop'] += first.gains is not None
                    second = first if first.gains is not None else design_point(chosen, v, h)
                    around['with the second start'] += second.gains is not None
    print(json.dumps({'redesigned': len(redesigned), 'around': around if args.around else None}))
    if args.copy:
        _write_copy(pathlib.Path(args.copy), schedule, document, designed, redesigned)


def _write_copy(directory, schedule, document, designed, redesigned):
    tables = {name: table.copy() for name, table in schedule.tables.items()}
    regions = [[list(node) for node in row] for row in document['regions']]
    now = designed.copy()
    for index in redesigned:
        now[index] = True
    for (i, j), source in fill_missing(now).items():
        if source in redesigned:  # the node itself, or a node without trim filled from it
            design = redesigned[source]
            for name in tables:
                tables[name][i, j] = design.gains[name]
            regions[i][j] = [None if r is None else r.as_dict() for r in design.regions]
    directory.mkdir(parents=True, exist_ok=True)
    copy = Schedule(schedule.speeds, schedule.altitudes, tables, schedule.law)
    save_schedule(directory / 'schedule.yaml', copy)
    document = {**document, 'designed': now.tolist(), 'regions': regions}
    (directory / 'schedule_regions.json').write_text(json.dumps(document))


if __name__ == '__main__':
    main()
