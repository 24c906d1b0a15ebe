"""Compiled kernels derived from the model's own code, for the batch simulator.

The batch simulator steps N vehicles each control period. On NumPy arrays every operation of
the model is one pass over N samples, and the passes cost more than the arithmetic; a
compiled loop over the samples does the arithmetic only. Its equations are not written a
second time: they are read off the one definition (``Model.rates``, the RK4 of
:mod:`hsv_sim.integrate`) by evaluating that code once on symbols.

:func:`trace` runs a function on :class:`Symbol` inputs (a 0-d ``numpy.ndarray`` subclass, so
the model takes its array path: ``numpy.sin`` rather than ``math.sin``). Every operation
becomes a node of a graph, in the order Python evaluates it (identical nodes shared); the
graph is written out as straight-line Python (:func:`source`) with ``math`` functions on
floats. numba compiles that source (``cache=True``: the file is written under
:func:`cache_directory` by the hash of its text, so a second process, a Dask worker for
instance, loads the machine code instead of compiling it).

The compiled code does the operations of the scalar simulation in its order, on IEEE
doubles, with the same C library's sin, cos and exp; numba is asked for no fast-math
(no reassociation, no fused multiply-add), so each sample steps as :class:`hsv_sim.plant.Plant`
steps it, bit for bit (tests).
"""

import dataclasses
import hashlib
import importlib.util
import math
import os
import sys
import tempfile
import types
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np
import numpy.typing as npt

# ufunc -> (arity, format of the Python expression on floats).
_UFUNCS = {
    'isfinite': (1, 'math.isfinite({0})'),
    'equal': (2, '({0} == {1})'),
    'not_equal': (2, '({0} != {1})'),
    'bitwise_and': (2, '({0} & {1})'),
    'bitwise_or': (2, '({0} | {1})'),
    'logical_and': (2, '({0} and {1})'),
    'logical_or': (2, '({0} or {1})'),
    'maximum': (2, '({1} if {1} > {0} else {0})'),
    'minimum': (2, '({1} if {1} < {0} else {0})'),
    'add': (2, '({0} + {1})'),
    'subtract': (2, '({0} - {1})'),
    'multiply': (2, '({0} * {1})'),
    'true_divide': (2, '({0} / {1})'),
    'divide': (2, '({0} / {1})'),
    'negative': (1, '(-{0})'),
    'positive': (1, '(+{0})'),
    'square': (1, '({0} * {0})'),
    'power': (2, '({0} ** {1})'),
    'sin': (1, 'math.sin({0})'),
    'cos': (1, 'math.cos({0})'),
    'exp': (1, 'math.exp({0})'),
    'sqrt': (1, 'math.sqrt({0})'),
    'less': (2, '({0} < {1})'),
    'less_equal': (2, '({0} <= {1})'),
    'greater': (2, '({0} > {1})'),
    'greater_equal': (2, '({0} >= {1})'),
}


if TYPE_CHECKING:
    from hsv_sim.dynamics import Model
    from hsv_sim.vehicle import Uncertainty


class TraceError(TypeError):
    """The traced code did something a straight-line kernel cannot hold."""


class Graph:
    """The nodes recorded by one :func:`trace`: inputs, constants and operations, in order."""

    def __init__(self) -> None:
        self.nodes: list[
            tuple[str, Any]
        ] = []  # (kind, payload): ('input', name) ('const', float) ('op', (name, args))
        self._index: dict[tuple[str, Any], int] = {}

    def add(self, kind: str, payload: object) -> int:
        key = (kind, payload)
        if key not in self._index:  # an identical operation on identical nodes: one node
            self._index[key] = len(self.nodes)
            self.nodes.append(key)
        return self._index[key]

    def constant(self, value: object) -> int:
        if isinstance(value, Symbol):
            if value.graph is not self:
                raise TraceError('a symbol of another trace')
            return value.node
        if isinstance(value, bool | np.bool_):
            return self.add('const', bool(value))
        if isinstance(value, int | float | np.floating | np.integer) and not isinstance(
            value, complex
        ):
            number = float(value) if isinstance(value, float | np.floating) else int(value)
            # 0.0 and -0.0 (and 1 and 1.0) are different constants.
            return self.add('const', (type(number).__name__, repr(number)))
        raise TraceError(f'cannot trace an operand of type {type(value).__name__}')


