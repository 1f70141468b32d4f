"""The total order every ranking, reinsertion and migration step shares: feasible first."""
from __future__ import annotations

import numpy as np

from gfid_moo.errors import UsageError


def feasibility_order(objval, cv) -> np.ndarray:
    """Indices best first: feasible (cv <= 0) by ObjVal, then infeasible by cv, then ObjVal (NaN last).

    This is pymoo's constraint handling (feasibility first, infeasible by constraint
    violation) turned into a total order; ties keep their index order.
    """
    objval = np.asarray(objval, dtype=float).reshape(-1)
    cv = np.asarray(cv, dtype=float).reshape(-1)
    if objval.shape != cv.shape:
        raise UsageError(f"objval and cv must have the same length, got {objval.size} and {cv.size}")
    violation = np.where(np.isnan(cv), np.inf, np.maximum(cv, 0.0))
    objval = np.where(np.isnan(objval), np.inf, objval)
    return np.lexsort((objval, violation))


def population_order(pop) -> np.ndarray:
    """`feasibility_order` of a population whose individuals carry "objval" (and CV)."""
    if len(pop) == 0:
        return np.zeros(0, dtype=int)
    objval = pop.get("objval")
    if any(v is None for v in objval):
        raise UsageError('every individual needs an "objval" (set by the scalarisation) before it can be ordered')
    return feasibility_order(objval.astype(float), pop.get("CV")[:, 0])


def round_half_up(value: float) -> int:
    """GEATbx rounds counts as floor(x + 0.5), not to even."""
    return int(np.floor(value + 0.5))
