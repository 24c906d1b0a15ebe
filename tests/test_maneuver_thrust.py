"""The plant a maneuver is flown on (its thrust law, docs/scheduling.md section 5), the same in
the offline, batch and lockstep ROS runs, and the schedule's frozen-time poles held to the
regions its cells achieved.

Truth: the paper's thrust law itself (its linearization with the local alpha_trim, the sign
of its bracket at the corner's trim), the regions file shipped beside the default schedule,
and the offline run for the lockstep one.
"""

import json
import math

import numpy as np
import pytest
import rclpy
from cli import assert_one_line_error, assert_up_flies_as_offline, run_hsv
from gm_tuner.frozen_time import frozen_time
from gm_tuner.presets import preset
from gm_tuner.scheduling import achieved_preset, without_alternatives
from hsv_bringup.maneuver import fly, regions_preset
from hsv_bringup.ros import config_files
from hsv_controller.batch import simulate_batch
from hsv_controller.gains import PAPER_GAINS, save_gains
from hsv_controller.maneuver_files import SHIPPED_DIRECTORY, ManeuverError, parse
from hsv_controller.reference_model import recommended
from hsv_controller.scenarios import scenario
from hsv_controller.schedule import Schedule, load_schedule
from hsv_controller.simulation import simulate
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.ros.plant_node import HsvPlant
from hsv_sim.trim import trim
from hsv_sim.trim_map import trim_map
from hsv_sim.vehicle import ModelOptions, Uncertainty, plant_options
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

LINEAR = Model(options=ModelOptions(thrust='linear'))
WANG_STENGEL = Model(options=ModelOptions(thrust='wang-stengel'))
SCHEDULE = load_schedule(config_files.schedule_file('default'))
REGIONS = json.loads(config_files.config_file('schedule_default_regions.json').read_text())
DESIGNED = without_alternatives(preset('cascade-integral'))  # the shipped schedule's preset

SHORT = """\
description: a short climb on the linear thrust law
start: {V: 4600.0, h: 34000.0}
duration: 30.0
thrust: linear
targets:
  - {time: 2.0, V: 4700.0, V_rate: 5.0}
  - {time: 10.0, h: 34500.0, h_rate: 25.0}
"""


@pytest.mark.parametrize('value', ['linearr', 5, ''])
def test_a_bad_thrust_key_is_refused_in_one_line_and_nothing_is_flown(tmp_path, value):
    text = SHORT.replace('thrust: linear', f'thrust: {value!r}')
    with pytest.raises(ManeuverError, match='thrust must be one of'):
        parse(text, 'bad', envelope=False)
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    out = tmp_path / 'out'
    result = run_hsv('maneuver', '--scenario', path, '--out', out)
    assert result.returncode == 2
    assert_one_line_error(result, "thrust must be one of ['paper', 'wang-stengel', 'linear']")
    assert not out.exists()


@pytest.mark.slow
def test_the_cli_thrust_override_is_checked_against_that_plants_envelope(tmp_path):
    out = tmp_path / 'out'
    # The Wang-Stengel law's weak branch above beta = 1 cannot hold 39 km at 3000 m/s.
    result = run_hsv(
        'maneuver', '--scenario', 'envelope-corner', '--thrust', 'wang-stengel', '--out', out
    )
    assert result.returncode == 2
    assert_one_line_error(result, 'outside the trimmed envelope of the wang-stengel thrust law')
    assert not out.exists()
    result = run_hsv('maneuver', '--thrust', 'fast', '--out', out)
    assert result.returncode == 2 and not out.exists()
    assert "invalid choice: 'fast'" in result.stderr


def test_the_shipped_maneuvers_state_their_plant():
    assert scenario('envelope-corner').thrust == 'linear'
    assert scenario('envelope-corner').model().options == ModelOptions(thrust='linear')
    for name in ('envelope-transit', 'envelope-tour'):
        assert scenario(name).model().options == ModelOptions()
    assert scenario('envelope-transit', 'linear').thrust == 'linear'


def test_an_unknown_thrust_law_is_refused_with_the_plant_s_own_message(tmp_path):
    """A step scenario, a shipped maneuver and a maneuver file, flown on an unknown thrust law:
    the message is hsv_sim.vehicle.plant_options' own, whichever check refuses it."""
    with pytest.raises(ValueError) as truth:
        plant_options(thrust='fast')
    maneuver = tmp_path / 'transit.yaml'
    maneuver.write_text((SHIPPED_DIRECTORY / 'envelope-transit.yaml').read_text())
    for name in ('pitch-step', 'envelope-corner', str(maneuver)):
        with pytest.raises(ValueError) as refused:
            scenario(name, 'fast')
        assert str(refused.value) == str(truth.value), name


