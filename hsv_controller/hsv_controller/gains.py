"""Controller gains, their bounds, and the gains file (docs/control_law.md).

The gains and their units are those of a law's definition (:mod:`hsv_controller.loops`,
:func:`gain_units`); the paper's: k_a_alpha rad/rad, k_a_q rad/(rad/s), kp_theta rad/rad,
ki_theta 1/s, kp_h rad/m, kd_h rad/(m/s), ki_h rad/(m s), kp_v 1/(m/s), kd_v 1/(m/s^2),
ki_v 1/m. All act as negative feedback with positive values.

The gains file is a ROS 2 parameter file, the format the controller node loads at start
(any node name that applies to the controller: ``hsv_controller``, ``/ns/hsv_controller``,
``/**``; see :mod:`hsv_sim.contract.params_file`)::

    hsv_controller:
      ros__parameters:
        k_a_alpha: 4.0368
        ...
"""

import math
import os
import pathlib
from collections.abc import Mapping
from typing import Any

import yaml
from hsv_sim.contract.params_file import fully_qualified_name, node_parameters

from hsv_controller import loops
from hsv_controller.loops import LawDefinition
from hsv_sim import paper_values

NODE_NAME = 'hsv_controller'
# |gain| above this is a typo, not a design: reject it (a sign error is allowed, so that users
# can study it, and the simulation's envelope protection catches the divergence).
GAIN_LIMIT = 1.0e3


