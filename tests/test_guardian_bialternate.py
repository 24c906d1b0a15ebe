"""Bialternate product: the docs/tuning.md definition and its eigenvalue identities."""

import itertools
import time

import numpy as np
import pytest
from gm_tuner.bialternate import bialternate, bialternate_identity, bialternate_stack
from scipy.optimize import linear_sum_assignment

CASES = 300


def bialternate_by_definition(A, B):
    """The entry formula of docs/tuning.md, written out with loops (reference)."""
    n = len(A)
    pairs = [(p, q) for p in range(n) for q in range(p)]
    C = np.zeros((len(pairs), len(pairs)), dtype=np.result_type(A, B))
    for row, (p, q) in enumerate(pairs):
        for col, (r, s) in enumerate(pairs):
            first = A[p, r] * B[q, s] - A[p, s] * B[q, r]
            second = B[p, r] * A[q, s] - B[p, s] * A[q, r]
            C[row, col] = 0.5 * (first + second)
    return C, pairs


def same_multiset(computed, expected, rtol):
    """True if the two lists of complex numbers match one to one within rtol * scale."""
    computed, expected = np.asarray(computed), np.asarray(expected)
    if computed.shape != expected.shape:
        return False
    if computed.size == 0:
        return True
    cost = np.abs(computed[:, None] - expected[None, :])
    rows, cols = linear_sum_assignment(cost)
    scale = 1.0 + np.abs(expected).max()
    return bool(cost[rows, cols].max() <= rtol * scale)


def random_matrices(seed):
    rng = np.random.default_rng(seed)
    for case in range(CASES):
        n = int(rng.integers(1, 9))
        scale = 10.0 ** rng.uniform(-2, 2)
        yield case, scale * rng.standard_normal((n, n))


def pair_values(eigenvalues, combine):
    return [
        combine(eigenvalues[i], eigenvalues[j])
        for i, j in itertools.combinations(range(len(eigenvalues)), 2)
    ]


@pytest.mark.parametrize('n', [2, 3, 4, 5])
def test_matches_the_entry_formula(n):
    rng = np.random.default_rng(n)
    for _ in range(20):
        A, B = rng.standard_normal((2, n, n))
        expected, _ = bialternate_by_definition(A, B)
        np.testing.assert_allclose(bialternate(A, B), expected, rtol=0, atol=1e-14)
    Z = rng.standard_normal((n, n)) + 1j * rng.standard_normal((n, n))
    np.testing.assert_allclose(bialternate(Z, A), bialternate_by_definition(Z, A)[0], atol=1e-14)


def test_pair_order_is_lexicographic_lower_triangle():
    _, pairs = bialternate_by_definition(np.eye(4), np.eye(4))
    assert pairs == [(1, 0), (2, 0), (2, 1), (3, 0), (3, 1), (3, 2)]


def test_eigenvalues_of_a_bialt_a_are_pairwise_products():
    failures = []
    for case, A in random_matrices(seed=11):
        eigenvalues = np.linalg.eigvals(A)
        expected = pair_values(eigenvalues, lambda a, b: a * b)
        computed = np.linalg.eigvals(bialternate(A, A)) if len(A) > 1 else []
        scale = np.abs(eigenvalues).max() ** 2
        if not same_multiset(np.asarray(computed) / scale, np.asarray(expected) / scale, 1e-7):
            failures.append(case)
    assert not failures


def test_eigenvalues_of_two_a_bialt_i_are_pairwise_sums():
    failures = []
    for case, A in random_matrices(seed=12):
        eigenvalues = np.linalg.eigvals(A)
        expected = pair_values(eigenvalues, lambda a, b: a + b)
        computed = 2.0 * np.linalg.eigvals(bialternate_identity(A)) if len(A) > 1 else []
        scale = np.abs(eigenvalues).max()
        if not same_multiset(np.asarray(computed) / scale, np.asarray(expected) / scale, 1e-8):
            failures.append(case)
    assert not failures