def test_the_linear_thrust_linearizes_as_the_paper_law_at_every_trim():
    """At a trim dCT/dalpha = -328 (alpha - alpha_trim) beta = 0: with the local alpha_trim the
    paper's law has the Jacobians of CT = 0.02576 beta, at every beta; Wang-Stengel's only
    below beta = 1 (above, dCT/dbeta is 0.00336, not 0.02576)."""
    grid = trim_map(
        np.arange(2500.0, 7001.0, 750.0), np.arange(26000.0, 44001.0, 3000.0), (-0.35, 0.35)
    )
    compared = {'below': 0, 'above': 0}
    for i, j in np.argwhere(grid.status == 'trim'):
        speed, altitude = float(grid.speeds[i]), float(grid.altitudes[j])
        paper = trim(speed, altitude)
        linear = trim(speed, altitude, LINEAR)
        assert np.array_equal(paper.x, linear.x) and np.array_equal(paper.u, linear.u)
        expected, flown = linearize(paper), linearize(linear)
        for name in ('A7', 'B7', 'A5', 'B5'):
            scale = np.maximum(1.0, np.abs(getattr(expected, name)))
            difference = np.abs(getattr(flown, name) - getattr(expected, name)) / scale
            assert np.max(difference) <= 1e-12, (speed, altitude, name)
        ws = linearize(paper, WANG_STENGEL.with_alpha_trim(paper.alpha))
        same = np.allclose(ws.A7, expected.A7, rtol=1e-12, atol=1e-15)
        assert same == (paper.beta < 1.0), (speed, altitude, paper.beta)
        compared['below' if paper.beta < 1.0 else 'above'] += 1
    assert compared['below'] >= 20 and compared['above'] >= 2, compared


@pytest.mark.slow
def test_the_paper_law_cannot_reach_the_corner():
    """With the start's alpha_trim (2.85 deg) the paper's bracket 1 - 164 (alpha -
    alpha_trim)^2 is negative at the corner's trim alpha (12.9 deg): no thrust at any beta."""
    start, corner = trim(4500.0, 33500.0), trim(3000.0, 39000.0)
    assert math.degrees(corner.alpha) == pytest.approx(12.91, abs=0.01)
    bracket = 1.0 - 164.0 * (corner.alpha - start.alpha) ** 2
    assert bracket < -3.0
    assert start.model.thrust_coefficient(corner.alpha, corner.beta) < 0.0
    assert LINEAR.thrust_coefficient(corner.alpha, corner.beta) == 0.02576 * corner.beta
    flown = simulate(scenario('envelope-corner', 'paper'), PAPER_GAINS)
    assert not flown.completed and flown.stop.time < 1000.0


@pytest.mark.slow
def test_the_batch_engine_flies_the_maneuvers_plant():
    plan = scenario('envelope-corner').with_duration(60.0)
    samples = [Uncertainty(), Uncertainty(cl=1.2, cd=0.8)]
    batch = simulate_batch(plan, samples, record=True, shaping=recommended())
    for i, sample in enumerate(samples):
        run = simulate(plan, uncertainty=sample, shaping=recommended())
        assert batch.completed[i] and run.completed
        scale = np.maximum(1.0, np.abs(run.x))
        assert np.max(np.abs(batch.history['x'][i] - run.x) / scale) < 1e-9
        assert np.max(np.abs(batch.history['u'][i] - run.u)) < 1e-9
    # And it is not the paper plant's run: the thrust law acts.
    paper = simulate(plan.with_thrust('paper'), shaping=recommended())
    assert np.max(np.abs(paper.x[:, 0] - batch.history['x'][0][:, 0])) > 1e-4


def test_the_schedules_poles_are_held_to_the_regions_its_cell_achieved():
    """At 3250 m/s, 38.5 km the schedule's pitch poles miss the preset's region (Re s <
    -0.02) but lie inside the one achieved there; a planted kp_h x 3 leaves the outer one."""
    speed, altitude = 3250.0, 38500.0
    gains = SCHEDULE.gains(speed, altitude)[0]
    assert regions_preset(REGIONS, preset('cascade')).name == 'cascade-integral'
    achieved = achieved_preset(DESIGNED, REGIONS, speed, altitude)
    inside = frozen_time([0.0], [speed], [altitude], lambda k: gains, lambda k: achieved)
    assert inside.summary(1.0)['time_outside_s'] == 0.0
    against_preset = frozen_time([0.0], [speed], [altitude], lambda k: gains, DESIGNED)
    assert against_preset.summary(1.0)['stages_outside'] == ['pitch']
    planted = gains.as_dict()
    planted['kp_h'] *= 3.0
    outside = frozen_time(
        [0.0], [speed], [altitude], lambda k: type(gains)(**planted), lambda k: achieved
    )
    assert 'outer (kp_h, kd_h, kp_v, kd_v)' in outside.summary(1.0)['stages_outside']


