"""Fitness-based reinsertion (GEATbx `reins`): the best offspring replace the worst parents."""
from __future__ import annotations

from pymoo.core.population import Population

from gfid_moo.operators.ordering import population_order, round_half_up
from gfid_moo.errors import UsageError


class FitnessReinsertion:
    """Insert the best round(rate * len(off)) offspring in place of the worst parents.

    The `n_elite` best parents always survive, so with a generation gap below 1 or
    n_elite >= 1 the best individual of a subpopulation is never lost. Sizes are kept.
    """

    def __init__(self, rate: float = 1.0, n_elite: int = 1):
        if not 0.0 <= rate <= 1.0:
            raise UsageError(f"rate must be in [0, 1], got {rate}")
        if int(n_elite) != n_elite or n_elite < 0:
            raise UsageError(f"n_elite must be a non-negative integer, got {n_elite}")
        self.rate = float(rate)
        self.n_elite = int(n_elite)

    def do(self, pop, off) -> Population:
        """The next subpopulation (same size as `pop`): surviving parents, then inserted offspring."""
        n_insert = min(round_half_up(self.rate * len(off)), max(len(pop) - self.n_elite, 0))
        survivors = pop[population_order(pop)[: len(pop) - n_insert]]
        inserted = off[population_order(off)[:n_insert]]
        return Population(list(survivors) + list(inserted))
