"""Computed eigenvalues against published ones: pairing and relative differences (used by
`hsv trim` and the report)."""

from collections.abc import Sequence

import numpy as np


def match_roots(
    computed: Sequence[complex] | np.ndarray, published: Sequence[complex]
) -> list[tuple[complex, complex | None]]:
    """Pairs (ours, paper's) nearest first, each root used once; unmatched roots get None."""
    remaining = list(computed)
    pairs: list[tuple[complex, complex | None]] = []
    for root in published:
        index = int(np.argmin([abs(candidate - root) for candidate in remaining]))
        pairs.append((remaining.pop(index), root))
    return pairs + [(root, None) for root in remaining]


def relative_difference(ours: complex, theirs: complex | None) -> float:
    if theirs is None or theirs == 0:
        return float('nan')
    return abs(ours - theirs) / abs(theirs)
