"""Every validated input just inside and just outside its limit, and a refused value changes
nothing.

The limits are the documented ones (docs/control_law.md, docs/model.md, docs/tuning.md,
docs/ros_interface.md), written here as numbers. "Just outside" is the next float beyond the
limit, so a limit moved by any amount, or turned from inclusive to exclusive, fails a test.
Node parameters are set on real nodes (rclpy, in this process) through Node.set_parameters,
the path every parameter service call takes; the check that a refused value left the old one
in force reads both the parameter and the configuration the node flies.
"""

import math

import pytest
import rclpy
from gm_tuner.region import Region, parse_region
from hsv_controller.controller import ActuatorLimits
from hsv_controller.gains import Gains, check_gain, load_gains
from hsv_controller.loops import LAW
from hsv_controller.setpoints import check_setpoint
from hsv_sim.envelope import Envelope
from hsv_sim.vehicle import Uncertainty
from rclpy.parameter import Parameter

DEG = math.pi / 180.0
GAIN_LIMIT = 1000.0
TINY = 5e-324  # the smallest positive float


def above(value):
    return math.nextafter(value, math.inf)


def below(value):
    return math.nextafter(value, -math.inf)


# -- pure numerics -------------------------------------------------------------------------


@pytest.mark.parametrize('name', list(LAW.gain_names))
def test_gain_bound_is_plus_minus_1000_inclusive(name):
    for edge in (GAIN_LIMIT, -GAIN_LIMIT):
        check_gain(name, edge)
        assert Gains(**{name: edge})[name] == edge
    for outside in (above(GAIN_LIMIT), below(-GAIN_LIMIT)):
        with pytest.raises(ValueError, match=f'gain {name} .* out of bounds'):
            check_gain(name, outside)
        with pytest.raises(ValueError):
            Gains(**{name: outside})


@pytest.mark.parametrize(
    ('loop', 'trim', 'limit'),
    [('theta', 0.0, 10.0 * DEG), ('h', 33500.0, 2000.0), ('V', 4500.0, 300.0)],
)
def test_setpoint_offset_limit_is_inclusive(loop, trim, limit):
    assert check_setpoint(loop, trim + limit, trim) == trim + limit
    assert check_setpoint(loop, trim - limit, trim) == trim - limit
    for outside in (above(trim + limit), below(trim - limit)):
        with pytest.raises(ValueError, match='at most'):
            check_setpoint(loop, outside, trim)


def test_actuator_ranges_need_low_below_high_and_a_positive_rate():
    low = -20.0 * DEG
    ActuatorLimits(delta_e=(low, above(low)), beta_c=(0.0, TINY), delta_e_rate=TINY)
    with pytest.raises(ValueError, match='delta_e limits'):
        ActuatorLimits(delta_e=(low, low))
    with pytest.raises(ValueError, match='beta_c limits'):
        ActuatorLimits(beta_c=(0.0, 0.0))
    with pytest.raises(ValueError, match='delta_e_rate'):
        ActuatorLimits(delta_e_rate=0.0)


def test_actuator_limits_clip_at_their_values_exactly():
    limits = ActuatorLimits(delta_e=(-0.2, 0.2), delta_e_rate=1.0, beta_c=(0.0, 2.0))
    # At the limit nothing is clipped; one float beyond, the command is clipped to it.
    applied, active = limits.apply([0.2, 2.0], [0.2, 1.0], 0.01)
    assert applied.tolist() == [0.2, 2.0] and active == ()
    applied, active = limits.apply([above(0.2), above(2.0)], [0.2, 1.0], 0.01)
    assert applied.tolist() == [0.2, 2.0] and active == ('delta_e', 'beta_c')
    # The rate limit: a step of exactly rate * T passes, a larger one is cut to it.
    step = 1.0 * 0.01
    applied, active = limits.apply([0.1 + step, 1.0], [0.1, 1.0], 0.01)
    assert applied[0] == 0.1 + step and active == ()
    applied, active = limits.apply([above(0.1 + step), 1.0], [0.1, 1.0], 0.01)
    assert applied[0] == 0.1 + step and active == ('delta_e_rate',)


