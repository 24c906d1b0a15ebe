"""Node parameters that had no test, given to real nodes and checked by their effect.

The plant and the controller run in this process (rclpy, ``--ros-args -p name:=value`` as a
command line gives them); the tuner runs with a plant and a renamed controller as processes
over DDS and is called through its service. Truth: the model, the trim and the tuning cascade
computed directly at the same settings.
"""

import json
import subprocess
import time

import numpy as np
import pytest
import rclpy
from conftest import VENV_BIN
from gm_tuner.cascade import run_cascade
from gm_tuner.presets import preset
from gm_tuner.region import parse_region
from hsv_controller.gains import Gains
from hsv_controller.ros.controller_node import HsvController
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.ros.plant_node import HsvPlant
from hsv_sim.trim import trim
from hsv_sim.vehicle import Uncertainty, model_options
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

MULTIPLIERS = {
    'cl_scale': 'cl',
    'cd_scale': 'cd',
    'ct_scale': 'ct',
    'cm_alpha_scale': 'cm_alpha',
    'cm_delta_e_scale': 'cm_delta_e',
    'cm_q_scale': 'cm_q',
    'mass_scale': 'mass',
    'pitch_inertia_scale': 'pitch_inertia',
    'density_scale': 'density',
}


def started(factory, *parameters):
    """A node made with ``--ros-args -p`` for each 'name:=value' (the caller shuts rclpy)."""
    args = ['--ros-args']
    for parameter in parameters:
        args += ['-p', parameter]
    rclpy.init(args=args)
    return factory()


@pytest.fixture
def ros(ros_env):
    yield
    rclpy.try_shutdown()


@pytest.mark.parametrize('name', list(MULTIPLIERS))
def test_plant_multiplier_scales_its_own_coefficient(ros, name):
    field = MULTIPLIERS[name]
    plant = started(HsvPlant, f'{name}:=1.37')
    expected = Uncertainty(**{field: 1.37})
    assert plant.plant.model.uncertainty == expected
    # The trim is the nominal one (the multiplier is the error the controller must fight);
    # the plant's dynamics are the model's with that multiplier and no other, at a state off
    # trim where every coefficient acts.
    point = trim(4500.0, 33500.0)
    assert np.array_equal(plant.plant.x, point.x)
    x = point.x + np.array([5.0, 0.002, 0.01, 10.0, 0.003, 0.02, 0.1])
    flown = plant.plant.model.derivatives(x, plant.plant.u)
    assert np.array_equal(flown, point.model.with_uncertainty(expected).derivatives(x, point.u))
    nominal = point.model.derivatives(x, point.u)
    assert np.max(np.abs(flown - nominal) / (np.abs(nominal) + 1e-12)) > 1e-3
    plant.destroy_node()


def test_plant_flight_condition_and_variant(ros):
    plant = started(HsvPlant, 'velocity:=4600.0', 'altitude:=34000.0', 'variant:=wang-stengel')
    point = trim(4600.0, 34000.0, Model(options=model_options('wang-stengel')))
    assert np.array_equal(plant.plant.x, point.x) and np.array_equal(plant.plant.u, point.u)
    assert plant.plant.model.options == model_options('wang-stengel')
    plant.destroy_node()


def controller_with_trim(*parameters):
    """(plant, controller node, executor, its Controller) once the trim has arrived; the
    parameters (``name:=value``) go to both nodes."""
    plant = started(HsvPlant, 'start_paused:=true', *parameters)
    controller = HsvController()
    executor = SingleThreadedExecutor()
    for node in (plant, controller):
        executor.add_node(node)
    deadline = time.monotonic() + 20
    while controller.controller is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    assert controller.controller is not None, 'the controller never got the trim'
    return plant, controller, executor, controller.controller


def test_controller_gains_mode_and_throttle_limits_reach_the_flown_controller(ros):
    plant, controller, executor, flown = controller_with_trim('beta_c_min:=0.1', 'beta_c_max:=1.5')
    assert flown.limits.beta_c == (0.1, 1.5)  # given at start (-p, as the launch files do)
    gains = Gains(
        k_a_alpha=4.1, k_a_q=2.3, kp_theta=3.7, ki_theta=11.0, kp_h=0.0013,
        kd_h=0.0047, ki_h=0.00021, kp_v=0.017, kd_v=0.0061, ki_v=0.00093,
    )  # fmt: skip
    results = controller.set_parameters(
        [Parameter(name, value=value) for name, value in gains.as_dict().items()]
        + [
            Parameter('mode', value='pitch'),
            Parameter('beta_c_min', value=0.05),
            Parameter('beta_c_max', value=1.9),
        ]
    )
    assert all(r.successful for r in results), [r.reason for r in results]
    assert flown.gains == gains and flown.mode == 'pitch'
    assert flown.limits.beta_c == (0.05, 1.9)
    (refused,) = controller.set_parameters([Parameter('beta_c_max', value=0.05)])
    assert not refused.successful and flown.limits.beta_c == (0.05, 1.9)
    (refused,) = controller.set_parameters([Parameter('mode', value='cruise')])
    assert not refused.successful and flown.mode == 'pitch'
    executor.shutdown()
    controller.destroy_node()
    plant.destroy_node()


