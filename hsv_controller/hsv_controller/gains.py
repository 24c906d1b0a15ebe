"""Controller gains, their bounds, and the gains file (docs/control_law.md).

Units: k_a_alpha rad/rad, k_a_q rad/(rad/s), kp_theta rad/rad, ki_theta 1/s, kp_h rad/m,
kd_h rad/(m/s), ki_h rad/(m s), kp_v 1/(m/s), kd_v 1/(m/s^2), ki_v 1/m. All act as negative
feedback with positive values.

The gains file is a ROS 2 parameter file, the format the controller node loads at start
(any node name that applies to the controller: ``hsv_controller``, ``/ns/hsv_controller``,
``/**``; see :mod:`hsv_sim.params_file`)::

    hsv_controller:
      ros__parameters:
        k_a_alpha: 4.0368
        ...
"""

import dataclasses
import math
import pathlib

import yaml
from hsv_sim.params_file import fully_qualified_name, node_parameters

from hsv_sim import paper_values

NODE_NAME = 'hsv_controller'
# |gain| above this is a typo, not a design: reject it (a sign error is allowed, so that users
# can study it, and the simulation's envelope protection catches the divergence).
GAIN_LIMIT = 1.0e3


@dataclasses.dataclass(frozen=True)
class Gains:
    """The ten gains of the cascaded law; missing ones are zero."""

    k_a_alpha: float = 0.0
    k_a_q: float = 0.0
    kp_theta: float = 0.0
    ki_theta: float = 0.0
    kp_h: float = 0.0
    kd_h: float = 0.0
    ki_h: float = 0.0
    kp_v: float = 0.0
    kd_v: float = 0.0
    ki_v: float = 0.0

    def __post_init__(self):
        for name in GAIN_NAMES:
            check_gain(name, getattr(self, name))

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    def as_dict(self):
        return {name: float(getattr(self, name)) for name in GAIN_NAMES}

    @classmethod
    def from_mapping(cls, mapping):
        """Gains from a mapping; unknown names are an error (a misspelt gain must not vanish)."""
        unknown = sorted(set(mapping) - set(GAIN_NAMES))
        if unknown:
            raise ValueError(f'unknown gain name(s) {unknown}; known: {list(GAIN_NAMES)}')
        return cls(**{name: mapping[name] for name in mapping})


GAIN_NAMES = tuple(field.name for field in dataclasses.fields(Gains))


def check_gain(name, value):
    """Raise ValueError unless ``value`` is a finite real number with |value| <= GAIN_LIMIT."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'gain {name} must be a number, not {type(value).__name__} {value!r}')
    if not math.isfinite(value):
        raise ValueError(f'gain {name} must be finite, not {value}')
    if abs(value) > GAIN_LIMIT:
        raise ValueError(
            f'gain {name} = {value:g} is out of bounds [-{GAIN_LIMIT:g}, {GAIN_LIMIT:g}]'
        )


PAPER_GAINS = Gains(**paper_values.GAINS)


def load_gains(path, base=Gains(), namespace='/'):
    """Gains from a ROS 2 parameter file, read as the controller node reads it.

    The entries that apply to the node ``hsv_controller`` in ``namespace`` (``hsv_controller``,
    ``/ns/hsv_controller``, ``/**``, ...; :mod:`hsv_sim.params_file`) give the gains; other
    parameters are left to the node. Gains absent from the file keep their value in ``base``.
    Raises ValueError with the path and the reason for a missing, unreadable or malformed
    file, or one that sets none of the gains.
    """
    parameters = node_parameters(path, NODE_NAME, namespace, what='gains file')
    gains = {name: value for name, value in parameters.items() if name in GAIN_NAMES}
    if not gains:
        raise ValueError(
            f'gains file {path} sets none of the gains {list(GAIN_NAMES)} for node '
            f'{fully_qualified_name(NODE_NAME, namespace)}'
        )
    try:
        return base.replace(**gains)
    except ValueError as exc:
        raise ValueError(f'gains file {path}: {exc}') from None


def gains_document(gains, extra_parameters=None):
    """The parameter-file document for ``gains`` (and any other controller parameters)."""
    parameters = {**gains.as_dict(), **(extra_parameters or {})}
    return {NODE_NAME: {'ros__parameters': parameters}}


def save_gains(path, gains, extra_parameters=None):
    """Write ``gains`` as a ROS 2 parameter file that the controller node loads."""
    text = yaml.safe_dump(gains_document(gains, extra_parameters), sort_keys=False)
    pathlib.Path(path).write_text(text)
