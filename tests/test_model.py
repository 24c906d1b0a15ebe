"""Vehicle model, trim and linearization against the paper and against second methods."""

import math

import numpy as np
import published as paper_numbers
import pytest
from hsv_sim.atmosphere import us1976_density
from hsv_sim.dynamics import Model
from hsv_sim.integrate import propagate, reference_solution, rk4_step
from hsv_sim.linearize import central_difference_jacobians, complex_step_jacobians, linearize
from hsv_sim.trim import TrimError, trim
from hsv_sim.vehicle import FOOT, SLUG, ModelOptions, Uncertainty, VehicleData, model_options


@pytest.fixture(scope='module')
def paper_trim():
    return trim(4500.0, 33500.0)


def test_si_conversion_of_the_imperial_data():
    data = VehicleData()
    assert data.surface_gravity == pytest.approx(9.696, abs=5e-4)
    assert data.sea_level_density == pytest.approx(1.2266, abs=5e-5)
    assert data.density_scale_height == pytest.approx(7315.2, abs=1e-9)
    assert data.mass == pytest.approx(9375 * 14.5939029372)
    assert data.pitch_inertia / (SLUG * FOOT**2) == pytest.approx(7e6)


def test_trim_reproduces_the_paper(paper_trim):
    assert math.degrees(paper_trim.alpha) == pytest.approx(2.845, abs=0.01)
    assert math.degrees(paper_trim.delta_e) == pytest.approx(-0.564, abs=0.005)
    assert paper_trim.beta == pytest.approx(0.217, abs=0.001)
    assert np.all(np.abs(paper_trim.residual()) < 1e-9)
    assert paper_trim.model.alpha_trim == paper_trim.alpha


@pytest.mark.parametrize('variant', ['paper', 'wang-stengel'])
@pytest.mark.parametrize('condition', [(4500.0, 33500.0), (3000.0, 28000.0), (5500.0, 36000.0)])
def test_trim_residual_at_other_conditions_and_variants(variant, condition):
    point = trim(*condition, Model(options=model_options(variant)))
    assert np.all(np.abs(point.residual()) < 1e-9)
    assert point.x[4] == point.alpha and point.x[2] == 0.0


def test_full_model_options_change_the_trim_the_expected_way(paper_trim):
    # The centrifugal relief V^2/r lowers the lift needed and so the trim alpha.
    relieved = trim(4500.0, 33500.0, Model(options=ModelOptions(centrifugal=True)))
    expected_ratio = 1.0 - 4500.0**2 / (VehicleData().earth_radius + 33500.0) / 9.696
    assert relieved.alpha < paper_trim.alpha
    assert relieved.alpha / paper_trim.alpha == pytest.approx(expected_ratio, rel=0.03)


@pytest.mark.parametrize(
    ('speed', 'altitude', 'message'),
    [
        (300.0, 33500.0, 'no level trim'),
        (-5.0, 33500.0, 'positive'),
        (4500.0, math.nan, 'finite'),
        (math.inf, 33500.0, 'finite'),
    ],
)
def test_trim_rejects_impossible_flight_conditions(speed, altitude, message):
    with pytest.raises(TrimError, match=message):
        trim(speed, altitude)


def test_unknown_variant_and_bad_multipliers_are_rejected():
    with pytest.raises(ValueError, match='unknown model variant'):
        model_options('warp')
    with pytest.raises(ValueError, match='finite'):
        Uncertainty(cl=math.nan)
    with pytest.raises(ValueError, match='> 0'):
        Uncertainty(mass=0.0)


def test_standard_atmosphere_matches_the_1976_tables():
    # U.S. Standard Atmosphere 1976, density at geometric altitude (kg/m^3).
    table = {0: 1.2250, 10_000: 0.41351, 20_000: 0.088910, 30_000: 0.018410, 50_000: 1.0269e-3}
    for altitude, density in table.items():
        assert us1976_density(float(altitude)) == pytest.approx(density, rel=2e-4)


def test_complex_step_jacobian_agrees_with_central_differences(paper_trim):
    for model, point in ((paper_trim.model, paper_trim),):
        cs_x, cs_u = complex_step_jacobians(model, point.x, point.u)
        cd_x, cd_u = central_difference_jacobians(model, point.x, point.u)
        for exact, approx in ((cs_x, cd_x), (cs_u, cd_u)):
            # Relative to each row's largest entry: entries that are zero to round-off
            # (e.g. dV'/dh at trim) carry no relative information of their own.
            scale = np.max(np.abs(exact), axis=1, keepdims=True)
            assert np.all(np.abs(exact - approx) <= 1e-6 * scale)


