"""Validation of user setpoints (absolute theta_d rad, h_d m, V_d m/s).

The cascade is a linear design about the trim point: a setpoint far from the trim drives the
vehicle out of the region where the design (and the aerodynamic fit) holds, so it is rejected
with the reason instead of being flown.
"""

import math

from hsv_controller import loops
from hsv_controller.loops import LawDefinition


def check_setpoint(
    loop: str, value: object, trim_value: float, law: LawDefinition = loops.LAW
) -> float:
    """``value`` as a float if acceptable for ``loop`` of ``law`` about ``trim_value``, else
    ValueError."""
    if loop not in law.loop_names:
        raise ValueError(f'unknown setpoint {loop!r}; choose one of {list(law.loop_names)}')
    definition = law.loop(loop)  # its largest accepted distance from trim (max_offset)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'{loop} setpoint must be a number, not {value!r}')
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{loop} setpoint must be finite, not {value}')
    offset = value - trim_value
    if abs(offset) > definition.max_offset:
        unit = definition.unit
        raise ValueError(
            f'{loop} setpoint {value:g} {unit} is {offset:+g} {unit} from trim '
            f'{trim_value:g} {unit}; at most {definition.max_offset:g} {unit} is accepted'
        )
    return value
