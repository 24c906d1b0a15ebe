"""The run-status contract (hsv_sim.contract.run_status) as a second reader sees it: plain JSON."""

import json
import math

import pytest
from hsv_sim.contract import run_status as rs


def test_a_status_is_plain_json_with_its_types():
    rejections = rs.Rejections()
    rejections.add('/hsv/cmd/altitude', 'h_d = 1e+07 m is outside [5000, 80000] m', 1.5)
    rejections.add(rs.PARAMETERS, 'kp_h must be finite', 2.0)
    rejections.add('/hsv/cmd/altitude', 'h_d is not finite', 2.5)
    text = rs.encode(
        'hsv_controller',
        rs.READY,
        2.5,
        references={'h': 33550.0, 'V': math.nan},
        following=['h', 'V'],
        **rejections.fields(),
    )
    # A reader that knows nothing of this module: the json module alone.
    plain = json.loads(text)
    assert plain['schema'] == 'hsv_run_status/1'
    assert plain['node'] == 'hsv_controller' and plain['state'] == 'ready'
    assert plain['sim_time'] == 2.5 and plain['reason'] is None
    assert plain['rejected'] == {'/hsv/cmd/altitude': 2, 'parameters': 1}
    assert plain['last_rejection'] == {
        'input': '/hsv/cmd/altitude',
        'reason': 'h_d is not finite',
        'sim_time': 2.5,
    }
    assert plain['references'] == {'h': 33550.0, 'V': None}  # JSON has no NaN
    assert rs.decode(text) == plain
    assert rejections.total == 3


@pytest.mark.parametrize(
    ('text', 'fragment'),
    [
        ('not json', 'not JSON'),
        ('[1, 2]', 'not a hsv_run_status/1'),
        ('{"schema": "other/2", "node": "x", "state": "ready", "sim_time": 0}', 'not a'),
        ('{"schema": "hsv_run_status/1", "node": "x", "sim_time": 0}', "['state']"),
        ('{"schema": "hsv_run_status/1", "node": "x", "state": "flying", "sim_time": 0}', 'state'),
    ],
)
def test_anything_else_is_refused_with_the_reason(text, fragment):
    with pytest.raises(rs.StatusError, match=fragment.replace('[', r'\[').replace(']', r'\]')):
        rs.decode(text)


def test_an_unknown_state_is_never_sent():
    with pytest.raises(ValueError, match='unknown run state'):
        rs.encode('hsv_plant', 'flying', 0.0)