def test_a_maneuver_reports_a_planted_schedule_outside_its_achieved_regions():
    plan = scenario('envelope-corner').with_duration(6.0)
    tables = {name: table.copy() for name, table in SCHEDULE.tables.items()}
    tables['kp_h'] *= 3.0
    planted = Schedule(SCHEDULE.speeds, SCHEDULE.altitudes, tables)
    runs = {'shipped': SCHEDULE, 'planted': planted}
    frozen = {}
    for name, schedule in runs.items():
        flown = fly(plan, PAPER_GAINS, schedule, preset('cascade'), regions=REGIONS)
        frozen[name] = {label: run[1].summary(run[2]) for label, run in flown.items()}
    for label in ('scheduled', 'scheduled-shaped'):
        assert frozen['shipped'][label]['time_outside_s'] == 0.0
        outside = frozen['planted'][label]
        assert outside['time_outside_s'] == pytest.approx(8.0)  # 4 samples, 0 to 6 s
        assert outside['stages_outside'] == [
            'outer (ki_h, ki_v)',
            'outer (kp_h, kd_h, kp_v, kd_v)',
        ]
    # The fixed gains are held to the preset's regions (its one outer stage).
    assert set(frozen['planted']['fixed']['worst_margin']) == {
        'k_a_alpha',
        'k_a_q',
        'pitch',
        'outer',
    }


@pytest.fixture
def ros(ros_env):
    yield
    rclpy.try_shutdown()


def test_the_plant_node_takes_its_thrust_law_at_reset_and_keeps_it_on_a_bad_value(ros):
    rclpy.init(args=['--ros-args', '-p', 'thrust_law:=linear', '-p', 'start_paused:=true'])
    plant = HsvPlant()
    try:
        assert plant.plant.model.options == ModelOptions(thrust='linear')
        (refused,) = plant.set_parameters([Parameter('thrust_law', value='fast')])
        assert not refused.successful and 'unknown thrust law' in refused.reason
        assert plant.config.thrust_law == 'linear'
        assert plant.rejections.last['reason'] == refused.reason
        (accepted,) = plant.set_parameters([Parameter('thrust_law', value='')])
        assert accepted.successful
        assert plant.plant.model.options == ModelOptions(thrust='linear')  # until the reset
        plant._on_reset(Trigger.Request(), Trigger.Response())
        assert plant.plant.model.options == ModelOptions()
    finally:
        plant.destroy_node()


def test_a_maneuver_on_the_linear_thrust_flies_in_lockstep_as_offline(ros_env, tmp_path):
    path = tmp_path / 'short.yaml'
    path.write_text(SHORT)
    plan = scenario(str(path))
    offline = simulate(plan, PAPER_GAINS)
    on_paper = simulate(plan.with_thrust('paper'), PAPER_GAINS)
    gains_file = tmp_path / 'controller.yaml'
    save_gains(gains_file, PAPER_GAINS)
    assert_up_flies_as_offline(path, gains_file, offline, ros_env, tmp_path)
    # The plant's thrust law acted: the paper plant's run is another.
    assert np.max(np.abs(on_paper.x - offline.x)) > 1e-6


def test_the_schedule_flies_the_corner_to_its_end():
    """On the batch engine, which flies each sample as the scalar simulation does
    (tests/test_robust_maneuver.py, with the schedule and shaping): 1300 s in seconds."""
    flown = simulate_batch(
        scenario('envelope-corner'),
        [Uncertainty()],
        PAPER_GAINS,
        record=True,
        schedule=SCHEDULE,
        shaping=recommended(),
    )
    x = flown.history['x'][0]
    assert flown.completed[0] and len(x) == 130001  # 1300 s at 10 ms, to its end
    assert x[-1, 0] == pytest.approx(3000.0, abs=2.0)  # V (m/s)
    assert x[-1, 3] == pytest.approx(39000.0, abs=10.0)  # h (m)
    assert math.degrees(np.max(x[:, 1])) > 12.0  # it reached the corner's alpha
