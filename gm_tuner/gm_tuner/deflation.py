"""Deflation of a gain-independent zero eigenvalue (docs/tuning.md, stages).

The 5-state model has a structural zero root: the family of level-flight equilibria at
constant dynamic pressure, right eigenvector v (a combination of V and h). The pitch loop
feeds back neither V nor h, so A(r) v = 0 for every gain r. That root sits on the boundary
of any damping cone and of any half plane Re(s) < a with a <= 0, so the guardian map would
vanish for every gain; it must be removed before tuning.

Wielandt deflation with a fixed vector keeps the family affine in the gains: with pivot k
(the largest component of v in balanced coordinates) the similarity T = I + (v / v_k - e_k)
e_k^T gives T^-1 A T a zero column k, and deleting row and column k leaves

    A'_ij = a_ij - (v_i / v_k) a_kj,   i, j != k,

whose eigenvalues are those of A without the zero root. Because v does not depend on the
gains, A'(r) = A'_0 + r A'_1 stays affine.
"""

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

# A vector counts as a common null vector when |A v| <= NULL_TOL |A| |v| for every matrix
# (in column-balanced coordinates, where the model's mixed units no longer mask it).
NULL_TOL = 1e-10


def common_null_vector(matrices: Sequence[ArrayLike]) -> tuple[np.ndarray, np.ndarray]:
    """Unit vector v with M v = 0 for all the given n x n matrices, or ValueError.

    Columns are first scaled to unit norm (V in m/s and h in m give entries from 1e-7 to
    1e3; without the scaling every combination of their columns looks like a null vector).
    """
    stacked = np.vstack([np.asarray(m, dtype=float) for m in matrices])
    column_norms = np.linalg.norm(stacked, axis=0)
    column_scale = np.where(column_norms > 0.0, 1.0 / np.maximum(column_norms, 1e-300), 1.0)
    _, singular_values, vh = np.linalg.svd(stacked * column_scale)
    vector = vh[-1] * column_scale
    vector /= np.linalg.norm(vector)
    residual = max(
        np.linalg.norm(m @ vector) / max(np.linalg.norm(m), np.finfo(float).tiny) for m in matrices
    )
    if residual > NULL_TOL:
        raise ValueError(
            f'no gain-independent zero eigenvalue to deflate (relative residual {residual:.2g})'
        )
    return vector, column_scale


def deflate_zero_root(A: np.ndarray, vector: np.ndarray, column_scale: np.ndarray) -> np.ndarray:
    """A' (n-1 x n-1): A without the zero root whose right eigenvector is ``vector``.

    ``column_scale`` (from :func:`common_null_vector`) picks the pivot in balanced
    coordinates. Works on a stack (..., n, n) as well.
    """
    A = np.asarray(A, dtype=float)
    pivot = int(np.argmax(np.abs(vector / column_scale)))
    ratios = vector / vector[pivot]
    reduced = A - ratios[:, None] * A[..., pivot : pivot + 1, :]
    keep = [i for i in range(A.shape[-1]) if i != pivot]
    return reduced[..., keep, :][..., :, keep]
