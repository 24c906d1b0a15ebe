"""The Foxglove layout of the repository: every panel reads what the run publishes, and the
file is what hsv_bringup.foxglove_layout builds from the loop definitions."""

import json
import re

from conftest import REPO
from hsv_bringup.foxglove_layout import layout as built_layout
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.ros import runtime as rc

from hsv_controller import loops

LAYOUT = REPO / 'ros2_ws' / 'src' / 'hsv_bringup' / 'layouts' / 'hsv_live.json'
# The index of each named value in each JointState topic (the interface's order).
INDEXED = {
    '/hsv/state.position': STATE_NAMES,
    '/hsv/trim.position': rc.TRIM_NAMES,
    '/hsv/actuators.position': rc.ACTUATOR_NAMES,
}
PATH = re.compile(r'^(/[\w/]+\.position)\[(\d+)\]$')


def layout():
    return json.loads(LAYOUT.read_text())


def panels_in(node):
    if isinstance(node, str):
        return [node]
    return panels_in(node['first']) + panels_in(node['second'])


def test_the_layout_places_every_configured_panel_once():
    data = layout()
    placed = panels_in(data['layout'])
    assert sorted(placed) == sorted(data['configById'])


def test_each_plot_draws_its_variable_against_its_references():
    panels = layout()['configById']
    expected = {
        'h': ('/hsv/state', 'h', '/hsv/cmd/altitude'),
        'V': ('/hsv/state', 'V', '/hsv/cmd/velocity'),
        'theta': ('/hsv/state', 'theta', '/hsv/cmd/pitch'),
        'alpha': ('/hsv/state', 'alpha', None),
        'delta_e': ('/hsv/actuators', 'delta_e', None),
        'beta_c': ('/hsv/actuators', 'beta_c', None),
    }
    for variable, (topic, name, setpoint) in expected.items():
        paths = [p['value'] for p in panels[f'Plot!{variable}']['paths']]
        drawn = {}
        for value in paths:
            match = PATH.match(value)
            if match:
                field, index = match.group(1), int(match.group(2))
                drawn.setdefault(field.split('.')[0], []).append(INDEXED[field][index])
        assert drawn[topic] == [name], paths
        assert drawn['/hsv/trim'] == [name], paths  # the trim value: the reference at rest
        if setpoint:
            assert f'{setpoint}.data' in paths
            assert setpoint in loops.LAW.setpoint_topics()


def test_a_publish_panel_per_setpoint_and_the_diagnostics_panel():
    panels = layout()['configById']
    published = {c['topicName'] for k, c in panels.items() if k.startswith('Publish!')}
    assert published == set(loops.LAW.setpoint_topics())
    assert all(
        c['datatype'] == 'std_msgs/msg/Float64' and 'data' in json.loads(c['value'])
        for k, c in panels.items()
        if k.startswith('Publish!')
    )
    assert panels['DiagnosticSummary!health']['topicToRender'] == rc.TOPIC_DIAGNOSTICS
    services = {c['serviceName'] for k, c in panels.items() if k.startswith('CallService!')}
    assert services == {'/gm_tuner/tune', '/hsv_plant/pause', '/hsv_plant/reset'}


def test_the_file_is_the_layout_built_from_the_loop_definitions():
    regenerate = f'python -m hsv_bringup.foxglove_layout {LAYOUT.relative_to(REPO)}'
    assert layout() == built_layout(), f'the layout is out of date: {regenerate}'


def test_publish_panels_prefill_trim_plus_the_paper_step_within_the_limit():
    panels = layout()['configById']
    values = {
        c['topicName']: json.loads(c['value'])['data']
        for k, c in panels.items()
        if k.startswith('Publish!')
    }
    # The paper's trim (h0 = 33 500 m, V0 = 4500 m/s) plus the scenarios' +50 m, +30 m/s.
    assert values['/hsv/cmd/altitude'] == 33550.0
    assert values['/hsv/cmd/velocity'] == 4530.0
