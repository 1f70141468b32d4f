"""NSGA-II's survival (pymoo 0.6.2, `RankAndCrowding`) with the feasibility split read from one list of the
individuals' constraint violations: pymoo's `split_by_feasibility` reads F, CV and FEAS through
`Population.get`, about 4 ms a generation for 200 individuals. The same survivors in the same order
(tests/test_operators.py)."""
from __future__ import annotations

import numpy as np
from pymoo.core.population import Population
from pymoo.operators.survival.rank_and_crowding import RankAndCrowding
from pymoo.util import default_random_state


class RankAndCrowdingSurvival(RankAndCrowding):
    """pymoo's RankAndCrowding: feasible individuals by rank and crowding, then infeasible ones by violation."""

    @default_random_state
    def do(self, problem, pop, *args, n_survive=None, random_state=None, return_indices=False, **kwargs):
        if len(pop) == 0 or return_indices or not problem.has_constraints():
            return super().do(problem, pop, *args, n_survive=n_survive, random_state=random_state,
                              return_indices=return_indices, **kwargs)
        n_survive = min(len(pop) if n_survive is None else n_survive, len(pop))
        violation = np.array([individual.CV[0] for individual in pop])
        feasible = np.array([individual.FEAS[0] for individual in pop], dtype=bool)
        feas, infeas = np.flatnonzero(feasible), np.flatnonzero(~feasible)
        infeas = infeas[np.argsort(violation[infeas])]
        survivors = Population()
        if len(feas):
            survivors = self._do(problem, pop[feas], *args, n_survive=min(len(feas), n_survive),
                                 random_state=random_state, **kwargs)
        n_remaining = n_survive - len(survivors)
        if n_remaining > 0:
            survivors = Population.merge(survivors, pop[infeas[:n_remaining]])
        return survivors
