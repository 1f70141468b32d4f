"""Keeping excitation trajectories within position, speed and acceleration limits by scaling, not by rejection.

Each joint's oscillation q_j - c_j is scaled down (never up) to the largest factor the allowed range, speed
and acceleration take on the problem's grid, and its offset c_j shifted into the range that leaves. The rest
projection is linear, so a scaled trajectory still starts and ends at rest; torque and collisions are left to
the problem's constraints.
"""
from __future__ import annotations

import numpy as np
from pymoo.core.repair import Repair

from gfid_moo.data.rest_fourier import join_genes, split_genes

INSIDE = 1e-9  # the repaired grid extremes stay this share of each limit inside it


class FourierLimitRepair(Repair):
    """Scales every joint of an ExcitationProblem's genes into the allowed limits (module docstring)."""

    def _do(self, problem, X, **kwargs):
        X = np.asarray(X, dtype=float)
        if len(X) == 0:
            return X
        factor, low, high = problem.joint_scales(X)
        scale = np.minimum(1.0, factor * (1 - INSIDE))
        a, b, c = split_genes(X, problem.n_joints, problem.settings.n_harmonics)
        allowed = problem.allowed
        slack = INSIDE * (allowed.q_upper - allowed.q_lower)
        first = allowed.q_lower - scale * low + slack
        last = allowed.q_upper - scale * high - slack
        c = np.where(first <= last, np.clip(c, first, np.maximum(first, last)), 0.5 * (first + last))
        return join_genes(a * scale[..., None], b * scale[..., None], c)