def test_region_xi_in_zero_one_and_omega_positive():
    assert Region(xi=1.0).xi == 1.0 and Region(xi=TINY).xi == TINY
    assert Region(omega=TINY).omega == TINY
    for bad in (above(1.0), 0.0):
        with pytest.raises(ValueError, match='xi'):
            Region(xi=bad)
    with pytest.raises(ValueError, match='omega'):
        Region(omega=0.0)
    assert parse_region('xi=1') == Region(xi=1.0)
    with pytest.raises(ValueError, match='xi'):
        parse_region('xi=1.0000000000000002')


def test_region_boundaries_are_open():
    region = Region(alpha=-1.0, xi=0.5, omega=10.0)
    assert region.contains([complex(below(-1.0), 0.0)])
    assert not region.contains([complex(-1.0, 0.0)])
    assert region.contains([complex(above(-10.0), 0.0)])
    assert not region.contains([complex(-10.0, 0.0)])
    # The damping cone: s = -cos(60 deg) r + j sin(60 deg) r has damping exactly 0.5.
    edge = complex(-0.5, math.sqrt(0.75)) * 4.0
    assert not region.contains([edge]) and region.contains([edge - 1e-9])


@pytest.mark.parametrize('name', ['mass', 'pitch_inertia', 'density'])
def test_physical_multipliers_must_be_positive(name):
    assert getattr(Uncertainty(**{name: TINY}), name) == TINY
    with pytest.raises(ValueError, match=f'{name} must be > 0'):
        Uncertainty(**{name: 0.0})


ENVELOPE = {
    'V': (1000.0, 8000.0),
    'alpha': (-10.0 * DEG, 20.0 * DEG),
    'q': (-1.0, 1.0),
    'h': (5000.0, 80_000.0),
    'theta': (-60.0 * DEG, 60.0 * DEG),
    'beta': (-0.5, 3.0),
    'beta_dot': (-50.0, 50.0),
}
INSIDE = {'V': 4500.0, 'alpha': 0.05, 'q': 0.0, 'h': 33500.0, 'theta': 0.05, 'beta': 0.2}


@pytest.mark.parametrize('index', range(7), ids=list(ENVELOPE))
def test_envelope_bounds_are_inclusive(index):
    envelope = Envelope()
    name = list(ENVELOPE)[index]
    x = [INSIDE.get(n, 0.0) for n in ENVELOPE]
    for edge, outside in ((ENVELOPE[name][0], below), (ENVELOPE[name][1], above)):
        x[index] = edge
        assert envelope.violation(x) is None, name
        x[index] = outside(edge)
        reason = envelope.violation(x)
        assert reason is not None and reason.startswith(f'{name} = '), name


# -- node parameters -------------------------------------------------------------------------


@pytest.fixture
def ros_context(ros_env):
    rclpy.init()
    nodes = []
    yield nodes
    for node in nodes:
        node.destroy_node()
    rclpy.shutdown()


def make_node(nodes, factory):
    node = factory()
    nodes.append(node)
    return node


def set_one(node, name, value):
    (result,) = node.set_parameters([Parameter(name, value=value)])
    return result


def assert_refused_and_kept(node, name, bad, kept, configured):
    """Set ``bad``: refused with a reason, the parameter and the flown value still ``kept``."""
    result = set_one(node, name, bad)
    assert not result.successful and result.reason
    assert node.get_parameter(name).value == kept
    assert configured() == kept


def test_controller_gains_at_their_bound(ros_context):
    from hsv_controller.ros.controller_node import HsvController

    node = make_node(ros_context, HsvController)
    assert set_one(node, 'kp_h', GAIN_LIMIT).successful
    assert node.config.gains['kp_h'] == GAIN_LIMIT
    assert_refused_and_kept(
        node, 'kp_h', above(GAIN_LIMIT), GAIN_LIMIT, lambda: node.config.gains['kp_h']
    )
    assert set_one(node, 'kd_v', -GAIN_LIMIT).successful
    assert_refused_and_kept(
        node, 'kd_v', below(-GAIN_LIMIT), -GAIN_LIMIT, lambda: node.config.gains['kd_v']
    )


