"""The tuner's closed loops along one gain, computed in one pass, are the closed loops of each
gain value computed alone, to the bit (docs/tuning.md, stages).

Truth: the matrices made one gain value at a time through the law's scalar path
(``law_matrices`` of ``gains.replace(...)``, ``Plant.state_matrix``), which the controller
flies; the batched path must give the same bytes (signed zeros included), so that the tuner's
results do not depend on which path made its matrices.
"""

import dataclasses

import numpy as np
import pytest
from gm_tuner.cascade import paper_linear_model
from gm_tuner.intervals import (
    GainLine,
    feasible_intervals,
    gain_line,
    guarded_interval_with_limits,
    map_zeros,
)
from gm_tuner.iteration import iterative_region
from gm_tuner.region import Region
from gm_tuner.stages import affine_in_gain, paper_stages
from hsv_controller.closed_loop import Plant
from hsv_controller.gains import PAPER_GAINS

from hsv_controller import control_law


@pytest.fixture(scope='module')
def linear_model():
    return paper_linear_model()


def random_gains(rng):
    return PAPER_GAINS.replace(**{n: float(rng.uniform(-3.0, 3.0)) for n in PAPER_GAINS.names})


def same_bytes(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize('mode', ['altitude', 'pitch'])
def test_law_matrices_along_a_gain_are_those_of_each_value(mode):
    rng = np.random.default_rng(5)
    for name in PAPER_GAINS.names:
        gains = random_gains(rng)
        values = [0.0, 1.0, float(rng.uniform(-5.0, 5.0)), -0.0]
        stacked = control_law.law_matrices_along(gains, mode, name, values)
        for k, value in enumerate(values):
            alone = control_law.law_matrices(gains.replace(**{name: value}), mode)
            for field in dataclasses.fields(alone):
                assert same_bytes(getattr(stacked, field.name)[k], getattr(alone, field.name))


def test_state_matrices_along_a_gain_are_those_of_each_value(linear_model):
    rng = np.random.default_rng(6)
    compared = 0
    for A, B in ((linear_model.A7, linear_model.B7), (linear_model.A5, linear_model.B5)):
        plant = Plant(A, B)
        for mode in ('altitude', 'pitch'):
            for integrators in ((), ('theta',), ('theta', 'h', 'V'), None):
                for name in PAPER_GAINS.names:
                    gains = random_gains(rng)
                    values = [0.0, 1.0, float(rng.uniform(-5.0, 5.0))]
                    stack = plant.state_matrices_along(gains, mode, name, values, integrators)
                    for k, value in enumerate(values):
                        alone = plant.state_matrix(
                            gains.replace(**{name: value}), mode, integrators
                        )
                        assert same_bytes(stack[k], alone), (mode, integrators, name, value)
                        compared += 1
    assert compared == 2 * 2 * 4 * len(PAPER_GAINS.names) * 3


def test_stage_lines_are_the_stage_matrices_and_affine_in_gain_reads_them(linear_model):
    rng = np.random.default_rng(7)
    for stage in paper_stages(linear_model):
        for name in stage.gain_names:
            gains = random_gains(rng)
            values = (0.0, 1.0, gains[name])
            stack = stage.along(gains, name, values)
            # Asked again (remembered) and asked one by one: the same bytes.
            assert same_bytes(stage.along(gains, name, values), stack)
            fresh = {s.name: s for s in paper_stages(linear_model)}[stage.name]
            for k, value in enumerate(values):
                assert same_bytes(fresh.matrix(gains.replace(**{name: value})), stack[k])
            A0, A1 = affine_in_gain(stage, gains, name)
            assert same_bytes(A0, stack[0]) and same_bytes(A1, stack[1] - stack[0])


def test_a_line_along_a_bad_gain_is_refused():
    with pytest.raises(ValueError, match='unknown gain name'):
        control_law.law_matrices_along(PAPER_GAINS, 'altitude', 'kp_x', [0.0])
    with pytest.raises(ValueError, match='kp_h must be finite'):
        control_law.law_matrices_along(PAPER_GAINS, 'altitude', 'kp_h', [0.0, float('nan')])


def test_one_line_answers_every_region_as_each_question_alone(linear_model):
    # A GainLine shares roots and verifications between regions: its answers must be those
    # of the module functions, which make a fresh line per question.
    rng = np.random.default_rng(8)
    target = Region(alpha=-0.02, xi=0.1, omega=5.0)
    compared = 0
    for stage in paper_stages(linear_model)[2:]:
        for _ in range(6):
            gains = random_gains(rng).replace(k_a_alpha=4.0, k_a_q=1.0)
            for name in stage.gain_names:
                A0, A1 = affine_in_gain(stage, gains, name)
                r0 = gains[name]
                local = iterative_region(target, np.linalg.eigvals(A0 + r0 * A1))
                line = GainLine(A0, A1)
                for region in (target, local, Region(alpha=local.alpha), target):
                    assert line.map_zeros(region) == map_zeros(A0, A1, region)
                    assert line.feasible_intervals(region) == feasible_intervals(A0, A1, region)
                assert line.guarded_interval_with_limits(r0, local) == guarded_interval_with_limits(
                    A0, A1, r0, local
                )
                assert gain_line(A0, A1) is gain_line(A0.copy(), A1.copy())
                compared += 1
    assert compared > 20


def test_a_remembered_line_keeps_its_own_numbers(linear_model):
    stage = paper_stages(linear_model)[2]
    A0, A1 = affine_in_gain(stage, PAPER_GAINS, stage.gain_names[0])
    region = Region(alpha=-0.02, xi=0.1, omega=5.0)
    expected = feasible_intervals(A0, A1, region)
    mine = A0.copy()
    line = gain_line(mine, A1)
    mine[0, 0] += 1.0  # the caller changes its array: the remembered line must not
    assert gain_line(A0, A1) is line
    assert line.feasible_intervals(region) == expected


def signed_gains(rng):
    """Random gains with exact zeros of both signs, ones and extremes among them."""
    special = [0.0, -0.0, 1.0, -1.0, 1e3, -1e3, 1e-200]
    return PAPER_GAINS.replace(
        **{
            n: float(rng.choice(special)) if rng.random() < 0.3 else float(rng.uniform(-9, 9))
            for n in PAPER_GAINS.names
        }
    )


def test_the_law_matrices_hold_no_negative_zero():
    # The closed loop skips products by I and additions of zeros (Plant._closed), which
    # leave an entry as it is unless it is -0.0.
    rng = np.random.default_rng(9)
    for _ in range(200):
        gains = signed_gains(rng)
        for mode in ('altitude', 'pitch'):
            name = PAPER_GAINS.names[rng.integers(len(PAPER_GAINS.names))]
            for law in (
                control_law.law_matrices(gains, mode),
                control_law.law_matrices_along(gains, mode, name, [0.0, -0.0, 1.0, -2.5]),
            ):
                for field in dataclasses.fields(law):
                    matrix = getattr(law, field.name)
                    assert not np.signbit(matrix[matrix == 0.0]).any(), field.name


def general_state_matrix(plant, law, keep):
    """The closed loop of closed_loop's docstring, every product made, as written there."""
    A, C, D, M = plant.A, plant.C, plant.D, plant.M
    BM = plant.B @ M
    loop = np.linalg.inv(np.eye(2) - law.Dy @ D @ M)
    Kx = loop @ law.Dy @ C
    Kz = loop @ law.Dz[..., keep]
    Ey = law.Ey[..., keep, :]
    top = np.concatenate([A + BM @ Kx, BM @ Kz], axis=-1)
    bottom = np.concatenate(
        [Ey @ (C + D @ M @ Kx), law.Ez[..., keep, :][..., keep] + Ey @ D @ M @ Kz], axis=-1
    )
    return np.concatenate([top, bottom], axis=-2)


def test_the_closed_loop_is_the_general_formula_to_the_bit(linear_model):
    rng = np.random.default_rng(10)
    names = PAPER_GAINS.law.loop_names
    for A, B in ((linear_model.A7, linear_model.B7), (linear_model.A5, linear_model.B5)):
        for _ in range(60):
            scale = 1.0 + 0.2 * rng.standard_normal(A.shape)
            plant = Plant(A * scale, B)
            gains = signed_gains(rng)
            mode = ('altitude', 'pitch')[rng.integers(2)]
            integrators = (('theta',), ('theta', 'h', 'V'), (), ('V', 'h'))[rng.integers(4)]
            keep = [names.index(name) for name in integrators]
            name = PAPER_GAINS.names[rng.integers(len(PAPER_GAINS.names))]
            values = [0.0, 1.0, float(rng.uniform(-5.0, 5.0))]
            law = control_law.law_matrices_along(gains, mode, name, values)
            stack = plant.state_matrices_along(gains, mode, name, values, integrators)
            assert same_bytes(stack, general_state_matrix(plant, law, keep))
            alone = plant.state_matrix(gains, mode, integrators)
            expected = general_state_matrix(plant, control_law.law_matrices(gains, mode), keep)
            assert same_bytes(alone, expected)
