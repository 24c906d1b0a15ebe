"""Bialternate product of two square matrices (docs/tuning.md).

For n x n matrices A and B the bialternate product is the m x m matrix, m = n (n - 1) / 2,
indexed by the pairs (p, q) with p > q (rows) and (r, s) with r > s (columns):

    (A (.) B)[(p,q),(r,s)] = 1/2 ( |a_pr a_ps; b_qr b_qs| + |b_pr b_ps; a_qr a_qs| )

Its spectra are what the guardian maps use: eig(A (.) A) = {l_i l_j : i < j} and
eig(2 A (.) I) = {l_i + l_j : i < j}, where l_1..l_n are the eigenvalues of A.
"""

import functools
import threading
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike


@functools.lru_cache(maxsize=64)
def index_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row/column index pairs (p, q), p > q, in the order of the bialternate product.

    Returns two read-only int arrays ``(p, q)`` of length n (n - 1) / 2, ordered
    (1,0), (2,0), (2,1), (3,0), ... so that the product of the first k rows of A only
    involves the leading (k+1) x (k+1) block.
    """
    p, q = np.tril_indices(n, k=-1)
    p.setflags(write=False)
    q.setflags(write=False)
    return p, q


@functools.lru_cache(maxsize=64)
def _minor_indices(n):
    """Flat indices into an n x n matrix of the entries (pr, ps, qr, qs) of every product entry.

    Shape (4, m, m): row (p, q) and column (r, s) of the product read A[p, r], A[p, s],
    A[q, r], A[q, s]. One ``take`` with it gathers all four at once.
    """
    p, q = index_pairs(n)
    rows_p, rows_q = p[:, None], q[:, None]
    cols_r, cols_s = p[None, :], q[None, :]
    flat = np.stack(
        [rows_p * n + cols_r, rows_p * n + cols_s, rows_q * n + cols_r, rows_q * n + cols_s]
    )
    flat.setflags(write=False)
    return flat


@functools.lru_cache(maxsize=64)
def _identity_minors(n):
    """The four gathered entry arrays of the n x n identity (constant, read-only)."""
    minors = np.eye(n).reshape(n * n)[_minor_indices(n)]
    minors.setflags(write=False)
    return minors


def _gathered(A, out=None):
    """A[..., (pr, ps, qr, qs)] as an array (..., 4, m, m) (written into ``out`` if given)."""
    n = A.shape[-1]
    flat = A.reshape(*A.shape[:-2], n * n)
    if out is None:
        return np.take(flat, _minor_indices(n), axis=-1)
    # Every index is valid: 'clip' only spares the copy that 'raise' makes of out.
    return np.take(flat, _minor_indices(n), axis=-1, out=out, mode='clip')


# Per thread, the buffers that bialternate_stack gathers into: a stack's gathered entries
# (8 x 4 x 45 x 45 for the cone and disk of a 10-state loop, 0.5 MB) allocated afresh at
# every call cost more in page faults than the products.
_BUFFERS = threading.local()


def _buffer(side, operands):
    """This thread's reusable (k, 4, m, m) buffer, of the dtype of the stack ``operands``
    (k, n, n), for one side of bialternate_stack."""
    buffers = getattr(_BUFFERS, 'by_shape', None)
    if buffers is None:
        buffers = _BUFFERS.by_shape = {}
    rows, n = len(operands), operands.shape[-1]
    key = (side, n, operands.dtype)
    buffer = buffers.get(key)
    if buffer is None or len(buffer) < rows:
        m = n * (n - 1) // 2
        buffer = buffers[key] = np.empty((rows, 4, m, m), dtype=operands.dtype)
    return buffer[:rows]


def _combine(a, b, out=None):
    """The product from the gathered entries of A and B (both (..., 4, m, m), broadcasting),
    written into ``out`` if given."""
    a_pr, a_ps, a_qr, a_qs = a[..., 0, :, :], a[..., 1, :, :], a[..., 2, :, :], a[..., 3, :, :]
    b_pr, b_ps, b_qr, b_qs = b[..., 0, :, :], b[..., 1, :, :], b[..., 2, :, :], b[..., 3, :, :]
    # 0.5 ((a_pr b_qs - a_ps b_qr) + (b_pr a_qs - b_ps a_qr)), in place on two temporaries.
    product = np.multiply(a_pr, b_qs, out=out)
    product -= a_ps * b_qr
    other = b_pr * a_qs
    other -= b_ps * a_qr
    product += other
    product *= 0.5
    return product


def _check_square(A, B):
    if A.shape[-2:] != B.shape[-2:] or A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f'bialternate needs two n x n matrices, got {A.shape} and {B.shape}')


def bialternate(A: ArrayLike, B: ArrayLike) -> np.ndarray:
    """Bialternate product A (.) B of two n x n matrices (docs/tuning.md).

    Parameters
    ----------
    A, B : array_like, shape (..., n, n)
        Real or complex square matrices; leading dimensions broadcast, so a stack of
        matrices gives a stack of products.

    Returns
    -------
    ndarray, shape (..., m, m), m = n (n - 1) / 2
        The product, built from one gather of each operand through the cached index sets
        (no Python loop over entries). For n = 1 the result is 0 x 0 (its determinant is 1).
    """
    a, b = np.asarray(A), np.asarray(B)
    _check_square(a, b)
    return _combine(_gathered(a), _gathered(b))


def bialternate_stack(lefts: Sequence[np.ndarray], rights: Sequence[np.ndarray]) -> np.ndarray:
    """The products of n x n ``lefts`` with the identity (the first k of them, k =
    len(lefts) - len(rights)), then with ``rights`` in order: a stack (len(lefts), m, m).

    Row j is ``bialternate_identity(lefts[j])`` for j < k, else ``bialternate(lefts[j],
    rights[j - k])``, the same numbers, from one gather of each side (the identity's
    entries are gathered once per size).
    """
    left = np.array(lefts)
    right = np.array(rights) if len(rights) else None
    n = left.shape[-1]
    m = n * (n - 1) // 2
    gathered = _gathered(left, _buffer('left', left))
    # The dtype of each product alone (the identity's entries are floats).
    dtype = np.result_type(left, 0.5) if right is None else np.result_type(left, right, 0.5)
    products = np.empty((len(left), m, m), dtype=dtype)
    identities = len(left) - len(rights)
    if identities:
        _combine(gathered[:identities], _identity_minors(n), out=products[:identities])
    if right is not None:
        _combine(
            gathered[identities:],
            _gathered(right, _buffer('right', right)),
            out=products[identities:],
        )
    return products


def bialternate_identity(A: ArrayLike) -> np.ndarray:
    """A (.) I, whose eigenvalues are the half sums (l_i + l_j) / 2, i < j.

    The same arithmetic as ``bialternate(A, I)``, with the identity's entries gathered once.
    """
    a = np.asarray(A)
    _check_square(a, a)
    return _combine(_gathered(a), _identity_minors(a.shape[-1]))
