"""Typed node parameters for the bag nodes: a wrong type is a one-line BagError, not a crash.

Declared with dynamic typing (:func:`hsv_sim.ros_common.declare`), so that ``-p rate:=2``
(an integer) is accepted for a float and ``-p rate:=fast`` gets a clear message.
"""

from rclpy.parameter import Parameter

from hsv_sim import ros_common as rc
from hsv_sim.bag.errors import BagError


def parameter(node, name, default, kind, description=''):
    """Declare ``name`` and return its value as ``kind``: 'float', 'int', 'str', 'bool' or
    'str list' (an empty list and the default's blanks give [])."""
    value = rc.declare(node, name, default, description).value
    found = node.get_parameter(name).type_
    if kind == 'int':
        if found != Parameter.Type.INTEGER:
            raise BagError(f'parameter {name} must be an integer, not {found.name.lower()}')
        return int(value)
    if kind == 'str list':
        if found == Parameter.Type.STRING_ARRAY:
            return [str(v) for v in value if str(v)]
        if found in (Parameter.Type.NOT_SET,) or (hasattr(value, '__len__') and not len(value)):
            return []
        raise BagError(f'parameter {name} must be a list of strings, not {found.name.lower()}')
    try:
        return rc.typed_value(node.get_parameter(name), kind)
    except ValueError as exc:
        raise BagError(str(exc)) from None
