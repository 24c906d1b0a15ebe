"""Matrix norms for the tuner's hot paths, with numpy's arithmetic and without its argument
handling (a module of its own: the stages need it, and importing it pulls in no SciPy)."""

import math

import numpy as np


def frobenius_norm(matrix: np.ndarray) -> float:
    """Frobenius norm ||M||_F = sqrt(sum of m_ij^2), the arithmetic of numpy.linalg.norm (a
    dot of the flat entries), without its argument handling."""
    flat = matrix.ravel(order='K')
    return math.sqrt(flat.dot(flat))
