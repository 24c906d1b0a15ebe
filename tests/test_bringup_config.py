"""The bringup parameter files (ros2_ws/src/hsv_bringup/config) and hsv_bringup.ros.config_files,
the one place that the container, the launch file and `hsv up` take them from."""

import pathlib
import xml.etree.ElementTree as ET

import pytest
from container_helpers import CONFIG, file_parameters
from hsv_bringup.ros import config_files, exposure
from hsv_controller.gains import PAPER_GAINS, load_gains

# The replay publishes /clock itself; the plant owns simulation time. The Foxglove bridge
# takes simulation time from the stamps it forwards: following /clock would make it a reader
# of the lockstep loop with nobody watching.
OWN_CLOCK = {'hsv_plant', 'hsv_replay', 'hsv_foxglove'}


def test_every_file_holds_the_parameters_of_its_node():
    nodes = {name: node for node, name in config_files.NODE_PARAMS.items()}
    for preset in config_files.gains_presets():
        nodes[config_files.gains_file(preset).name] = 'hsv_controller'
    for name in config_files.schedule_names():
        nodes[config_files.schedule_file(name).name] = 'hsv_controller'
    assert sorted(nodes) == sorted(p.name for p in CONFIG.glob('*.yaml'))
    for name, node in nodes.items():
        assert list(file_parameters(CONFIG / name)) == [node], name


def test_nodes_other_than_the_clock_sources_run_on_simulation_time():
    for node, name in config_files.NODE_PARAMS.items():
        use_sim_time = file_parameters(CONFIG / name)[node].get('use_sim_time', False)
        assert use_sim_time is (node not in OWN_CLOCK), node


def test_paper_gains_preset_is_the_published_gains():
    assert 'paper' in config_files.gains_presets()
    assert load_gains(config_files.gains_file('paper')) == PAPER_GAINS


def test_plant_and_controller_share_the_control_period():
    plant = file_parameters(config_files.node_params_file('hsv_plant'))['hsv_plant']
    controller = file_parameters(config_files.node_params_file('hsv_controller'))
    assert plant['control_period'] == controller['hsv_controller']['control_period']


def test_files_are_found_in_the_source_tree_without_an_ament_index(monkeypatch):
    monkeypatch.delenv('AMENT_PREFIX_PATH', raising=False)
    assert config_files.share_directory() == config_files.SOURCE_SHARE
    assert config_files.node_params_file('hsv_plant') == CONFIG / 'plant.yaml'
    assert config_files.launch_file().name == 'hsv.launch.py'


def test_unknown_names_say_what_exists():
    with pytest.raises(FileNotFoundError, match='gains_paper.yaml'):
        config_files.gains_file('nonexistent')
    with pytest.raises(ValueError, match='hsv_plant'):
        config_files.node_params_file('nonexistent')
    with pytest.raises(FileNotFoundError, match='no launch file'):
        config_files.launch_file('nonexistent.launch.py')


@pytest.mark.parametrize(
    'profile',
    [
        config_files.share_directory() / 'config' / exposure.LOOPBACK_PROFILE,
        pathlib.Path(__file__).resolve().parents[1] / 'docker' / 'fastdds_udp.xml',
    ],
    ids=['loopback', 'containers'],
)
def test_the_fast_dds_profiles_have_writers_announce_what_they_hold_every_100_ms(profile):
    """A sample a reader missed is re-sent only after the writer's next heartbeat; at Fast DDS's
    default 3 s a lockstep run has overwritten it in its 1000-deep history long before (a
    recorded run lost 622-4034 of 30 000 messages under load, none with 100 ms)."""
    tree = ET.parse(profile)
    ns = {'p': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    writers = [
        w for w in tree.findall('p:data_writer', ns) if w.get('is_default_profile') == 'true'
    ]
    assert len(writers) == 1
    period = writers[0].find('p:times/p:heartbeatPeriod', ns)
    seconds = int(period.find('p:sec', ns).text) + int(period.find('p:nanosec', ns).text) * 1e-9
    assert seconds == pytest.approx(0.1)
