"""The Foxglove layout of a live run (``layouts/hsv_live.json``), built from the loop definitions.

A plot per loop (the states it measures, its setpoint topic and their trim values), one for
alpha and one per command channel; a Publish panel per loop's setpoint topic (pre-filled with
the trim plus the paper scenarios' step of that loop); the diagnostics, parameter and service
panels. A loop added to :mod:`hsv_controller.loops` gets its panels from its definition.

``python -m hsv_bringup.foxglove_layout FILE`` writes the layout; the repository's file is
this output for the paper's loops (tests/test_foxglove_layout.py checks that it is).
"""

import json
import sys
from collections.abc import Sequence
from typing import Any

from hsv_controller.controller import trim_values
from hsv_controller.loops import LawDefinition
from hsv_controller.scenarios import SCENARIOS
from hsv_controller.simulation import paper_trim
from hsv_sim.contract.interface import qualified
from hsv_sim.dynamics import STATE_NAMES
from hsv_sim.ros import runtime as rc

from hsv_controller import loops

SERVICES = {
    'tune': ('/gm_tuner/tune', '{}', 'Tune'),
    'pause': ('/hsv_plant/pause', '{\n  "data": true\n}', 'Pause (true) / resume (false)'),
    'reset': ('/hsv_plant/reset', '{}', 'Reset'),
}
_PLOT_STYLE = {
    'showXAxisLabels': True,
    'showYAxisLabels': True,
    'showLegend': True,
    'legendDisplay': 'floating',
    'isSynced': True,
    'xAxisVal': 'timestamp',
    'sidebarDimension': 240,
}


def _path(value: str, label: str) -> dict[str, Any]:
    return {'value': value, 'enabled': True, 'timestampMethod': 'receiveTime', 'label': label}


def _state_paths(state: str, weight: float = 1.0) -> list[dict[str, Any]]:
    """The state and its trim value (the reference at rest)."""
    shown = state if weight == 1.0 else f'{weight:g} x {state}'
    return [
        _path(f'{qualified(rc.TOPIC_STATE)}.position[{STATE_NAMES.index(state)}]', shown),
        _path(
            f'{qualified(rc.TOPIC_TRIM)}.position[{rc.TRIM_NAMES.index(state)}]', f'{state} trim'
        ),
    ]


def _plot(title: str, paths: list[dict[str, Any]]) -> dict[str, Any]:
    return {'paths': paths, 'foxglovePanelTitle': title, **_PLOT_STYLE}


def loop_plot(loop: loops.Loop) -> dict[str, Any]:
    """The measured states of ``loop``, its setpoint and their trim values."""
    paths = []
    for state, weight in loop.measured.items():
        paths += _state_paths(state, weight)
    paths.insert(1, _path(f'{qualified(loop.topic)}.data', f'{loop.name}_d (setpoint)'))
    return _plot(f'{loop.name} ({loop.unit})', paths)


def _first_step(loop: str) -> float:
    """The first step of ``loop`` in the paper's scenarios (0 if none steps it)."""
    for scenario in SCENARIOS.values():
        for step in scenario.steps:
            if step.loop == loop:
                return step.delta
    return 0.0


def publish_panel(
    loop: loops.Loop, trim: dict[str, float], law: LawDefinition = loops.LAW
) -> dict[str, Any]:
    """A Publish panel for the setpoint of ``loop`` of ``law`` (absolute, SI)."""
    modes = [m.name for m in law.modes if loop.name in m.follows]  # where it is followed
    limit = loop.max_offset / loop.display_factor
    value = round(loop.trim_value(trim) + _first_step(loop.name), 4)
    return {
        'topicName': qualified(loop.topic),
        'datatype': 'std_msgs/msg/Float64',
        'buttonText': f'Publish {loop.name}_d',
        'buttonTooltip': f'absolute {loop.label} setpoint, {loop.unit} ({" or ".join(modes)} '
        f'mode; at most {limit:g} {loop.display_unit} from trim)',
        'advancedView': True,
        'value': json.dumps({'data': value}, indent=2),
        'foxglovePanelTitle': f'{loop.label} setpoint {loop.name}_d ({loop.unit})',
    }


def _split(panels: Sequence[Any], direction: str) -> Any:
    """Panels side by side (``row``) or stacked (``column``), in equal shares."""
    if len(panels) == 1:
        return panels[0]
    return {
        'first': panels[0],
        'second': _split(panels[1:], direction),
        'direction': direction,
        'splitPercentage': 100.0 / len(panels),
    }


def layout(law: LawDefinition = loops.LAW) -> dict[str, Any]:
    """The layout for the loops of ``law`` (default the law the programs fly)."""
    trim = trim_values(paper_trim())
    plots = {f'Plot!{loop.name}': loop_plot(loop) for loop in law.loops}
    plots['Plot!alpha'] = _plot('alpha (rad)', _state_paths('alpha'))
    for index, channel in enumerate(rc.ACTUATOR_NAMES):
        trim_index = rc.TRIM_NAMES.index(channel)
        plots[f'Plot!{channel}'] = _plot(
            f'{channel} (rad)' if channel == 'delta_e' else f'{channel} (-)',
            [
                _path(f'{qualified(rc.TOPIC_ACTUATORS)}.position[{index}]', f'{channel} command'),
                _path(f'{qualified(rc.TOPIC_TRIM)}.position[{trim_index}]', f'{channel} trim'),
            ],
        )
    side = {
        'DiagnosticSummary!health': {
            'topicToRender': rc.TOPIC_DIAGNOSTICS,
            'pinnedIds': [],
            'hardwareIdFilter': '',
            'sortByLevel': True,
            'foxglovePanelTitle': f'health ({rc.TOPIC_DIAGNOSTICS})',
        },
        **{f'Publish!{loop.label}': publish_panel(loop, trim, law) for loop in law.loops},
        'Parameters!gains': {
            'title': 'parameters (/hsv_controller, /gm_tuner)',
            'foxglovePanelTitle': 'parameters',
        },
    }
    services = {
        f'CallService!{key}': {
            'serviceName': service,
            'requestPayload': payload,
            'layout': 'vertical',
            'buttonText': button,
            'foxglovePanelTitle': service,
        }
        for key, (service, payload, button) in SERVICES.items()
    }
    names = list(plots)
    rows = [_split(names[i : i + 2], 'row') for i in range(0, len(names), 2)]
    column = [*side, _split(list(services), 'row')]
    return {
        'configById': {**plots, **side, **services},
        'globalVariables': {},
        'userNodes': {},
        'playbackConfig': {'speed': 1.0},
        'layout': {
            'first': _split(rows, 'column'),
            'second': _split(column, 'column'),
            'direction': 'row',
            'splitPercentage': 68,
        },
    }


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m hsv_bringup.foxglove_layout FILE.json', file=sys.stderr)
        return 2
    with open(argv[0], 'w') as out:
        json.dump(layout(), out, indent=2)
        out.write('\n')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
