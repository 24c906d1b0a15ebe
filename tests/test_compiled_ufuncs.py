"""Every NumPy ufunc the kernel tracer knows (hsv_sim.compiled) traces with NumPy's own arity
and writes a float expression of NumPy's own value: each one traced alone, its generated
source run back in Python, against the ufunc itself."""

import math

import numpy as np
import pytest

from hsv_sim import compiled

NAMES = sorted(compiled._UFUNCS)
LOGICAL = {'bitwise_and', 'bitwise_or', 'logical_and', 'logical_or'}
# Inputs where each kind of operation has a value to get right (not 0, not 1, not equal).
FLOATS = (0.7, 0.3)
TRUTHS = ((True, False), (True, True), (False, True))


@pytest.mark.parametrize('name', NAMES)
def test_a_traced_ufunc_has_numpys_arity_and_value(name):
    ufunc = getattr(np, name)
    inputs = ('a', 'b')[: ufunc.nin]
    trace = compiled.trace(lambda s: [ufunc(*(s[x] for x in inputs))], inputs)
    namespace: dict = {'math': math}
    exec('\n'.join(compiled.source(trace, 'f')), namespace)  # the source a kernel compiles
    cases = [truths[: ufunc.nin] for truths in TRUTHS] if name in LOGICAL else [FLOATS[: ufunc.nin]]
    for case in cases:
        (value,) = namespace['f'](*case)
        assert value == ufunc(*case), (name, case)
