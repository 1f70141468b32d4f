"""Archive of every mutually non-dominated solution evaluated (Pareto dominance on F)."""
from __future__ import annotations

import numpy as np
from pymoo.core.population import Population
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting


def non_dominated(pop) -> Population:
    """The feasible non-dominated members of `pop`, one per distinct X; while none is
    feasible, the least infeasible ones (as pymoo's MultiObjectiveArchive)."""
    if len(pop) == 0:
        return pop
    feasible = pop.get("FEAS")[:, 0]
    if feasible.any():
        candidates = pop[feasible]
        candidates = candidates[NonDominatedSorting().do(candidates.get("F"), only_non_dominated_front=True)]
    else:
        cv = pop.get("CV")[:, 0]
        candidates = pop[cv == cv.min()]
    seen, unique = set(), []
    for ind in candidates:
        key = tuple(np.asarray(ind.X).ravel().tolist())
        if key not in seen:
            seen.add(key)
            unique.append(ind)
    return Population(unique)


class NonDominatedArchive(Population):
    """Unbounded non-dominated archive; `add` returns the updated archive (pymoo's Archive protocol).

    Solutions already in the archive (the same objects) are ignored, so adding a
    generation twice costs little and changes nothing.
    """

    def add(self, sols) -> "NonDominatedArchive":
        members = {id(ind) for ind in self}
        new = [ind for ind in sols if id(ind) not in members]
        if not new:
            return self
        return NonDominatedArchive(list(non_dominated(Population(list(self) + new))))