def test_linear_model_structure_and_roots(paper_trim):
    linear = linearize(paper_trim)
    a5, b5 = linear.A5, linear.B5
    # Paper Eq. 23: h' = V0 (theta - alpha), theta' = q, dV'/dtheta = -g.
    assert a5[3, 1] == pytest.approx(-4500.0) and a5[3, 4] == pytest.approx(4500.0)
    assert a5[4].tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]
    assert a5[0, 4] == pytest.approx(-9.696, abs=5e-4)
    assert b5[2, 0] == 0.0 and b5[0, 1] == 0.0  # beta drives V, delta_e drives q
    roots = np.linalg.eigvals(a5)
    structural = roots[np.argmin(np.abs(roots))]
    assert abs(structural) < 1e-12
    others = sorted((r for r in roots if abs(r) > 1e-9), key=lambda r: (r.real, r.imag))
    published = sorted(paper_numbers.OPEN_LOOP_ROOTS, key=lambda r: (r.real, r.imag))
    for ours, theirs in zip(others, published, strict=True):
        # docs/model.md: "a few percent smaller than the paper's".
        assert abs(ours - theirs) / abs(theirs) < 0.05
    engine = sorted(set(np.round(np.linalg.eigvals(linear.A7), 9)) - set(np.round(roots, 9)))
    assert np.allclose(sorted(engine, key=lambda r: r.imag), [-3.5 - 3.5707142j, -3.5 + 3.5707142j])


def test_structural_zero_is_the_constant_dynamic_pressure_family(paper_trim):
    # Moving along V^2 rho(h) = const keeps every derivative zero to first order.
    linear = linearize(paper_trim)
    scale_height = VehicleData().density_scale_height
    direction = np.array([1.0, 0.0, 0.0, 2.0 * scale_height / 4500.0, 0.0])
    assert np.linalg.norm(linear.A5 @ direction) < 1e-9 * np.linalg.norm(linear.A5)


def test_rk4_is_fourth_order_and_agrees_with_solve_ivp(paper_trim):
    model = paper_trim.model
    x0 = paper_trim.x + np.array([5.0, 0.002, 0.001, 10.0, 0.002, 0.01, 0.0])
    u = paper_trim.u + np.array([0.001, 0.02])
    reference = reference_solution(model, x0, u, 2.0)
    errors = [
        np.max(np.abs(propagate(model, x0, u, 2.0, step) - reference)) for step in (0.1, 0.05)
    ]
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.25)
    assert np.max(np.abs(propagate(model, x0, u, 2.0, 0.01) - reference)) < 1e-6
    assert np.array_equal(rk4_step(model, x0, u, 0.01), propagate(model, x0, u, 0.01, 0.01))


def test_density_and_elevator_moment_multipliers_scale_their_terms():
    # docs/model.md: rho = rho0 exp(-h / H), rho0 = 0.00238 slug/ft^3, H = 24 000 ft; the
    # density multiplier scales rho, cm_delta_e the 0.0292 (delta_e - alpha) term of CM.
    altitude = 33500.0
    rho = 0.00238 * SLUG / FOOT**3 * math.exp(-altitude / (24000 * FOOT))
    assert Model().density(altitude) == pytest.approx(rho, rel=1e-12)
    assert Model(uncertainty=Uncertainty(density=1.3)).density(altitude) == pytest.approx(
        1.3 * rho, rel=1e-12
    )
    alpha, delta_e, q_over_speed = 0.05, -0.02, 1e-4
    nominal = Model().coefficients(alpha, delta_e, q_over_speed)[2]
    scaled = Model(uncertainty=Uncertainty(cm_delta_e=1.3)).coefficients(
        alpha, delta_e, q_over_speed
    )[2]
    assert scaled - nominal == pytest.approx(0.3 * 0.0292 * (delta_e - alpha), rel=1e-9)


def test_propagating_for_no_time_returns_the_state(paper_trim):
    x = np.asarray(paper_trim.x, dtype=float)
    assert np.array_equal(propagate(paper_trim.model, x, paper_trim.u, 0.0), x)
    with pytest.raises(ValueError, match='finite and >= 0'):
        propagate(paper_trim.model, x, paper_trim.u, -1e-9)
