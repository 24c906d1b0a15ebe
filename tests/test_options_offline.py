"""``hsv`` options that had no test, through the command itself (no ROS graph needed).

Each option's effect is checked against a second way of getting the same answer: the library
at the same flight condition, the bag read back by another reader, the figure as drawn.
"""

import json

import matplotlib.figure
import pytest
from bag_helpers import write_bag
from cli import assert_one_line_error, run_hsv
from gm_tuner.cascade import run_cascade
from gm_tuner.presets import preset
from hsv_bringup.cli import main
from hsv_sim.dynamics import Model
from hsv_sim.linearize import linearize
from hsv_sim.trim import trim
from hsv_sim.vehicle import model_options


def offline_gains(speed, altitude, variant, preset_name):
    point = trim(speed, altitude, Model(options=model_options(variant)))
    return run_cascade(preset(preset_name), linearize(point)).gains.as_dict()


@pytest.mark.parametrize(
    ('args', 'condition'),
    [
        (('--velocity', '4600', '--altitude', '34000'), (4600.0, 34000.0, 'paper')),
        (('--variant', 'wang-stengel'), (4500.0, 33500.0, 'wang-stengel')),
    ],
    ids=['flight-condition', 'variant'],
)
def test_tune_at_another_flight_condition_and_variant(args, condition):
    result = run_hsv('tune', '--preset', 'paper-published-outer', '--json', *args, check=True)
    gains = json.loads(result.stdout)['gains']
    expected = offline_gains(*condition, 'paper-published-outer')
    assert gains == pytest.approx(expected, rel=1e-9)
    # The condition matters: the default condition gives other inner gains.
    default = offline_gains(4500.0, 33500.0, 'paper', 'paper-published-outer')
    assert abs(gains['k_a_alpha'] - default['k_a_alpha']) > 1e-3


def test_tune_rejects_a_flight_condition_without_trim():
    assert_one_line_error(run_hsv('tune', '--altitude', '79000'), 'no level trim')


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    directory = tmp_path_factory.mktemp('bags') / 'run'
    write_bag(directory, steps=200)
    return directory


def test_bag_export_topics_writes_only_those(bag, tmp_path):
    out = tmp_path / 'csv'
    run_hsv('bag', 'export', bag, '--csv', out, '--topics', '/hsv/cmd/altitude', check=True)
    files = sorted(p.name for p in out.iterdir())
    assert len(files) == 1 and 'altitude' in files[0]
    lines = (out / files[0]).read_text().splitlines()
    assert len(lines) == 1 + 4  # header and the setpoints of steps 0, 50, 100, 150
    assert_one_line_error(
        run_hsv('bag', 'export', bag, '--csv', tmp_path / 'x', '--topics', '/nope'),
        'not in the bag',
    )


def test_plot_title_is_the_figures_title(bag, tmp_path, monkeypatch):
    titles = []
    original = matplotlib.figure.Figure.suptitle

    def spy(figure, text, *args, **kwargs):
        titles.append(text)
        return original(figure, text, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, 'suptitle', spy)
    assert main(['plot', str(bag), '--out', str(tmp_path / 'a'), '--title', 'Flight 7']) == 0
    assert titles and set(titles) == {'Flight 7'}
    titles.clear()
    assert main(['plot', str(bag), '--out', str(tmp_path / 'b')]) == 0
    assert set(titles) == {'run'}  # default: the bag's name
    assert sorted(p.name for p in (tmp_path / 'a').iterdir()) == sorted(
        p.name for p in (tmp_path / 'b').iterdir()
    )
