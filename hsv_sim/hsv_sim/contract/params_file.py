"""ROS 2 parameter files, read the way a node started with ``--params-file FILE`` reads them.

A parameter file maps node names to ``ros__parameters``::

    /**:                      # every node
      ros__parameters:
        use_sim_time: true
    /ns/hsv_controller:       # the node hsv_controller in namespace /ns
      ros__parameters:
        kp_h: 1e-3

The rules are those of rcl's parser and rclpy's node (checked against real nodes in
tests/test_params_file.py):

- a node name is matched against the node's fully qualified name ``/ns/name``; a name
  without a leading slash is taken from the root (``hsv_controller`` = ``/hsv_controller``);
  ``*`` stands for one name token and ``**`` for any number of them (``/**`` matches every
  node, ``/**/hsv_controller`` that node in any namespace);
- keys may nest namespaces (``ns: {hsv_controller: {ros__parameters: ...}}``);
- every matching entry applies, in file order: a later value of a parameter wins;
- nested parameter maps flatten with dots (``group: {a: 1}`` is the parameter ``group.a``);
- plain scalars are typed as rcl types them: ``true``/``yes`` bool, ``2`` and ``0x10``
  integers, ``1e-3`` and ``.5`` doubles (YAML 1.1 would read ``1e-3`` as a string), anything
  quoted a string.

Pure Python (PyYAML), no ROS import: the offline tools read files exactly as the nodes do
without starting DDS. The nodes load a file with rcl's C parser, which rclpy reaches only by
creating a node; rclpy's Python reader, ``rclpy.parameter.parameter_dict_from_yaml_file``,
does not read files as the nodes do: it takes node names only as exact keys (no ``/ns/*`` or
``/**/name`` pattern, no nested namespace keys) and types numbers by YAML 1.1 (``1e-3`` is a
string to it, a double to rcl). Where it applies, it agrees with this reader; both facts are
tested (tests/test_params_file.py).

The nodes' own check of their ``--params-file`` arguments (:func:`exit_on_bad_params_file`)
reads every file with this reader too, so that a file is accepted or refused, with the same
one-line reason, by the commands and the nodes alike.
"""

import os
import re
import sys
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import yaml

from hsv_sim.contract.yaml_file import read_yaml

PARAMETERS_KEY = 'ros__parameters'
_NAME_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')
# rcl reads a plain scalar as an integer (strtol) or a double (strtod) when the whole text
# parses as one; YAML 1.1 differs on exponents without a dot (1e-3) and on underscores.
_INTEGER = re.compile(r'[-+]?(?:0[xX][0-9a-fA-F]+|[0-9]+)\Z')
_DOUBLE = re.compile(
    r'[-+]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?|\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))\Z'
)


class _RclLoader(yaml.SafeLoader):
    """SafeLoader whose plain numbers follow rcl's reading instead of YAML 1.1's."""


_NUMBER_TAGS = ('tag:yaml.org,2002:int', 'tag:yaml.org,2002:float')
_RclLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag not in _NUMBER_TAGS]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_RclLoader.add_implicit_resolver(_NUMBER_TAGS[0], _INTEGER, list('-+0123456789'))
_RclLoader.add_implicit_resolver(_NUMBER_TAGS[1], _DOUBLE, list('-+.0123456789'))