def test_controller_limits_and_periods_at_their_edges(ros_context):
    from hsv_controller.ros.controller_node import HsvController

    node = make_node(ros_context, HsvController)
    high = node.get_parameter('delta_e_max').value
    assert set_one(node, 'delta_e_min', below(high)).successful
    assert_refused_and_kept(
        node, 'delta_e_min', high, below(high), lambda: node.config.limits.delta_e[0]
    )
    assert set_one(node, 'delta_e_rate_max', TINY).successful
    assert_refused_and_kept(
        node, 'delta_e_rate_max', 0.0, TINY, lambda: node.config.limits.delta_e_rate
    )
    # hsv_sim.ranges: control_period [1e-4, 1] s, state_timeout [0.01, 3600] s.
    for name, low, high in (('control_period', 1e-4, 1.0), ('state_timeout', 0.01, 3600.0)):
        for edge, outside in ((high, above(high)), (low, below(low))):
            assert set_one(node, name, edge).successful
            assert_refused_and_kept(
                node, name, outside, edge, lambda n=name: getattr(node.config, n)
            )


def test_plant_steps_and_multipliers_at_their_edges(ros_context):
    from hsv_sim.ros.plant_node import HsvPlant

    node = make_node(ros_context, HsvPlant)
    period = node.get_parameter('control_period').value
    assert set_one(node, 'integration_step', period).successful
    assert_refused_and_kept(
        node, 'integration_step', above(period), period, lambda: node.config.integration_step
    )
    for name in ('duration', 'max_real_time_factor'):
        assert set_one(node, name, 0.0).successful
        assert_refused_and_kept(node, name, -TINY, 0.0, lambda n=name: getattr(node.config, n))
    assert set_one(node, 'mass_scale', TINY).successful
    assert node.plant.model.uncertainty.mass == TINY  # multipliers act at once
    assert_refused_and_kept(
        node, 'mass_scale', 0.0, TINY, lambda: node.plant.model.uncertainty.mass
    )
    # hsv_sim.ranges: command_timeout [0.01, 3600] s.
    for edge, outside in ((3600.0, above(3600.0)), (0.01, below(0.01))):
        assert set_one(node, 'command_timeout', edge).successful
        assert_refused_and_kept(
            node, 'command_timeout', outside, edge, lambda: node.config.command_timeout
        )


def test_tuner_region_at_its_edge(ros_context):
    from gm_tuner.ros.tuner_node import GmTuner

    node = make_node(ros_context, GmTuner)
    assert set_one(node, 'region_outer', 'alpha=-0.01, xi=1, omega=6').successful
    result = set_one(node, 'region_outer', 'alpha=-0.01, xi=1.0000000000000002, omega=6')
    assert not result.successful and 'xi' in result.reason
    assert node.get_parameter('region_outer').value == 'alpha=-0.01, xi=1, omega=6'
    outer = next(s for s in node._settings['plan'].stages if s.stage == 'outer')
    assert outer.region == Region(alpha=-0.01, xi=1.0, omega=6.0)


def test_a_gains_file_sets_the_gains_it_names_and_one_naming_none_is_refused(tmp_path):
    base = Gains(**dict.fromkeys(LAW.gain_names, 0.5))
    named = tmp_path / 'gains.yaml'
    named.write_text('hsv_controller:\n  ros__parameters:\n    kp_h: 0.002\n    rate: 50.0\n')
    gains = load_gains(named, base=base)
    assert gains['kp_h'] == 0.002
    assert all(gains[name] == 0.5 for name in LAW.gain_names if name != 'kp_h')
    none = tmp_path / 'none.yaml'
    none.write_text('hsv_controller:\n  ros__parameters:\n    rate: 50.0\n')
    with pytest.raises(ValueError, match='sets none of the gains'):
        load_gains(none, base=base)
