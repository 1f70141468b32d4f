"""Stochastic universal sampling (Baker 1987; section 3: minimal spread, zero bias)."""
from __future__ import annotations

import numpy as np
from pymoo.core.selection import Selection

from gfid_moo.errors import UsageError


def stochastic_universal_sampling(fitness, n_select: int, random_state) -> np.ndarray:
    """Indices of `n_select` picks, sorted: one spin, `n_select` equally spaced pointers.

    Individual i is picked floor(e_i) or ceil(e_i) times, e_i = n_select fitness_i / sum(fitness).
    """
    fitness = np.asarray(fitness, dtype=float).reshape(-1)
    if fitness.size == 0 or np.any(~np.isfinite(fitness)) or np.any(fitness < 0) or fitness.sum() <= 0:
        raise UsageError("fitness must be finite, non-negative and not all zero")
    cumulative = np.cumsum(fitness)
    step = cumulative[-1] / n_select
    pointers = (random_state.random() + np.arange(n_select)) * step
    picks = np.searchsorted(cumulative, pointers, side="right")
    # a pointer rounded onto the total belongs to the last individual with fitness > 0
    return np.minimum(picks, np.flatnonzero(fitness > 0)[-1])


class StochasticUniversalSampling(Selection):
    """pymoo Selection drawing all n_select * n_parents parents in one SUS spin, then shuffling.

    Needs `fitness=` (higher is better), e.g. from `LinearRanking().do(pop)`.
    """

    def _do(self, problem, pop, n_select, n_parents, fitness=None, random_state=None, **kwargs):
        if fitness is None:
            raise UsageError("StochasticUniversalSampling needs fitness= (one non-negative value per individual)")
        if len(fitness) != len(pop):
            raise UsageError(f"fitness has {len(fitness)} values for a population of {len(pop)}")
        picks = stochastic_universal_sampling(fitness, n_select * n_parents, random_state)
        return random_state.permutation(picks).reshape(n_select, n_parents)
