"""Offspring duplicates by hashing X: pymoo's default test (Euclidean distance <= 1e-16 between every pair of
X) for the duplicates it finds in practice, equal X, in linear time instead of a distance matrix per mating."""
from __future__ import annotations

import numpy as np
from pymoo.core.duplicate import HashDuplicateElimination


def equal_x_key(item) -> bytes:
    """An individual's X as bytes, -0.0 as 0.0 (equal at distance 0); a key is its own key (pymoo applies the
    key function to the key again)."""
    return item if isinstance(item, bytes) else (np.asarray(item.X) + 0.0).tobytes()


class EqualXElimination(HashDuplicateElimination):
    """An individual is a duplicate when its X equals that of one before it or of one in the other populations."""

    def __init__(self):
        super().__init__(func=equal_x_key)
