"""Offspring duplicates by hashing X: pymoo's default test (Euclidean distance <= 1e-16 between every pair of
X) for the duplicates it finds in practice, equal X, in linear time instead of a distance matrix per mating."""
from __future__ import annotations

import numpy as np
from pymoo.core.duplicate import DuplicateElimination


def equal_x_keys(pop) -> list[bytes]:
    """Each individual's X as bytes, -0.0 as 0.0 (equal at distance 0)."""
    if len(pop) == 0:
        return []
    return [row.tobytes() for row in np.array([individual.X for individual in pop], dtype=float) + 0.0]


class EqualXElimination(DuplicateElimination):
    """An individual is a duplicate when its X equals that of one before it or of one in the other populations."""

    def _do(self, pop, other, is_duplicate):
        seen = set() if other is None else set(equal_x_keys(other))
        for i, key in enumerate(equal_x_keys(pop)):
            if key in seen:
                is_duplicate[i] = True
            else:
                seen.add(key)
        return is_duplicate