def test_symmetric_and_bilinear():
    rng = np.random.default_rng(3)
    A, B, C = rng.standard_normal((3, 6, 6))
    np.testing.assert_allclose(bialternate(A, B), bialternate(B, A), atol=1e-14)
    np.testing.assert_allclose(
        bialternate(2.0 * A + C, B), 2.0 * bialternate(A, B) + bialternate(C, B), atol=1e-13
    )


def test_identity_and_degenerate_sizes():
    np.testing.assert_array_equal(bialternate(np.eye(5), np.eye(5)), np.eye(10))
    assert bialternate(np.ones((1, 1)), np.ones((1, 1))).shape == (0, 0)
    with pytest.raises(ValueError, match='n x n'):
        bialternate(np.ones((2, 3)), np.ones((2, 3)))
    with pytest.raises(ValueError, match='n x n'):
        bialternate(np.eye(3), np.eye(4))


def test_stacks_broadcast():
    rng = np.random.default_rng(4)
    stack = rng.standard_normal((7, 4, 4))
    other = rng.standard_normal((4, 4))
    result = bialternate(stack, other)
    assert result.shape == (7, 6, 6)
    for k in range(7):
        np.testing.assert_allclose(result[k], bialternate(stack[k], other), atol=1e-15)


def test_rank_one_square_is_zero():
    # u v^T (.) u v^T = 0: every 2 x 2 minor of a rank-one matrix vanishes. The tuner relies
    # on this (a single gain enters through a rank-one A1) to lower the pencil degree.
    rng = np.random.default_rng(5)
    u, v = rng.standard_normal((2, 7))
    product = bialternate(np.outer(u, v), np.outer(u, v))
    assert np.abs(product).max() <= 1e-14 * np.abs(np.outer(u, v)).max() ** 2


def test_size_twelve_is_fast_and_correct():
    rng = np.random.default_rng(6)
    A = rng.standard_normal((12, 12))
    started = time.perf_counter()
    for _ in range(50):
        product = bialternate(A, A)
    elapsed = (time.perf_counter() - started) / 50
    assert product.shape == (66, 66)
    eigenvalues = np.linalg.eigvals(A)
    expected = pair_values(eigenvalues, lambda a, b: a * b)
    assert same_multiset(np.linalg.eigvals(product), expected, 1e-8)
    assert elapsed < 0.01, f'bialternate of 12 x 12 took {elapsed * 1e3:.2f} ms'


def test_a_stack_of_products_is_each_product_and_the_definition():
    """bialternate_stack (the products with the identity first, then with the rights) gives
    each row the numbers of bialternate / bialternate_identity bit for bit and the loop
    definition's to round-off, for stacks of every size one after the other (its reused
    buffers carry nothing from a larger stack into a smaller one), complex ones too."""
    rng = np.random.default_rng(7)
    cases = ((10, 5, 3, 0), (4, 2, 2, 0), (10, 1, 1, 0), (6, 3, 0, 0), (5, 0, 2, 0), (4, 2, 1, 1))
    for n, identities, others, imaginary in cases:
        lefts = list(
            rng.standard_normal((identities + others, n, n))
            + imaginary * 1j * rng.standard_normal((identities + others, n, n))
        )
        rights = list(rng.standard_normal((others, n, n)))
        stack = bialternate_stack(lefts, rights)
        assert stack.shape == (identities + others, n * (n - 1) // 2, n * (n - 1) // 2)
        for j in range(identities):
            assert np.array_equal(stack[j], bialternate_identity(lefts[j]))
            reference, _ = bialternate_by_definition(lefts[j], np.eye(n))
            np.testing.assert_allclose(stack[j], reference, rtol=0, atol=1e-12)
        for j in range(others):
            row = stack[identities + j]
            assert np.array_equal(row, bialternate(lefts[identities + j], rights[j]))
            reference, _ = bialternate_by_definition(lefts[identities + j], rights[j])
            np.testing.assert_allclose(row, reference, rtol=0, atol=1e-12)
