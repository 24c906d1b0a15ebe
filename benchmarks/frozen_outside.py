"""Where a maneuver's frozen-time poles leave their regions, element by element of the schedule
(docs/scheduling.md, "What misses").

    .venv/bin/python benchmarks/frozen_outside.py      # envelope-corner, the shipped schedule
    .venv/bin/python benchmarks/frozen_outside.py --scenario envelope-transit \\
        --schedule DIR/schedule.yaml

Flies the maneuver offline with the schedule, shaped as ``hsv maneuver``'s scheduled-shaped run
(the recommended reference shaping; ``--shaping none``: unshaped), and takes its frozen-time
margins every 2 s as ``hsv maneuver`` does (hsv_bringup.maneuver.frozen_along: the trim at the
sample's (V, h), the schedule's gains there, the regions achieved by the nodes they are
interpolated from). Each sample outside is put in the element of the schedule it lies in (a
plain cell or a triangle, as gm_tuner.scheduling.refinement_samples names them), and each such
element is checked at its own refinement samples (gm_tuner.scheduling.failing_elements: the
whole schedule's, which is also printed). Prints one JSON line: the run's largest tracking
errors and its time at each actuator limit (as ``hsv maneuver``), the time outside, and per
element the samples' times, the smallest margin and its stage, its nodes (V m/s, h m, the
pitch gains Kp_theta and Ki_theta, the outer stage's Kd_h) and whether its own samples fail.
"""

import argparse
import json
import time

import numpy as np
from gm_tuner.presets import preset
from gm_tuner.scheduling import (
    achieved_preset,
    cell_index,
    failing_elements,
    regions_of_document,
)
from hsv_bringup import maneuver
from hsv_bringup.cli import common
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.reference_model import recommended
from hsv_controller.scenarios import scenario
from hsv_controller.simulation import simulate


def element_of(schedule, speed, altitude):
    """The element of ``schedule`` holding (V, h): ('cell', i, j) or ('triangle', t), and its
    nodes (indices into schedule.node_speeds)."""
    i, j = cell_index(schedule.speeds, speed), cell_index(schedule.altitudes, altitude)
    nodes, weights = schedule.weights(speed, altitude)
    candidates = schedule.cell_triangle_indices(i, j)
    if candidates.size == 0:
        return ('cell', i, j), sorted({int(n) for n in nodes})
    vertices = sorted(int(n) for n in nodes[:3])
    for t in candidates.tolist():
        if sorted(schedule.mesh_triangles[t].tolist()) == vertices:
            return ('triangle', t), vertices
    raise AssertionError(f'no triangle of cell ({i}, {j}) has the vertices {vertices}')


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--scenario', default='envelope-corner')
    parser.add_argument('--schedule', default='default', help="'default' or a schedule file")
    parser.add_argument('--shaping', choices=('recommended', 'none'), default='recommended')
    parser.add_argument('--duration', type=float, default=0.0, help='s (default: the whole)')
    args = parser.parse_args()
    path = common.schedule_path(args.schedule)
    schedule = common.load_schedule_file(path)
    document = common.schedule_regions(path)
    if document is None:
        parser.error(f'{path} has no regions file beside it')
    plan = scenario(args.scenario)
    if args.duration:
        plan = plan.with_duration(args.duration)
    designed = maneuver.regions_preset(document, preset('cascade'))
    started = time.process_time()
    shaping = recommended() if args.shaping == 'recommended' else None
    result = simulate(plan, gains=PAPER_GAINS, schedule=schedule, shaping=shaping)
    speed, altitude = result.state('V'), result.state('h')
    frozen, interval, _ = maneuver.frozen_along(
        result,
        lambda k: schedule.gains(speed[k], altitude[k])[0],
        lambda k: achieved_preset(designed, document, speed[k], altitude[k]),
    )
    _, node_regions = regions_of_document(document)
    failing, trimmed, failed = failing_elements(schedule, node_regions, designed)
    names = list(frozen.margins)
    margins = np.vstack([frozen.margins[name] for name in names])
    elements = {}
    for k in np.flatnonzero(~frozen.inside):
        element, nodes = element_of(schedule, frozen.speed[k], frozen.altitude[k])
        entry = elements.setdefault(
            element,
            {
                'element': list(element),
                'times_s': [],
                'worst_margin': np.inf,
                'nodes': [
                    [
                        float(schedule.node_speeds[n]),
                        float(schedule.node_altitudes[n]),
                        *(float(schedule.node_tables[g][n]) for g in ('kp_theta', 'ki_theta')),
                        float(schedule.node_tables['kd_h'][n]),
                    ]
                    for n in nodes
                ],
                'fails_at_own_samples': element in failing,
            },
        )
        entry['times_s'].append(float(frozen.t[k]))
        stage = int(np.nanargmin(margins[:, k]))
        if margins[stage, k] < entry['worst_margin']:
            entry['worst_margin'], entry['stage'] = float(margins[stage, k]), names[stage]
    summary = frozen.summary(interval)
    print(
        json.dumps(
            {
                'scenario': plan.name,
                'completed': result.completed,
                'max_abs_error': {
                    loop: metrics['max_abs_error']
                    for loop, metrics in maneuver.tracking(result).items()
                },
                'time_at_limits_s': maneuver.time_at_limits(
                    result.limited, result.controller.period
                ),
                'time_outside_s': summary['time_outside_s'],
                'first_outside_s': summary['first_outside_s'],
                'worst_margin': summary['worst_margin'],
                'elements_outside': list(elements.values()),
                'schedule_failing_elements': len(failing),
                'schedule_samples': [failed, trimmed],
                'cpu_s': time.process_time() - started,
            }
        )
    )


if __name__ == '__main__':
    main()
