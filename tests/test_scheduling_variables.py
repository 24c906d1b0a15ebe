"""Scheduling variables (gm_tuner.scheduling_variables): (V, h) <-> (V, qbar), (Mach, qbar)
against values computed by hand, and a table laid out in them looked up where it was made."""

import math

import numpy as np
import pytest
from gm_tuner.presets import preset
from gm_tuner.scheduling import (
    Designer,
    build_schedule,
    check_schedule,
    design_point,
    without_alternatives,
)
from gm_tuner.scheduling_variables import VariableDesigner, variables
from hsv_sim.atmosphere import us1976_speed_of_sound

# Wang-Stengel exponential atmosphere, by hand: 0.00238 slug/ft^3, scale height 24000 ft.
SLUG_PER_FT3 = 14.593902937 / 0.3048**3


def _qbar_by_hand(speed, altitude):
    rho = 0.00238 * SLUG_PER_FT3 * math.exp(-altitude / (24_000.0 * 0.3048))
    return 0.5 * rho * speed**2


def test_speed_of_sound_is_the_standard_atmosphere_table():
    # U.S. Standard Atmosphere 1976 tables (geometric altitude): 301.71 m/s at 30 km,
    # 295.07 m/s in the isothermal layer (20 km), 340.29 m/s at sea level.
    assert us1976_speed_of_sound(30_000.0) == pytest.approx(301.71, abs=0.01)
    assert us1976_speed_of_sound(20_000.0) == pytest.approx(295.07, abs=0.01)
    assert us1976_speed_of_sound(0.0) == pytest.approx(340.29, abs=0.01)


@pytest.mark.parametrize('name', ['V-h', 'V-qbar', 'Mach-qbar'])
def test_variables_map_the_flight_condition_and_back(name):
    pair = variables(name)
    for speed, altitude in ((2500.0, 26_000.0), (4500.0, 33_500.0), (7000.0, 44_000.0)):
        x, y = pair.forward(speed, altitude)
        if name != 'V-h':
            assert y == pytest.approx(_qbar_by_hand(speed, altitude), rel=1e-9)
        if name == 'Mach-qbar':
            assert x == pytest.approx(speed / us1976_speed_of_sound(altitude), rel=1e-15)
        back = pair.inverse(x, y)
        assert back == pytest.approx((speed, altitude), rel=1e-9)


def test_unknown_variables_and_an_unreachable_pressure_are_refused():
    with pytest.raises(ValueError, match="unknown scheduling variables 'V-rho'"):
        variables('V-rho')
    with pytest.raises(ValueError, match='no altitude in 0-86 km'):
        variables('V-qbar').inverse(4500.0, 1e9)


def test_a_table_in_v_qbar_is_designed_and_looked_up_at_its_flight_conditions():
    chosen = without_alternatives(preset('cascade'))
    pair = variables('V-qbar')
    nominal = pair.forward(4500.0, 33_500.0)
    designer = Designer(chosen)
    schedule, filled, node_regions = build_schedule(
        [nominal[0]], [nominal[1]], VariableDesigner(designer, pair)
    )
    assert not filled and list(designer.designs) == [pytest.approx((4500.0, 33_500.0))]
    design = design_point(chosen, *pair.inverse(*nominal))
    assert schedule.node_gains(0, 0) == design.gains
    # Checked at the flight condition the node was made at, the node's own design is inside
    # its regions (the lookup goes through the variables), and a condition off the node uses
    # the same (held) gains: the check there is the poles of those gains.
    check = check_schedule(
        schedule,
        np.array([4500.0]),
        np.array([33_500.0]),
        chosen,
        node_regions=node_regions,
        variables=pair.forward,
    )
    assert check.inside.all() and check.trimmed.all()
