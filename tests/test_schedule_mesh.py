"""Schedules with triangulated cells (hsv_controller.schedule): gains linear on each triangle,
read against matplotlib's triangulation interpolator (a second reader of the same nodes), and
the mesh's errors."""

import matplotlib.tri
import numpy as np
import pytest
from hsv_controller.gains import PAPER_GAINS
from hsv_controller.schedule import Schedule, ScheduleError

from hsv_controller import loops

SPEEDS, ALTITUDES = [4000.0, 4500.0, 5000.0], [30000.0, 31000.0]
# Grid nodes 0..5 (i_V * 2 + i_h); mesh node 6 at the first cell's centre, node 7 on the edge
# V = 4500 m/s shared by both cells, so that the second cell is triangulated too.
MESH = {'mesh_speeds': [4250.0, 4500.0], 'mesh_altitudes': [30500.0, 30400.0]}
TRIANGLES = [0, 2, 6, 2, 7, 6, 7, 3, 6, 3, 1, 6, 1, 0, 6, 2, 4, 7, 4, 5, 7, 5, 3, 7]


def _tables(count, seed=1):
    rng = np.random.default_rng(seed)
    return {
        name: list(np.abs(rng.normal(1.0, 0.2, count)) * abs(PAPER_GAINS.as_dict()[name]))
        for name in loops.LAW.gain_names
    }


def _schedule(triangles=TRIANGLES, **mesh):
    return Schedule(SPEEDS, ALTITUDES, _tables(8), mesh_triangles=triangles, **(mesh or MESH))


def test_gains_are_linear_on_each_triangle_as_a_second_reader_interpolates_them():
    schedule = _schedule()
    triangulation = matplotlib.tri.Triangulation(
        schedule.node_speeds, schedule.node_altitudes, np.reshape(TRIANGLES, (-1, 3))
    )
    rng = np.random.default_rng(7)
    points = np.column_stack([rng.uniform(4000, 5000, 200), rng.uniform(30000, 31000, 200)])
    points = np.vstack([points, [[4250, 30500], [4500, 30400], [4500, 30950], [5000, 31000]]])
    for name in loops.LAW.gain_names:
        reader = matplotlib.tri.LinearTriInterpolator(triangulation, schedule.node_tables[name])
        ours = [schedule.gains(v, h)[0].as_dict()[name] for v, h in points]
        np.testing.assert_allclose(ours, reader(points[:, 0], points[:, 1]), rtol=1e-12)


def test_a_mesh_node_carries_its_own_gains_and_the_file_keeps_the_mesh():
    schedule = _schedule()
    gains, clamped = schedule.gains(4250.0, 30500.0)
    assert gains.as_dict() == pytest.approx(schedule.node_gains(6).as_dict(), rel=1e-14)
    assert clamped == ()
    again = Schedule.from_parameters(schedule.as_parameters())
    for name in loops.LAW.gain_names:
        np.testing.assert_array_equal(again.node_tables[name], schedule.node_tables[name])
    np.testing.assert_array_equal(again.mesh_triangles, schedule.mesh_triangles)


def test_a_plain_schedule_writes_no_mesh_and_reads_as_before():
    plain = Schedule(SPEEDS, ALTITUDES, _tables(6))
    assert 'mesh_triangles' not in plain.as_parameters()
    assert plain.cell_triangle_indices(0, 0).size == 0
    gains = plain.gains(4125.0, 30250.0)[0].as_dict()
    t = plain.tables['kp_h']
    u, w = 0.25, 0.25
    expected = (1 - u) * ((1 - w) * t[0, 0] + w * t[0, 1]) + u * ((1 - w) * t[1, 0] + w * t[1, 1])
    assert gains['kp_h'] == pytest.approx(expected, rel=1e-14)


@pytest.mark.parametrize(
    ('triangles', 'mesh', 'message'),
    [
        (TRIANGLES[:-3], None, r'5000\] m/s x \[30000, 31000\] m cover 0.7 of it, not 1'),
        (TRIANGLES[:-3] + [5, 3, 9], None, 'outside 0..7'),
        (TRIANGLES[:-3] + [5, 3, 3], None, 'repeats a node'),
        (TRIANGLES[:15], None, 'lies on the plain cell'),
        ([0, 2, 3, 0, 3, 1, *TRIANGLES[15:]], None, 'without being its vertex'),
        (TRIANGLES, {'mesh_speeds': [4250.0], 'mesh_altitudes': [30500.0, 1.0]}, 'one of each'),
    ],
)
def test_a_mesh_that_does_not_tile_its_cells_is_refused_with_the_reason(triangles, mesh, message):
    with pytest.raises(ScheduleError, match=message):
        _schedule(triangles, **(mesh or MESH))


def test_a_mesh_given_in_part_is_refused():
    parameters = _schedule().as_parameters()
    del parameters['mesh_triangles']
    with pytest.raises(ScheduleError, match=r"needs \['mesh_triangles'\]"):
        Schedule.from_parameters(parameters)