def _construct_integer(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    return int(loader.construct_scalar(node), 0 if 'x' in node.value.lower() else 10)


def _construct_double(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> float:
    return float(
        loader.construct_scalar(node).lower().replace('.inf', 'inf').replace('.nan', 'nan')
    )


_RclLoader.add_constructor(_NUMBER_TAGS[0], _construct_integer)
_RclLoader.add_constructor(_NUMBER_TAGS[1], _construct_double)


def fully_qualified_name(node: str, namespace: str = '/') -> str:
    """``/ns/node`` from a node name and its namespace (``''`` and ``'/'`` are the root).

    Raises ValueError for a namespace that is not a valid ROS name (tokens of letters, digits
    and underscores, not starting with a digit).
    """
    tokens = [token for token in str(namespace).strip('/').split('/') if token]
    bad = [token for token in tokens if not _NAME_TOKEN.fullmatch(token)]
    if bad or '//' in str(namespace):
        raise ValueError(f'invalid namespace {namespace!r}: use names like /vehicle_1')
    return '/' + '/'.join([*tokens, node])


def is_parameter_document(document: object) -> bool:
    """True if a YAML document has the shape of a ROS 2 parameter file (some entry, maybe under
    namespace keys, holds ``ros__parameters``)."""
    if not isinstance(document, dict):
        return False
    return any(
        isinstance(value, dict) and (PARAMETERS_KEY in value or is_parameter_document(value))
        for value in document.values()
    )


def name_matches(pattern: str, fully_qualified: str) -> bool:
    """True if the parameter-file node name ``pattern`` applies to the node ``/ns/name``."""
    tokens = pattern.strip('/').split('/')
    regex = ''.join(
        '(?:/[^/]+)*' if token == '**' else '/[^/]+' if token == '*' else '/' + re.escape(token)
        for token in tokens
    )
    return re.fullmatch(regex, fully_qualified) is not None


def _flatten(parameters: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    flat = {}
    for name, value in parameters.items():
        key = f'{prefix}{name}'
        if isinstance(value, dict):
            flat.update(_flatten(value, prefix=f'{key}.'))
        else:
            flat[key] = value
    return flat


_NODE_PATTERN = re.compile(
    r'/?(\*\*|\*|[A-Za-z_][A-Za-z0-9_]*)(/(\*\*|\*|[A-Za-z_][A-Za-z0-9_]*))*'
)


def _entry_name(name: str, number: int) -> str:
    """How a message names an entry of a file: its key if it is a node name (pattern), else
    only its place; a message never quotes what else the file holds (it may be any file,
    /etc/shadow given by mistake or by a hostile caller)."""
    if _NODE_PATTERN.fullmatch(name) and len(name) <= 200:
        return repr(name)
    return f'entry {number} (not a node name)'


def _entries(
    document: Mapping[Any, Any], where: str, prefix: str = ''
) -> Iterator[tuple[str, dict[str, Any]]]:
    """(node name, parameters) for every entry of the document, in file order."""
    for number, (key, value) in enumerate(document.items(), start=1):
        name = f'{prefix}/{str(key).strip("/")}' if prefix else str(key)
        if not isinstance(value, dict):
            raise ValueError(
                f'{where} is not a ROS 2 parameter file: {_entry_name(name, number)} holds '
                f'a {type(value).__name__}; expected a map of node name (such as /**) '
                f'-> {{{PARAMETERS_KEY}: ...}}'
            )
        if PARAMETERS_KEY in value:
            parameters = value[PARAMETERS_KEY]
            if not isinstance(parameters, dict):
                raise ValueError(
                    f'{where}: {PARAMETERS_KEY} of {_entry_name(name, number)} is not a map'
                )
            yield name, _flatten(parameters)
        else:
            yield from _entries(value, where, prefix=name)


def read_parameter_file(
    path: str | os.PathLike, what: str = 'parameter file'
) -> list[tuple[str, dict[str, Any]]]:
    """[(node name pattern, {parameter: value})] of a ROS 2 parameter file, in file order.

    Raises ValueError naming ``what``, the path and the reason for a missing, unreadable or
    malformed file (not YAML, not a map of node names to ``ros__parameters``).
    """
    document = read_yaml(path, what, loader=_RclLoader)
    where = f'{what} {path}'
    if not isinstance(document, dict) or not document:
        raise ValueError(
            f'{where} is not a ROS 2 parameter file: expected a map of node names '
            f'(e.g. /** or /ns/node) to {PARAMETERS_KEY}'
        )
    return list(_entries(document, where))


def node_parameters(
    path: str | os.PathLike, node: str, namespace: str = '/', what: str = 'parameter file'
) -> dict[str, Any]:
    """The parameters that the node ``node`` in ``namespace`` takes from the file ``path``.

    Every entry whose name matches the node applies, in file order. Raises ValueError (see
    :func:`read_parameter_file`), also when no entry of the file applies to the node.
    """
    fully_qualified = fully_qualified_name(node, namespace)
    entries = read_parameter_file(path, what)
    parameters = {}
    matched = False
    for pattern, values in entries:
        if name_matches(pattern, fully_qualified):
            parameters.update(values)
            matched = True
    if not matched:
        names = [pattern for pattern, _ in entries]
        raise ValueError(
            f'{what} {path} has no parameters for node {fully_qualified} (entries: {names})'
        )
    return parameters


def ros_params_files(argv: Sequence[str]) -> list[str]:
    """The paths after each ``--params-file`` of the ROS arguments in ``argv``."""
    paths = []
    in_ros_args = False
    arguments = iter(argv)
    for argument in arguments:
        if argument == '--ros-args':
            in_ros_args = True
        elif argument == '--':
            in_ros_args = False
        elif in_ros_args and argument == '--params-file':
            paths.append(next(arguments, ''))
    return paths


def check_params_files(argv: Sequence[str]) -> None:
    """ValueError naming the first ``--params-file`` of ``argv`` that rcl could not load (missing,
    unreadable, not YAML, not a map of node name -> parameters), with the reason.

    rcl would stop the node with a traceback and no line number; the node's ``main()`` reads
    each file first with :func:`read_parameter_file` (the reader of every command), so that the
    user reads one line.
    """
    for path in ros_params_files(argv):
        read_parameter_file(path)


def exit_on_bad_params_file(name: str, argv: Sequence[str] | None = None) -> None:
    """Print ``name: error: ...`` and exit with code 2 if a parameter file of ``argv`` (default
    sys.argv) cannot be loaded."""
    try:
        check_params_files(sys.argv if argv is None else argv)
    except ValueError as exc:
        print(f'{name}: error: {exc}', file=sys.stderr, flush=True)
        raise SystemExit(2) from None
