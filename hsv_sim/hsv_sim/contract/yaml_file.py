"""Reading the project's YAML files (gains, regions, parameters) with one-line errors.

Every error names the file and the place (line and column, or byte offset). What a file may
expand to is bounded: these files are a few kilobytes of plain maps, so a file of more than
MAX_BYTES, or one whose aliases (``*name``) expand it to more than MAX_NODES nodes (the "billion
laughs" bomb: ten lines that expand to 10^9 items when walked), is refused before it is read.
"""

import os
import pathlib
from typing import Any

import yaml

MAX_BYTES = 1_000_000
MAX_NODES = 100_000


def read_yaml(path: str | os.PathLike, what: str, loader: type = yaml.SafeLoader) -> Any:
    """The document in the YAML file ``path``; ValueError naming ``what`` (e.g. 'gains file'),
    the path and the reason when the file is missing, unreadable or not valid YAML.

    loader: the PyYAML loader class (hsv_sim.contract.params_file types numbers as rcl does).
    """
    path = pathlib.Path(path)
    try:
        with path.open('rb') as file:
            data = file.read(MAX_BYTES + 1)
    except OSError as exc:
        raise ValueError(f'cannot read {what} {path}: {exc.strerror}') from None
    if len(data) > MAX_BYTES:
        raise ValueError(f'{what} {path} is larger than {MAX_BYTES} bytes: refused')
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError as exc:
        line = data.count(b'\n', 0, exc.start) + 1
        raise ValueError(
            f'{what} {path} is not UTF-8 text: byte 0x{data[exc.start]:02x} at offset '
            f'{exc.start} (line {line})'
        ) from None
    try:
        # One parse: the composed graph is checked, then constructed (yaml.load's steps).
        reader = loader(text)
        try:
            root = _composed(reader, what, path)
            _check_expansion(root, what, path)
            return None if root is None else reader.construct_document(root)
        finally:
            reader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, 'problem_mark', None)
        where = f' (line {mark.line + 1}, column {mark.column + 1})' if mark else ''
        reason = getattr(exc, 'problem', None) or str(exc).splitlines()[0]
        raise ValueError(f'{what} {path} is not valid YAML: {reason}{where}') from None


def _composed(reader: Any, what: str, path: object) -> Any:
    """The node graph of the loader's one document (None: an empty file)."""
    try:
        return reader.get_single_node()
    except RecursionError:
        raise ValueError(f'{what} {path} is nested too deeply: refused') from None


def _check_expansion(root: Any, what: str, path: object) -> None:
    """ValueError if the document ``root`` (its composed graph), its aliases expanded, holds
    more than MAX_NODES nodes (counted over the graph, each anchored node once: linear in the
    file)."""
    expanded: dict[int, int] = {}
    stack = [(root, False)] if root is not None else []
    while stack:
        node, children_done = stack.pop()
        if id(node) in expanded:
            continue
        children = _children(node)
        if children_done:
            expanded[id(node)] = 1 + sum(expanded[id(child)] for child in children)
            if expanded[id(node)] > MAX_NODES:
                mark = node.start_mark
                raise ValueError(
                    f'{what} {path} expands to more than {MAX_NODES} YAML nodes through its '
                    f'aliases (from line {mark.line + 1}, column {mark.column + 1}): refused'
                )
        else:
            stack.append((node, True))
            stack.extend((child, False) for child in children if id(child) not in expanded)


def _children(node: yaml.Node) -> list[Any]:
    if isinstance(node, yaml.SequenceNode):
        return node.value
    if isinstance(node, yaml.MappingNode):
        return [item for pair in node.value for item in pair]
    return []
