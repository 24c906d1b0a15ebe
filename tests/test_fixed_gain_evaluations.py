"""The closed loops of fixed gains at a flight condition (a schedule's check, a guarded
domain, a refinement sample) are the tuner's, to the bit (docs/scheduling.md).

Truth: the stages the tuner builds on the same linear model (gm_tuner.stages.stage_for without
shared plants: each matrix read off its first gain's line), each guardian factor evaluated
alone (``MapFactor.value``), each deflation probe's closed loop made alone
(``Plant.state_matrix``) and the whole loop made by ``closed_loop``; the evaluation path
shares plants, closed loops and bialternate products and stacks determinants, and must give
the same bytes (signed zeros included), so that a schedule's checks do not depend on it.
"""

import numpy as np
import pytest
from gm_tuner.guarded_domain import factor_values, linear_abscissa, linear_model_at, loops_of
from gm_tuner.presets import preset
from gm_tuner.region import Region
from gm_tuner.stages import stage_for
from hsv_controller.closed_loop import Plant, acting_integrators, closed_loop
from hsv_controller.gains import PAPER_GAINS, Gains

CONDITIONS = ((4500.0, 33500.0), (3300.0, 28500.0), (6100.0, 38000.0))
PRESET = preset('cascade-integral')


def same_bytes(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def random_gains(rng):
    return PAPER_GAINS.replace(**{n: float(rng.uniform(-3.0, 3.0)) for n in PAPER_GAINS.names})


@pytest.fixture(scope='module', params=CONDITIONS, ids=lambda c: f'{c[0]:g}-{c[1]:g}')
def condition(request):
    speed, altitude = request.param
    return speed, altitude, linear_model_at(speed, altitude)


def test_the_stages_at_a_condition_are_the_tuners_stages_to_the_bit(condition):
    speed, altitude, linear = condition
    loops = loops_of(linear, speed, altitude, PRESET)
    specs = [spec for spec in PRESET.stages if spec.region is not None]
    assert len(loops.loops) == len(specs) == 5
    rng = np.random.default_rng(11)
    for gains in [PAPER_GAINS] + [random_gains(rng) for _ in range(4)]:
        for (_, stage, _), spec in zip(loops.loops, specs, strict=True):
            tuners = stage_for(linear, spec.stage, spec.gain_names)
            assert stage.model == tuners.model
            assert same_bytes(stage.matrix(gains), tuners.matrix(gains))
            assert same_bytes(stage.poles(gains), tuners.poles(gains))
            name = spec.gain_names[0]
            values = (0.0, 1.0, gains[name])
            assert same_bytes(stage.along(gains, name, values), tuners.along(gains, name, values))


def test_the_whole_loops_abscissa_reads_the_stages_closed_loop_as_closed_loop_makes_it(
    condition,
):
    speed, altitude, linear = condition
    rng = np.random.default_rng(12)
    for gains in [PAPER_GAINS] + [random_gains(rng) for _ in range(3)]:
        loops = loops_of(linear, speed, altitude, PRESET)
        loops.margin(gains)  # the outer integral stage closes the same loop first
        integrators = acting_integrators(gains, 'altitude')
        whole = closed_loop(linear.A7, linear.B7, gains, 'altitude', integrators).A
        expected = float(np.linalg.eigvals(whole).real.max())
        assert linear_abscissa(linear, gains, loops.plants) == expected
        assert linear_abscissa(linear, gains) == expected


@pytest.mark.parametrize(
    'region',
    [
        Region(alpha=-0.02, xi=0.1, omega=5.0),
        Region(alpha=0.01, omega=5.0),
        Region(xi=0.35),
        Region(alpha=-0.0),
    ],
    ids=str,
)
def test_factor_values_are_each_factors_value_to_the_bit(region):
    rng = np.random.default_rng(13)
    factors = region.factors()
    for n in (1, 2, 5, 8):
        matrix = rng.normal(size=(n, n)) * 3.0
        matrix[0, -1] = -0.0
        expected = np.array([factor.value(matrix) for factor in factors])
        assert same_bytes(factor_values(factors, matrix), expected)


def test_the_probes_made_in_one_pass_are_each_closed_loop_made_alone(condition):
    _, _, linear = condition
    law = PAPER_GAINS.law
    probes = [Gains(law)] + [Gains(law, **{name: 1.0}) for name in law.gain_names]
    probes += [PAPER_GAINS, Gains(law, kp_theta=1.0, ki_theta=-0.0, kd_v=2.5)]
    for A, B, mode, integrators in (
        (linear.A5, linear.B5, 'pitch', ('theta',)),
        (linear.A5, linear.B5, 'pitch', ()),
        (linear.A7, linear.B7, 'altitude', ('theta', 'h', 'V')),
    ):
        plant = Plant(A, B, law)
        stack = plant.state_matrices(probes, mode, integrators)
        for gains, matrix in zip(probes, stack, strict=True):
            assert same_bytes(matrix, plant.state_matrix(gains, mode, integrators))
