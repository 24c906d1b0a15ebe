"""The schedule's count of syntheses and failed syntheses, on conditions whose outcome is
known before designing: one the vehicle cannot trim at (60 km at 2500 m/s: no lift), one
repeated, one the cascade designs (the paper's flight condition)."""

import math

from gm_tuner.presets import preset
from gm_tuner.scheduling import Designer
from hsv_sim.trim_map import classify

CASCADE = preset('cascade')
NO_TRIM = (2500.0, 60000.0)
DESIGN_POINT = (4500.0, 33500.0)


def test_each_condition_is_one_synthesis_and_each_without_gains_one_failure():
    assert classify(*NO_TRIM, (-math.inf, math.inf))[0] is None  # the truth, from the trim
    lines = []
    designer = Designer(CASCADE, progress=lines.append)
    failed = designer(*NO_TRIM)
    assert failed.gains is None and designer(*NO_TRIM) is failed  # designed once
    assert (designer.syntheses, designer.failures) == (1, 1)
    designed = designer(*DESIGN_POINT)
    assert designed.gains is not None
    assert (designer.syntheses, designer.failures) == (2, 1)
    assert len(lines) == 2 and 'failed: ' in lines[0] and lines[1].endswith('designed')
