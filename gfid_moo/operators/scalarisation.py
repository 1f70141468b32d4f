"""Scalarisation of the objective vector F into the GA's single ObjVal."""
from __future__ import annotations

import numpy as np


class WeightedSum:
    """ObjVal = F @ weights; `weights=None` weighs every objective 1.

    With equal weights and the objectives the terms of eq. (10) (sum_j Err_j,
    NofMFs / max NofMFs, NofRules / max NofRules) this is the paper's ObjVal.
    """

    def __init__(self, weights=None):
        if weights is not None:
            weights = np.asarray(weights, dtype=float)
            if weights.ndim != 1 or weights.size == 0 or not np.all(np.isfinite(weights)):
                raise ValueError(f"weights must be a non-empty 1-D array of finite numbers, got {weights!r}")
        self.weights = weights

    def check(self, n_obj: int) -> None:
        """Raise if the weights do not fit a problem with `n_obj` objectives."""
        if self.weights is not None and self.weights.size != n_obj:
            raise ValueError(f"weights has {self.weights.size} entries, the problem has n_obj = {n_obj}")

    def do(self, F) -> np.ndarray:
        """F (N, n_obj) -> ObjVal (N,)."""
        F = np.atleast_2d(np.asarray(F, dtype=float))
        self.check(F.shape[1])
        weights = np.ones(F.shape[1]) if self.weights is None else self.weights
        return F @ weights
