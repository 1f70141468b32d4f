"""Migration between subpopulations (GEATbx `migrate`): the regional model of the paper's GA."""
from __future__ import annotations

from pymoo.core.population import Population

from gfid_moo.operators.ordering import population_order, round_half_up
from gfid_moo.errors import UsageError

TOPOLOGIES = ("ring", "complete")


class Migration:
    """Every `interval` generations each subpopulation copies its best round(rate * size)
    individuals out; each receiver replaces its worst as many with immigrants.

    "ring": subpopulation k sends to k + 1 (mod S).
    "complete": each receiver draws its immigrants at random, without repetition, from the
    emigrants of all other subpopulations, so every sender's emigrants are split among the others.
    """

    def __init__(self, interval: int = 20, rate: float = 0.2, topology: str = "ring"):
        if int(interval) != interval or interval < 1:
            raise UsageError(f"interval must be a positive integer (generations), got {interval}")
        if not 0.0 <= rate <= 1.0:
            raise UsageError(f"rate must be in [0, 1], got {rate}")
        if topology not in TOPOLOGIES:
            raise UsageError(f"topology must be one of {TOPOLOGIES}, got {topology!r}")
        self.interval = int(interval)
        self.rate = float(rate)
        self.topology = topology

    def is_due(self, n_gen: int) -> bool:
        """Whether migration happens after `n_gen` generations of evolution."""
        return n_gen > 0 and n_gen % self.interval == 0

    def n_migrants(self, size: int) -> int:
        return min(round_half_up(self.rate * size), size)

    def do(self, subpops, random_state=None) -> list[Population]:
        """New subpopulations (same sizes); immigrants are copies, senders keep their individuals."""
        n_sub = len(subpops)
        if n_sub < 2:
            return list(subpops)
        if self.topology == "complete" and random_state is None:
            raise UsageError('topology "complete" draws immigrants at random: pass random_state (a numpy Generator)')
        orders = [population_order(sub) for sub in subpops]
        counts = [self.n_migrants(len(sub)) for sub in subpops]
        emigrants = [list(sub[order[:n]]) for sub, order, n in zip(subpops, orders, counts)]

        new = []
        for k, (sub, order, n) in enumerate(zip(subpops, orders, counts)):
            if self.topology == "ring":
                pool = emigrants[(k - 1) % n_sub]
            else:
                pool = [ind for j in range(n_sub) if j != k for ind in emigrants[j]]
                pool = [pool[i] for i in random_state.choice(len(pool), size=min(n, len(pool)), replace=False)]
            immigrants = [ind.copy() for ind in pool[:n]]
            kept = list(sub[order[: len(sub) - len(immigrants)]])
            new.append(Population(kept + immigrants))
        return new
