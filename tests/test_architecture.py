"""The layers of docs/architecture.md, read from the source: every import of every module of the
five packages is parsed with the ast module (deferred imports inside functions included) and
checked against the rules of the layer the module's path puts it in.

Layers, bottom up: the contract (``hsv_sim.contract``), the numerics (the package tops of
hsv_bag, hsv_sim, hsv_controller and gm_tuner), the ROS glue (every ``ros``
subpackage), the application (hsv_bringup's top) and the CLI (``hsv_bringup.cli``). The rules
and the import graph are those docs/architecture.py draws the picture from.
"""

import importlib.util
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
_SPEC = importlib.util.spec_from_file_location('architecture', ROOT / 'docs' / 'architecture.py')
architecture = importlib.util.module_from_spec(_SPEC)
_SPEC.loader.exec_module(architecture)
LAYERS = architecture.LAYERS
MAY_IMPORT_ROS = architecture.MAY_IMPORT_ROS
PACKAGES = architecture.PACKAGES
imports = architecture.imports
layer_of = architecture.layer_of
violations = architecture.violations


MODULES = architecture.modules()


def test_every_layer_holds_modules_and_every_module_a_layer():
    layers = {name: layer_of(name) for name in MODULES}
    assert set(layers.values()) == set(LAYERS)
    assert 'hsv_sim.ros.plant_node' in MODULES and layers['hsv_sim.ros.plant_node'] == 'glue'
    assert layers['hsv_sim.contract.interface'] == 'contract'
    assert layers['hsv_sim.dynamics'] == layers['hsv_bag.reader'] == 'numerics'


@pytest.mark.parametrize('module', sorted(MODULES))
def test_imports_follow_the_layers(module):
    path = MODULES[module]
    assert violations(module, path.read_text(), path.name == '__init__.py') == []


def test_every_node_entry_point_is_glue_or_cli():
    """The console scripts of every setup.py start a module of the glue or of the CLI."""
    targets = {}
    for folder in PACKAGES.values():
        text = (folder / 'setup.py').read_text()
        for script, target in re.findall(r"'(\w+) = ([\w.]+):main'", text):
            targets[script] = target
    assert {'hsv', 'hsv_plant', 'hsv_controller', 'gm_tuner'} <= set(targets)
    for script, target in targets.items():
        assert target in MODULES, (script, target)
        assert layer_of(target) in MAY_IMPORT_ROS, (script, target)


@pytest.mark.parametrize(
    ('module', 'source', 'expected'),
    [
        ('hsv_sim.dynamics', 'import rclpy', 'a ROS module in the numerics layer'),
        ('hsv_sim.trim', 'def f():\n    from sensor_msgs.msg import JointState', 'ROS module'),
        ('hsv_bag.reader', 'def f():\n    import rclpy.serialization', 'ROS module'),
        ('hsv_bag.cdr', 'def f():\n    from rclpy.serialization import serialize_message', 'ROS'),
        ('hsv_controller.gains', 'from hsv_sim.ros import runtime', 'the glue layer'),
        ('hsv_sim.contract.interface', 'from hsv_sim import dynamics', 'the numerics layer'),
        ('hsv_bringup.report', 'from hsv_bringup.cli import trim', 'the cli layer'),
        ('hsv_bringup.report', 'from .cli.trim import main', 'the cli layer'),
        ('hsv_sim.trim', 'from hsv_controller import gains', 'the later package'),
        ('hsv_bringup.figures', 'import rclpy', 'a ROS module in the application layer'),
    ],
)
def test_a_broken_rule_is_reported(module, source, expected):
    """The checker finds each kind of violation (its silence on the tree means something)."""
    found = violations(module, source)
    assert any(expected in each for each in found), found


def test_the_bag_library_keeps_rclpy_in_its_glue():
    """The serializer is imported inside hsv_bag.ros.messages' functions: the checker sees it."""

    def imported(module):
        return [name for name, _ in imports(module, MODULES[module].read_text())]

    assert layer_of('hsv_bag.ros.messages') == 'glue'
    assert any(name.startswith('rclpy') for name in imported('hsv_bag.ros.messages'))
    assert layer_of('hsv_bag.cdr') == 'numerics'
    assert not any(name.startswith('rclpy') for name in imported('hsv_bag.cdr'))
