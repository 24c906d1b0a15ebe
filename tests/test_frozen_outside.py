"""benchmarks/frozen_outside.py puts a point of a maneuver in the element of the schedule that
holds it: every refinement sample of the shipped schedule (gm_tuner.scheduling.
refinement_samples: interior points of their plain cell or triangle, each named with it) is
put back in its own element, a triangle with its own three vertices."""

import importlib.util
import pathlib

from gm_tuner.scheduling import refinement_samples
from hsv_bringup.ros import config_files
from hsv_controller.schedule import load_schedule

TOOL = pathlib.Path(__file__).resolve().parents[1] / 'benchmarks' / 'frozen_outside.py'


def _tool():
    spec = importlib.util.spec_from_file_location('frozen_outside', TOOL)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_refinement_sample_is_put_in_its_own_element():
    schedule = load_schedule(config_files.schedule_file('default'))
    elements, points = refinement_samples(schedule)
    element_of = _tool().element_of
    kinds = set()
    for element, (speed, altitude) in zip(elements, points, strict=True):
        found, nodes = element_of(schedule, speed, altitude)
        assert found == element, (speed, altitude)
        if element[0] == 'triangle':
            assert nodes == sorted(schedule.mesh_triangles[element[1]].tolist())
        kinds.add(element[0])
    assert kinds == {'cell', 'triangle'}
