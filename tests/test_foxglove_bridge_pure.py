"""The Foxglove bridge's helpers that need no running node: settings, parameter names and
values, setpoint messages. The CDR truth is written by hand (the 4-byte little-endian
encapsulation header, then the IEEE double), not by the serializer the bridge uses.
"""

import json
import math
import struct

import pytest
from foxglove import ParameterType
from hsv_bringup.ros import foxglove_bridge as fb
from rclpy.parameter import Parameter as RosParameter

CDR_LITTLE_ENDIAN = b'\x00\x01\x00\x00'


@pytest.mark.parametrize(
    ('address', 'loopback'),
    [
        ('localhost', True),
        ('127.0.0.1', True),
        ('127.8.9.10', True),
        ('::1', True),
        ('0.0.0.0', False),
        ('192.168.1.4', False),
        ('::', False),
        ('example.org', False),
        ('', False),
    ],
)
def test_loopback_addresses(address, loopback):
    assert fb.is_loopback(address) is loopback


def settings(**changes):
    return {**fb.DEFAULTS, **changes}


@pytest.mark.parametrize(
    'changes',
    [
        {},
        {'port': 0},
        {'port': 65535},
        {'client_backlog': 1, 'max_client_message': 1},
        {'discovery_period': 1e-3, 'call_timeout': 2},
        {'parameter_nodes': []},
        {'address': '0.0.0.0'},
    ],
)
def test_good_settings_are_returned_as_given(changes):
    values = settings(**changes)
    checked = fb.check_settings(values)
    assert checked == values and checked is not values


@pytest.mark.parametrize(
    ('changes', 'name'),
    [
        ({'address': ''}, 'address'),
        ({'address': 5}, 'address'),
        ({'port': -1}, 'port'),
        ({'port': 65536}, 'port'),
        ({'port': 80.0}, 'port'),
        ({'client_backlog': 0}, 'client_backlog'),
        ({'max_client_message': -3}, 'max_client_message'),
        ({'max_client_message': 2.0}, 'max_client_message'),
        ({'discovery_period': 0.0}, 'discovery_period'),
        ({'discovery_period': math.nan}, 'discovery_period'),
        ({'call_timeout': -1.0}, 'call_timeout'),
        ({'call_timeout': '5'}, 'call_timeout'),
        ({'parameter_nodes': 'gm_tuner'}, 'parameter_nodes'),
        ({'parameter_nodes': ['gm_tuner', '']}, 'parameter_nodes'),
        ({'parameter_nodes': ['gm_tuner', 3]}, 'parameter_nodes'),
    ],
)
def test_a_bad_setting_is_named(changes, name):
    with pytest.raises(ValueError, match=f'^{name} '):
        fb.check_settings(settings(**changes))


def test_parameter_names_round_trip_and_unknown_ones_are_refused():
    nodes = ('hsv_controller', 'gm_tuner')
    assert fb.parameter_name('gm_tuner', 'kp_h') == '/gm_tuner.kp_h'
    assert fb.split_parameter_name('/gm_tuner.kp_h', nodes) == ('gm_tuner', 'kp_h')
    assert fb.split_parameter_name('hsv_controller.limits.dz', nodes) == (
        'hsv_controller',
        'limits.dz',
    )
    for bad in ('/gm_tuner', '/gm_tuner.', '/hsv_plant.x', '/.kp_h', ''):
        with pytest.raises(ValueError, match='unknown parameter'):
            fb.split_parameter_name(bad, nodes)


@pytest.mark.parametrize(
    ('value', 'kind'), [(2.0, ParameterType.Float64), ([1.0, 2.5], ParameterType.Float64Array)]
)
def test_doubles_reach_foxglove_as_float64(value, kind):
    parameter = fb.foxglove_parameter('/gm_tuner.x', RosParameter('x', value=value))
    assert parameter.name == '/gm_tuner.x'
    assert parameter.type == kind
    assert parameter.get_value() == value


def test_other_parameters_reach_foxglove_untyped():
    unset = fb.foxglove_parameter('/a.b', RosParameter('b'))
    assert unset.type is None and unset.value is None
    names = fb.foxglove_parameter('/a.b', RosParameter('b', value=['x', 'y']))
    assert names.type is None and names.get_value() == ['x', 'y']
    flag = fb.foxglove_parameter('/a.b', RosParameter('b', value=True))
    assert flag.type is None and flag.get_value() is True
    count = fb.foxglove_parameter('/a.b', RosParameter('b', value=3))
    assert count.type is None and count.get_value() == 3


@pytest.mark.parametrize(
    ('value', 'type_'),
    [
        (1.5, RosParameter.Type.DOUBLE),
        (3, RosParameter.Type.INTEGER),
        (True, RosParameter.Type.BOOL),
        ('x', RosParameter.Type.STRING),
        ([1.0, 2.0], RosParameter.Type.DOUBLE_ARRAY),
        ([1, 2], RosParameter.Type.INTEGER_ARRAY),
    ],
)
def test_client_values_become_ros_parameters_of_their_type(value, type_):
    parameter = fb.ros_parameter('kp_h', value)
    assert parameter.name == 'kp_h' and parameter.type_ == type_ and parameter.value == value


@pytest.mark.parametrize(
    ('value', 'fragment'),
    [
        (None, 'no value given'),
        ([], 'empty array'),
        ({'a': 1}, 'a dict has no ROS parameter type'),
        (b'ab', 'a bytes has no ROS parameter type'),
        ([1, 'a'], 'parameter kp_h: '),
    ],
)
def test_client_values_without_a_ros_type_are_refused(value, fragment):
    with pytest.raises(ValueError, match=fragment) as error:
        fb.ros_parameter('kp_h', value)
    assert str(error.value).startswith('parameter kp_h: ')


def test_setpoints_arrive_in_cdr_and_json():
    for data in (2.5, -1e-3, 33528.0):
        assert fb.setpoint_value('cdr', CDR_LITTLE_ENDIAN + struct.pack('<d', data)) == data
        assert fb.setpoint_value('json', json.dumps({'data': data}).encode()) == data
    assert fb.setpoint_value('cdr', bytearray(CDR_LITTLE_ENDIAN + struct.pack('<d', 7.0))) == 7.0


@pytest.mark.parametrize(
    ('encoding', 'data', 'fragment'),
    [
        ('cdr', b'\x00\x01', 'not a CDR std_msgs/msg/Float64'),
        ('json', b'{"data": 1', 'not JSON'),
        ('json', b'[1.0]', 'is {"data": number}'),
        ('json', b'{"data": 1.0, "extra": 2}', 'is {"data": number}'),
        ('json', b'{}', 'is {"data": number}'),
    ],
)
def test_bad_setpoint_messages_are_refused(encoding, data, fragment):
    with pytest.raises(ValueError, match=fragment.replace('{', r'\{').replace('}', r'\}')):
        fb.setpoint_value(encoding, data)
