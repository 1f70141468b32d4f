"""Linear ranking fitness assignment (GEATbx `ranking`, section 3: "rather low selection pressure")."""
from __future__ import annotations

import numpy as np

from gfid_moo.operators.ordering import population_order
from gfid_moo.errors import UsageError


def linear_ranking(n: int, selective_pressure: float) -> np.ndarray:
    """Fitness of positions 1 (worst) .. n (best).

    Fit(pos) = 2 - SP + 2 (SP - 1) (pos - 1) / (n - 1); the mean is 1 and the best is SP.
    """
    if n == 1:
        return np.ones(1)
    pos = np.arange(1, n + 1)
    return 2.0 - selective_pressure + 2.0 * (selective_pressure - 1.0) * (pos - 1) / (n - 1)


class LinearRanking:
    """Fitness from the feasibility-first order of a population: best gets SP, mean is 1."""

    def __init__(self, selective_pressure: float = 1.7):
        if not 1.0 <= selective_pressure <= 2.0:
            raise UsageError(f"selective_pressure must be in [1, 2], got {selective_pressure}")
        self.selective_pressure = float(selective_pressure)

    def do(self, pop) -> np.ndarray:
        """Fitness (N,) of the individuals of `pop`, higher is better."""
        order = population_order(pop)
        fitness = np.empty(len(pop))
        fitness[order[::-1]] = linear_ranking(len(pop), self.selective_pressure)
        return fitness
