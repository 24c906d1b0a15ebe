"""ros2_ws/src/hsv_bringup/launch/hsv.launch.py: imported with ROS 2 launch where it exists;
here (no launch wheels) checked statically, and run against stand-ins for the launch modules
to check what it would start: each node's executable and its parameter files."""

import ast
import importlib.util
import sys
import types

import pytest
from container_helpers import CONFIG, console_scripts
from hsv_bringup.ros import config_files

LAUNCH_FILE = config_files.SOURCE_SHARE / 'launch' / config_files.LAUNCH_FILE
NODES = ('hsv_plant', 'hsv_controller', 'gm_tuner', 'hsv_recorder', 'hsv_foxglove')


def load_launch_module():
    spec = importlib.util.spec_from_file_location('hsv_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_imports_with_ros2_launch():
    missing = [name for name in ('launch', 'launch_ros') if importlib.util.find_spec(name) is None]
    if missing:
        pytest.skip(
            f'{" and ".join(missing)} not installed: ROS 2 launch has no PyPI wheels, so the '
            'launch file is checked statically and against stand-ins here; it imports in the '
            'container (ros:jazzy-ros-base)'
        )
    from launch import LaunchDescription

    assert isinstance(load_launch_module().generate_launch_description(), LaunchDescription)


def test_references_only_existing_executables_and_files():
    """Without importing launch: every node(package, executable, ...) is a console script of
    that package, and every .yaml named exists in config/."""
    scripts = console_scripts()
    tree = ast.parse(LAUNCH_FILE.read_text())
    # Parts of an f-string ('.yaml' of f'schedule_{name}.yaml') are no file names.
    parts = {id(v) for n in ast.walk(tree) if isinstance(n, ast.JoinedStr) for v in n.values}
    nodes = []
    for node in ast.walk(tree):
        if id(node) in parts:
            continue
        if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'node':
            nodes.append(tuple(argument.value for argument in node.args[:2]))
        if isinstance(node, ast.Constant) and str(node.value).endswith('.yaml'):
            assert (CONFIG / node.value).is_file(), f'{node.value} is not in {CONFIG}'
    assert sorted(executable for _, executable in nodes) == sorted(NODES)
    for package, executable in nodes:
        assert scripts[executable][0] == package, (package, executable)


class StandIn:
    """Records how a launch class was called."""

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs


@pytest.fixture
def launch_stand_ins(monkeypatch):
    """Modules for every ``from launch... import X`` of the launch file, X a StandIn class."""
    tree = ast.parse(LAUNCH_FILE.read_text())
    classes = {}
    modules = {}
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            parts = node.module.split('.')
            for depth in range(1, len(parts) + 1):
                name = '.'.join(parts[:depth])
                if name not in modules:
                    modules[name] = types.ModuleType(name)
                    monkeypatch.setitem(sys.modules, name, modules[name])
            for alias in node.names:
                classes[alias.name] = type(alias.name, (StandIn,), {})
                setattr(modules[node.module], alias.name, classes[alias.name])
    return classes


def config_name(substitution, classes):
    """'x.yaml' of PathJoinSubstitution([FindPackageShare('hsv_bringup'), 'config', 'x.yaml'])."""
    assert isinstance(substitution, classes['PathJoinSubstitution'])
    share, directory, name = substitution.args[0]
    assert isinstance(share, classes['FindPackageShare']) and share.args == ('hsv_bringup',)
    assert directory == 'config'
    return name


def launched(classes, **given):
    """({argument: default}, {executable: Node}) of the launch file run with ``given``
    arguments: OpaqueFunction entities called with a context holding them."""
    entities = load_launch_module().generate_launch_description().args[0]
    arguments = {
        e.args[0]: e.kwargs['default_value']
        for e in entities
        if isinstance(e, classes['DeclareLaunchArgument'])
    }
    context = types.SimpleNamespace(launch_configurations={**arguments, **given})
    for entity in list(entities):
        if isinstance(entity, classes['OpaqueFunction']):
            entities.extend(entity.kwargs['function'](context))
    nodes = {e.kwargs['executable']: e for e in entities if isinstance(e, classes['Node'])}
    return arguments, nodes


def node_files(node, arguments, classes):
    """Names of the config/ files and paths of the other files that ``node`` loads."""
    names = []
    for parameter in node.kwargs['parameters']:
        if isinstance(parameter, classes['LaunchConfiguration']):
            names.append(config_name(arguments[parameter.args[0]], classes))
        elif isinstance(parameter, classes['PathJoinSubstitution']):
            names.append(config_name(parameter, classes))
        elif isinstance(parameter, str):
            names.append(parameter)
        else:
            assert isinstance(parameter, dict), parameter  # launch arguments, no file
    return names


def test_starts_the_nodes_with_the_bringup_parameter_files(launch_stand_ins):
    classes = launch_stand_ins
    arguments, nodes = launched(classes)
    assert sorted(nodes) == sorted(NODES)

    def files(node):
        for parameter in nodes[node].kwargs['parameters']:
            if isinstance(parameter, dict):  # a dict of launch arguments
                for value in parameter.values():
                    value = value.args[0] if isinstance(value, classes['ParameterValue']) else value
                    assert value.args[0] in arguments
        return node_files(nodes[node], arguments, classes)

    for node in NODES:
        assert nodes[node].kwargs['name'] == node
        assert files(node) == [path.name for path in config_files.params_files(node)], node
    # The recorder only with record:=true; the plant's time from the launch arguments.
    condition = nodes['hsv_recorder'].kwargs['condition']
    assert condition.args[0].args == ('record',) and arguments['record'] == 'false'
    condition = nodes['hsv_foxglove'].kwargs['condition']
    assert condition.args[0].args == ('foxglove',) and arguments['foxglove'] == 'false'
    assert arguments['time_mode'] == 'lockstep'


@pytest.mark.parametrize(
    ('schedule', 'loaded'),
    [
        ('none', []),
        ('default', [config_files.schedule_file('default').name]),
        ('/data/my_schedule.yaml', ['/data/my_schedule.yaml']),
        ('schedule.yaml', ['schedule.yaml']),
    ],
)
def test_schedule_argument_adds_its_file_after_the_controllers_gains(
    launch_stand_ins, schedule, loaded
):
    classes = launch_stand_ins
    arguments, nodes = launched(classes, schedule=schedule)
    # By default no schedule: the paper's scenario with its fixed gains.
    assert arguments['schedule'] == 'none'
    controller = [path.name for path in config_files.params_files('hsv_controller')]
    assert node_files(nodes['hsv_controller'], arguments, classes) == controller + loaded
    for other in set(NODES) - {'hsv_controller'}:
        expected = [path.name for path in config_files.params_files(other)]
        assert node_files(nodes[other], arguments, classes) == expected, other