class Symbol(np.ndarray):
    """A value of a trace: a node of its :class:`Graph` (0-d array, so array code takes it)."""

    graph: Graph
    node: int

    @classmethod
    def make(cls, graph: Graph, node: int) -> 'Symbol':
        symbol = np.ndarray.__new__(cls, ())
        symbol.graph, symbol.node = graph, node
        return symbol

    def __array_ufunc__(
        self, ufunc: np.ufunc, method: str, *inputs: Any, **kwargs: Any
    ) -> 'Symbol':
        # ``a += b`` asks for the result in a; on floats (the code traced is the scalar
        # path's too) it binds a new value, which is what a new node does.
        out = kwargs.pop('out', ())
        if any(not isinstance(value, Symbol) for value in out):
            raise TraceError('a traced result stored into an array')
        if method != '__call__' or kwargs or ufunc.__name__ not in _UFUNCS:
            raise TraceError(f'cannot trace numpy.{ufunc.__name__}.{method}')
        arguments = tuple(self.graph.constant(value) for value in inputs)
        return Symbol.make(self.graph, self.graph.add('op', (ufunc.__name__, arguments)))

    def __array_function__(
        self,
        function: Callable[..., Any],
        types: Iterable[type],
        args: Iterable[Any],
        kwargs: Mapping[str, Any],
    ) -> 'Symbol':
        args = tuple(args)
        if function is np.where and len(args) == 3 and not kwargs:
            arguments = tuple(self.graph.constant(value) for value in args)
            return Symbol.make(self.graph, self.graph.add('op', ('where', arguments)))
        raise TraceError(f'cannot trace numpy.{function.__name__}')

    def __bool__(self) -> bool:
        raise TraceError('a branch on a traced value (the kernel is straight-line code)')

    def __float__(self) -> float:
        raise TraceError('a traced value converted to a float')

    def __reduce__(self) -> NoReturn:
        raise TraceError('a traced value cannot be pickled')


# What :func:`trace` evaluates: a function of the input symbols by name, returning its outputs.
Traced = Callable[[dict[str, Symbol]], Sequence[Any]]


@dataclasses.dataclass(frozen=True)
class Trace:
    """A function written as a graph: its input names and the nodes of its outputs."""

    graph: Graph
    inputs: tuple  # names
    outputs: tuple  # node indices


def trace(function: Traced, inputs: Iterable[str]) -> Trace:
    """Evaluate ``function(symbols)`` on symbols named ``inputs``; the :class:`Trace`.

    ``function`` takes a dict name -> :class:`Symbol` and returns a sequence of values
    (symbols, or constants that do not depend on the inputs).
    """
    graph = Graph()
    symbols = {name: Symbol.make(graph, graph.add('input', name)) for name in inputs}
    with np.errstate(all='ignore'):
        results = function(symbols)
    return Trace(graph, tuple(inputs), tuple(graph.constant(value) for value in results))


def _expression(node: tuple[str, Any], names: Mapping[int, str]) -> str:
    kind, payload = node
    if kind == 'input':
        return payload
    if kind == 'const':
        if isinstance(payload, bool):
            return repr(payload)
        type_name, text = payload
        value = float(text) if type_name == 'float' else int(text)
        if isinstance(value, float) and not math.isfinite(value):
            return f'float({text!r})'
        return text
    name, arguments = payload
    operands = [names[a] for a in arguments]
    if name == 'where':
        return f'({operands[1]} if {operands[0]} else {operands[2]})'
    arity, form = _UFUNCS[name]
    if len(operands) != arity:
        raise TraceError(f'numpy.{name} with {len(operands)} operands')
    return form.format(*operands)


def source(function_trace: Trace, name: str) -> list[str]:
    """The body of ``def name(inputs...)``: one assignment per operation, in trace order.

    Returns the lines of a Python function on floats returning the outputs as a tuple;
    only the nodes the outputs depend on are written.
    """
    nodes = function_trace.graph.nodes
    needed = set()
    pending = list(function_trace.outputs)
    while pending:
        index = pending.pop()
        if index in needed:
            continue
        needed.add(index)
        kind, payload = nodes[index]
        if kind == 'op':
            pending.extend(payload[1])
    names = {}
    lines = [f'def {name}({", ".join(function_trace.inputs)}):']
    for index, node in enumerate(nodes):
        if index not in needed:
            continue
        if node[0] == 'op':
            names[index] = f't{index}'
            lines.append(f'    t{index} = {_expression(node, names)}')
        else:
            names[index] = _expression(node, names)
    outputs = ', '.join(names[index] for index in function_trace.outputs)
    lines.append(f'    return ({outputs},)')
    return lines