def test_controller_shaping_parameters_reach_the_flown_controller_and_bad_ones_are_kept_out(ros):
    plant, controller, executor, flown = controller_with_trim(
        'h_rate_max:=30.0', 'h_accel_max:=1.5'
    )
    assert flown.shaping.of('h') == (30.0, 1.5) and flown.shaping.of('V')[0] == 0.0
    results = controller.set_parameters(
        [
            Parameter('v_rate_max', value=8.0),
            Parameter('v_accel_max', value=0.5),
            Parameter('theta_accel_max', value=0.25),
        ]
    )
    assert all(r.successful for r in results), [r.reason for r in results]
    assert flown.shaping.of('V') == (8.0, 0.5) and flown.shaping.of('theta') == (0.0, 0.25)
    # A setpoint step is now shaped: the reference has not moved yet, the target has.
    target = flown.references['h'] + 100.0
    flown.set_reference('h', target)
    assert flown.target_values()[1] == target and flown.references['h'] < target
    for name, value, reason in (
        ('h_rate_max', -1.0, 'h_rate_max must be finite and >= 0'),
        ('v_accel_max', 0.0, 'v_accel_max must be finite and > 0'),
        ('theta_rate_max', float('nan'), 'theta_rate_max must be finite'),
    ):
        (refused,) = controller.set_parameters([Parameter(name, value=value)])
        assert not refused.successful and reason in refused.reason
        assert flown.shaping.of('h') == (30.0, 1.5) and flown.shaping.of('V') == (8.0, 0.5)
    # Rate 0: unshaped again, the reference joins its target at once.
    (result,) = controller.set_parameters([Parameter('h_rate_max', value=0.0)])
    assert result.successful and flown.references['h'] == target
    executor.shutdown()
    controller.destroy_node()
    plant.destroy_node()


def wait_service(client, timeout):
    assert client.wait_for_service(timeout_sec=timeout), client.srv_name


def answer(executor, future, timeout):
    deadline = time.monotonic() + timeout
    while not future.done() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.1)
    assert future.done(), 'no answer'
    return future.result()


def test_tuner_preset_regions_variant_and_target_controller(ros_env, tmp_path):
    regions = {'k_a_alpha': 'alpha=0.01, omega=6', 'pitch': 'alpha=-0.02, xi=0.11, omega=5'}
    commands = {
        'hsv_plant': ['-p', 'start_paused:=true', '-p', 'variant:=wang-stengel'],
        'hsv_controller': ['-r', '__node:=second_controller'],
        'gm_tuner': [
            '-p', 'controller:=second_controller', '-p', 'preset:=cascade',
            '-p', 'variant:=wang-stengel',
            '-p', f'region_k_a_alpha:={regions["k_a_alpha"]}',
            '-p', f'region_pitch:={regions["pitch"]}',
        ],
    }  # fmt: skip
    processes = [
        subprocess.Popen(
            [str(VENV_BIN / name), '--ros-args', *args],
            env=ros_env,
            stdout=(tmp_path / f'{name}.log').open('w'),
            stderr=subprocess.STDOUT,
        )
        for name, args in commands.items()
    ]
    rclpy.init()
    probe = rclpy.create_node('tuner_probe')
    executor = SingleThreadedExecutor()
    executor.add_node(probe)
    try:
        tune = probe.create_client(Trigger, '/gm_tuner/tune')
        wait_service(tune, 60)
        reply = answer(executor, tune.call_async(Trigger.Request()), 180)
        assert reply.success, reply.message
        report = json.loads(reply.message)
        plan = preset('cascade').with_regions(
            {stage: parse_region(text) for stage, text in regions.items()}
        )
        point = trim(4500.0, 33500.0, Model(options=model_options('wang-stengel')))
        expected = run_cascade(plan, linearize(point)).gains.as_dict()
        assert report['gains'] == pytest.approx(expected, rel=1e-9)
        names = sorted(expected)
        get = probe.create_client(GetParameters, '/second_controller/get_parameters')
        wait_service(get, 30)
        values = answer(executor, get.call_async(GetParameters.Request(names=names)), 30).values
        pushed = {
            n: v.double_value for n, v in zip(names, values, strict=True)
            if v.type == ParameterType.PARAMETER_DOUBLE
        }  # fmt: skip
        assert pushed == pytest.approx(expected, rel=1e-12)
    finally:
        executor.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown()
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(timeout=20)
