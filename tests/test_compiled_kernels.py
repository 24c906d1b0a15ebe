"""The compiled plant (hsv_sim.compiled) is the model's own code: traced, not rewritten.

Truth: the scalar plant (hsv_sim.plant.Plant), which steps the model's Python code on floats;
each column of the compiled batch must equal it bit for bit, in every model variant the array
code supports."""

import math
import subprocess
import sys

import numpy as np
import pytest
from hsv_sim.dynamics import Model
from hsv_sim.plant import BatchPlant, Plant
from hsv_sim.trim import trim
from hsv_sim.vehicle import ModelOptions, Uncertainty

from hsv_sim import compiled

# Every option the array model has: inverse-square gravity, the centrifugal term and the
# Wang-Stengel thrust law (two branches in beta: the throttle below crosses beta = 1).
VARIANTS = {
    'paper': ModelOptions(),
    'full': ModelOptions(gravity='inverse-square', centrifugal=True, thrust='wang-stengel'),
}


@pytest.mark.parametrize('variant', sorted(VARIANTS))
def test_each_sample_steps_as_its_scalar_plant_bit_for_bit(variant):
    point = trim(4500.0, 33500.0, model=Model(options=VARIANTS[variant]))
    rng = np.random.default_rng(7)
    samples = [
        Uncertainty(**dict(zip(('cl', 'cd', 'ct', 'cm_q', 'mass', 'density'), row, strict=True)))
        for row in rng.uniform(0.7, 1.3, (4, 6))
    ]
    batch = BatchPlant(point.model, samples, point.x, point.u, 0.01)
    plants = [Plant(point.model.with_uncertainty(s), point.x, point.u, 0.01) for s in samples]
    for column, plant in enumerate(plants):
        assert np.array_equal(batch.derivative[:, column], plant.derivative)
    crossed = set()
    for k in range(120):
        # The throttle swept through beta = 1 and the elevator moved: every branch taken.
        command = np.array([point.u[0] + math.radians(0.3) * math.sin(0.1 * k), 0.6 + 0.01 * k])
        for plant in plants:
            assert plant.step(command) is None
        assert batch.step(np.repeat(command[:, None], len(plants), axis=1)).all()
        for column, plant in enumerate(plants):
            assert np.array_equal(batch.x[:, column], plant.x), (k, column)
            assert np.array_equal(batch.derivative[:, column], plant.derivative), (k, column)
        crossed.add(bool(batch.x[5, 0] < 1.0))
    assert crossed == {True, False}


def test_a_branch_on_a_traced_value_is_refused():
    with pytest.raises(compiled.TraceError, match='branch'):
        compiled.trace(lambda s: [s['a'] if s['a'] > 0.0 else -s['a']], ('a',))
    # The 1976 atmosphere picks its layer with a branch: no straight-line kernel for it.
    us1976 = Model(options=ModelOptions(atmosphere='us1976'))
    with pytest.raises(compiled.TraceError, match='branch'):
        compiled.plant_kernels(us1976, 1, 0.01)


def test_the_trace_keeps_the_order_of_evaluation_and_shares_identical_operations():
    def function(s):
        a, b, c = s['a'], s['b'], s['c']
        return [(a + b) + c, a + (b + c), np.sin(a) * np.sin(a)]

    lines = compiled.source(compiled.trace(function, ('a', 'b', 'c')), 'f')
    text = '\n'.join(lines)
    namespace: dict = {'math': math}
    exec(text, namespace)  # the generated source, here to read it back
    a, b, c = 0.1, 0.2, 0.3
    assert namespace['f'](a, b, c) == ((a + b) + c, a + (b + c), math.sin(a) * math.sin(a))
    assert (a + b) + c != a + (b + c)  # the two sums round differently: the order matters
    assert text.count('math.sin') == 1


def test_a_second_process_loads_the_compiled_kernel_from_the_cache(tmp_path):
    program = (
        'import time, numpy as np; from hsv_sim.trim import trim; '
        'from hsv_sim.plant import BatchPlant; from hsv_sim.vehicle import Uncertainty; '
        'p = trim(4500.0, 33500.0); '
        't = time.perf_counter(); '
        'b = BatchPlant(p.model, [Uncertainty()], p.x, p.u, 0.03); '
        'b.step(np.array(p.u)[:, None]); '
        'print(time.perf_counter() - t)'
    )
    environment = {'HSV_KERNEL_CACHE': str(tmp_path), 'PATH': '/usr/bin:/bin'}

    def run():
        subprocess.run(
            [sys.executable, '-c', program], env=environment, check=True, capture_output=True
        )
        return sorted(p.name for p in (tmp_path / '__pycache__').iterdir())

    first = run()
    assert any(name.endswith('.nbi') for name in first)  # numba's index of cached code
    assert len([p for p in tmp_path.iterdir() if p.suffix == '.py']) == 1
    # The second process finds the machine code: nothing is added to the cache.
    assert run() == first