def cache_directory() -> Path:
    """Where generated kernels and numba's cache of them live.

    ``HSV_KERNEL_CACHE`` if set, else ``$XDG_CACHE_HOME/hsv/kernels`` (``~/.cache/...``);
    a temporary directory if that cannot be written (the kernels then compile in every
    process).
    """
    configured = os.environ.get('HSV_KERNEL_CACHE')
    if configured:
        return Path(configured)
    base = os.environ.get('XDG_CACHE_HOME') or os.path.join(os.path.expanduser('~'), '.cache')
    return Path(base) / 'hsv' / 'kernels'


def _writable(directory: Path) -> bool:
    try:
        directory.mkdir(parents=True, exist_ok=True)
        probe = directory / f'.probe-{os.getpid()}'
        probe.write_text('')
        probe.unlink()
        return True
    except OSError:
        return False


_MODULES: dict[str, types.ModuleType] = {}


def load(text: str, stem: str) -> types.ModuleType:
    """Import generated module source ``text`` from a file named by its hash (module doc)."""
    import numba  # noqa: F401 - what the generated module compiles with (imported on demand)

    # mutants: equivalent 20 -> 21 (the hash's length in the file name: any length names it)
    digest = hashlib.sha256(text.encode()).hexdigest()[:20]
    module_name = f'_hsv_kernel_{stem}_{digest}'
    if module_name in _MODULES:
        return _MODULES[module_name]
    directory = cache_directory()
    if not _writable(directory):
        directory = Path(tempfile.mkdtemp(prefix='hsv-kernels-'))
    path = directory / f'{module_name}.py'
    if not path.exists() or path.read_text() != text:
        partial = path.with_suffix(f'.{os.getpid()}.tmp')
        partial.write_text(text)
        os.replace(partial, path)  # atomic: a concurrent process sees the whole file
    spec = importlib.util.spec_from_file_location(module_name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[module_name] = module
    spec.loader.exec_module(module)
    _MODULES[module_name] = module
    return module


STATE_INPUTS = tuple(f'x{i}' for i in range(7))
COMMAND_INPUTS = ('u0', 'u1')


def _symbolic_model(model: 'Model', symbols: Mapping[str, Symbol]) -> 'Model':
    """``model`` with every uncertainty multiplier a symbol ``k_<field>``."""
    from hsv_sim.vehicle import Uncertainty

    multipliers = Uncertainty.__new__(Uncertainty)  # no checks: the fields are symbols
    for field in dataclasses.fields(Uncertainty):
        object.__setattr__(multipliers, field.name, symbols[f'k_{field.name}'])
    return model.with_uncertainty(multipliers)


def multiplier_rows(uncertainty: 'Uncertainty') -> npt.NDArray[np.float64]:
    """A stacked Uncertainty's multipliers as a (len(multiplier_inputs()), N) array."""
    return np.array([getattr(uncertainty, name[2:]) for name in multiplier_inputs()], dtype=float)


def multiplier_inputs() -> tuple[str, ...]:
    from hsv_sim.vehicle import Uncertainty

    return tuple(f'k_{field.name}' for field in dataclasses.fields(Uncertainty))


def point_function(
    name: str, function: Traced, inputs: Sequence[tuple[str, int, bool]]
) -> list[str]:
    """Source of the numba function ``name`` computing ``function`` for one sample.

    Its parameters are the symbols of ``inputs`` ((array name, rows, per_sample), see
    :func:`columns_kernel`), ``<array>_<row>`` in order; it returns ``function``'s results
    as a tuple.
    """
    names = tuple(f'{array}_{row}' for array, rows, _ in inputs for row in range(rows))
    return ["@numba.njit(cache=True, error_model='numpy')", *source(trace(function, names), name)]


def columns_kernel(
    name: str,
    function: Traced,
    inputs: Sequence[tuple[str, int, bool]],
    outputs: Sequence[tuple[str, int]],
) -> list[str]:
    """Source of a numba function applying ``function`` to every sample (column) of arrays.

    ``inputs``: (array name, rows, per_sample) in the order of ``function``'s inputs; a
    per-sample array is (rows, N) and its entry (row, j) feeds sample j, a shared one is
    (rows,) and feeds every sample. ``outputs``: (array name, rows), preallocated (rows, N),
    filled from ``function``'s results in order. The generated function is
    ``name(*input arrays, *output arrays)``; ``function`` takes and returns what
    :func:`trace` does, the input symbols named ``<array>_<row>``.
    """
    lines = point_function(f'_{name}_point', function, inputs)
    arguments = ', '.join(
        f'{array}[{row}, j]' if per_sample else f'{array}[{row}]'
        for array, rows, per_sample in inputs
        for row in range(rows)
    )
    first = next(array for array, _, per_sample in inputs if per_sample)
    signature = ', '.join([array for array, _, _ in inputs] + [array for array, _ in outputs])
    lines += ['', "@numba.njit(cache=True, error_model='numpy')", f'def {name}({signature}):']
    lines += [f'    for j in range({first}.shape[1]):', f'        r = _{name}_point({arguments})']
    position = 0
    for array, rows in outputs:
        for row in range(rows):
            lines.append(f'        {array}[{row}, j] = r[{position}]')
            position += 1
    return lines


def module(kernels: Iterable[list[str]], stem: str) -> types.ModuleType:
    """Load the generated module holding ``kernels`` (lists of lines of columns_kernel)."""
    lines = [f'"""Generated by hsv_sim.compiled ({stem}) from the project\'s code; do not edit."""']
    lines += ['import math', '', 'import numba', '']
    for kernel in kernels:
        lines += [*kernel, '', '']
    return load('\n'.join(lines).rstrip() + '\n', stem)


def _inside(x: Sequence[Any], rates: Sequence[Any], low: Sequence[Any], high: Sequence[Any]) -> Any:
    """One flag: every entry of x finite and within [low, high], every rate finite (rows)."""
    good = np.isfinite(rates[0])
    for value in rates[1:]:
        good = good & np.isfinite(value)
    for value, lo, hi in zip(x, low, high, strict=True):
        good = good & np.isfinite(value) & (value >= lo) & (value <= hi)
    return good


def plant_kernels(model: 'Model', count: int, substep: float) -> types.ModuleType:
    """The compiled plant of ``model``: a module with two functions over N samples (columns).

    ``rates(x, u, k, low, high, x_out, rates_out, good)``: rates_out = f(x, u) (x_out = x),
    ``step(...)``: x_out = ``count`` RK4 steps of ``substep`` s from x with u held
    (:func:`hsv_sim.integrate.rk4_floats`), rates_out = f(x_out, u); both set good[0, j]
    when x_out is finite and within [low, high] and rates_out is finite. x (7, N), u (2, N),
    k the multipliers (len(:func:`multiplier_inputs`), N), low/high (7,); outputs
    preallocated, good (1, N).
    """
    from hsv_sim.integrate import rk4_floats

    multipliers = len(multiplier_inputs())

    # The symbols stand in for the floats of the traced code (typed Any: they go where floats go).
    def split(
        symbols: Mapping[str, Symbol],
    ) -> tuple['Model', list[Any], list[Any], list[list[Any]]]:
        x = [symbols[f'x_{i}'] for i in range(7)]
        u = [symbols[f'u_{i}'] for i in range(2)]
        bounds = [[symbols[f'{side}_{i}'] for i in range(7)] for side in ('low', 'high')]
        k = {f'k_{n[2:]}': symbols[f'k_{i}'] for i, n in enumerate(multiplier_inputs())}
        return _symbolic_model(model, k), x, u, bounds

    def rates(symbols: Mapping[str, Symbol]) -> list[Any]:
        flown, x, u, (low, high) = split(symbols)
        x_dot = flown.rates(x, u)
        return [*x, *x_dot, _inside(x, x_dot, low, high)]

    def step(symbols: Mapping[str, Symbol]) -> list[Any]:
        flown, x, u, (low, high) = split(symbols)
        x_next = rk4_floats(flown, x, u, count, substep)
        x_dot = flown.rates(x_next, u)
        return [*x_next, *x_dot, _inside(x_next, x_dot, low, high)]

    inputs = [('x', 7, True), ('u', 2, True), ('k', multipliers, True)]
    inputs += [('low', 7, False), ('high', 7, False)]
    outputs = [('x_out', 7), ('rates_out', 7), ('good', 1)]
    return module(
        [
            columns_kernel('rates', rates, inputs, outputs),
            columns_kernel('step', step, inputs, outputs),
        ],
        'plant',
    )