class Gains:
    """The gains of a law (:class:`hsv_controller.loops.LawDefinition`, default
    :data:`hsv_controller.loops.LAW`), by name; missing ones are zero. Immutable;
    ``gains['kp_h']`` reads one, :meth:`replace` makes a changed copy, ``gains.law`` is the law
    they belong to (the controller, the tuner and the linear analysis run that law)."""

    __slots__ = ('_hash', '_law', '_values')
    _hash: int | None
    _law: LawDefinition
    _values: dict[str, float]

    def __init__(self, law: LawDefinition | None = None, /, **values: float) -> None:
        law = loops.LAW if law is None else law
        names = law.gain_names
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ValueError(f'unknown gain name(s) {unknown}; known: {list(names)}')
        for name, value in values.items():
            check_gain(name, value)
        object.__setattr__(self, '_law', law)
        object.__setattr__(self, '_values', {name: values.get(name, 0.0) for name in names})
        object.__setattr__(self, '_hash', None)

    def __getitem__(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise KeyError(f'no gain {name!r}; known: {list(self._values)}') from None

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError('Gains are immutable; use replace()')

    def __eq__(self, other: object) -> bool:
        return (
            isinstance(other, Gains)
            and self._values == other._values
            and (self._law is other._law or self._law == other._law)
        )

    def __hash__(self) -> int:
        # Made once: the tuner looks the same gains up in its memos thousands of times.
        if self._hash is None:
            object.__setattr__(self, '_hash', hash(tuple(self._values.items())))
        return self._hash  # type: ignore[return-value]

    def __repr__(self) -> str:
        return 'Gains(' + ', '.join(f'{k}={v!r}' for k, v in self._values.items()) + ')'

    def __reduce__(self) -> tuple[Any, ...]:
        return (_gains_from_mapping, (self._law, dict(self._values)))

    @property
    def law(self) -> LawDefinition:
        """The law these gains belong to."""
        return self._law

    @property
    def names(self) -> tuple[str, ...]:
        """The gains' names, in the law's order."""
        return self._law.gain_names

    def replace(self, **changes: float) -> 'Gains':
        if not changes.keys() <= self._values.keys():
            return Gains(self._law, **{**self._values, **changes})  # names the unknown ones
        # Only the changed values are checked: the others were when these gains were made
        # (the tuner replaces one gain at a time, thousands of times per design).
        for name, value in changes.items():
            check_gain(name, value)
        changed = object.__new__(Gains)
        object.__setattr__(changed, '_law', self._law)
        object.__setattr__(changed, '_values', {**self._values, **changes})
        object.__setattr__(changed, '_hash', None)
        return changed

    def as_dict(self) -> dict[str, float]:
        return {name: float(value) for name, value in self._values.items()}

    def values(self) -> Mapping[str, float]:
        """The gains as a read-only view {name: value} (the law's hot path reads it)."""
        return self._values  # not copied: the law reads it every sample; do not modify

    @classmethod
    def from_mapping(
        cls, mapping: Mapping[str, float], law: LawDefinition | None = None
    ) -> 'Gains':
        """Gains from a mapping; unknown names are an error (a misspelt gain must not vanish)."""
        return cls(law, **dict(mapping))


def _gains_from_mapping(law: LawDefinition, mapping: Mapping[str, float]) -> Gains:
    return Gains(law, **mapping)


def gain_names(law: LawDefinition | None = None) -> tuple[str, ...]:
    """The gains' names of ``law`` (default loops.LAW), augmentation first, then loop by loop."""
    return (loops.LAW if law is None else law).gain_names


def gain_units(law: LawDefinition | None = None) -> dict[str, str]:
    """{gain name: unit} of ``law`` (default loops.LAW)."""
    return (loops.LAW if law is None else law).gain_units


def check_gain(name: str, value: object) -> None:
    """Raise ValueError unless ``value`` is a finite real number with |value| <= GAIN_LIMIT."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f'gain {name} must be a number, not {type(value).__name__} {value!r}')
    if not math.isfinite(value):
        raise ValueError(f'gain {name} must be finite, not {value}')
    if abs(value) > GAIN_LIMIT:
        raise ValueError(
            f'gain {name} = {value:g} is out of bounds [-{GAIN_LIMIT:g}, {GAIN_LIMIT:g}]'
        )


def paper_gains(law: LawDefinition | None = None) -> Gains:
    """The paper's gains on ``law`` (default loops.LAW): a gain the paper has not is zero."""
    law = loops.LAW if law is None else law
    return Gains(law, **{k: v for k, v in paper_values.GAINS.items() if k in law.gain_names})


# The paper's gains on the law the programs fly (a loop added to loops.LAW has zero gains).
PAPER_GAINS = paper_gains()


def load_gains(
    path: str | os.PathLike, base: 'Gains | None' = None, namespace: str = '/'
) -> 'Gains':
    """Gains from a ROS 2 parameter file, read as the controller node reads it.

    The entries that apply to the node ``hsv_controller`` in ``namespace`` (``hsv_controller``,
    ``/ns/hsv_controller``, ``/**``, ...; :mod:`hsv_sim.contract.params_file`) give the gains; other
    parameters are left to the node. Gains absent from the file keep their value in ``base``
    (default: zero gains of loops.LAW), whose law they belong to.
    Raises ValueError with the path and the reason for a missing, unreadable or malformed
    file, or one that sets none of the gains.
    """
    base = Gains() if base is None else base
    parameters = node_parameters(path, NODE_NAME, namespace, what='gains file')
    gains = {name: value for name, value in parameters.items() if name in base.names}
    if not gains:
        raise ValueError(
            f'gains file {path} sets none of the gains {list(base.names)} for node '
            f'{fully_qualified_name(NODE_NAME, namespace)}'
        )
    try:
        return base.replace(**gains)
    except ValueError as exc:
        raise ValueError(f'gains file {path}: {exc}') from None


def gains_document(gains: 'Gains', extra_parameters: dict | None = None) -> dict:
    """The parameter-file document for ``gains`` (and any other controller parameters)."""
    parameters = {**gains.as_dict(), **(extra_parameters or {})}
    return {NODE_NAME: {'ros__parameters': parameters}}


def save_gains(
    path: str | os.PathLike, gains: 'Gains', extra_parameters: dict | None = None
) -> None:
    """Write ``gains`` as a ROS 2 parameter file that the controller node loads."""
    text = yaml.safe_dump(gains_document(gains, extra_parameters), sort_keys=False)
    pathlib.Path(path).write_text(text)
