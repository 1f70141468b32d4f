"""Compiled per-step arithmetic of the closed loop (`closed_loop.run_pid`) around its two aba calls.

Each kernel does in one call what were several small numpy operations, the same operations in the same order
(products and sums rounded separately, as numpy's are), so the simulated data keep their bits. The controller's
sum K [q, dq, Q] is numpy's BLAS call (gemv; a row's dot for one joint, as numpy makes it). The step's vectors
are rows of one workspace (`workspace`), so that each call passes few arguments: numba's dispatch costs about
0.2 us per argument, at 275,000 steps per record.
"""
from __future__ import annotations

import numpy as np

from gfid_moo.compiled import cached_njit

HALF, STEP, FRICTION_HALF, NET, Q_MID, DQ_MID, TAU_MID = range(7)


def workspace(h_s: float, viscous: np.ndarray) -> np.ndarray:
    """Rows HALF, STEP, FRICTION_HALF (constants of the step) and NET, Q_MID, DQ_MID, TAU_MID (its vectors)."""
    work = np.zeros((7, len(viscous)))
    work[HALF], work[STEP] = 0.5 * h_s, h_s
    work[FRICTION_HALF] = viscous * work[HALF]
    return work


@cached_njit()
def net_torque(c_all, j, k_net, state, work):
    """NET = c_j - K_net [q, dq, Q]: the motor torque minus the viscous friction, held over the period."""
    if k_net.shape[0] == 1:
        work[NET] = c_all[j] - np.dot(k_net[0], state)
    else:
        work[NET] = c_all[j] - np.dot(k_net, state)


@cached_njit()
def midpoint_stage(state, ddq1, work, states, i):
    """The midpoint's state and torque: q + h/2 dq, dq + h/2 ddq1, net - f h/2 ddq1; states[i] = state."""
    p = ddq1.shape[0]
    states[i, :] = state
    for k in range(p):
        work[Q_MID, k] = state[k] + work[HALF, k] * state[p + k]
        work[DQ_MID, k] = state[p + k] + work[HALF, k] * ddq1[k]
        work[TAU_MID, k] = work[NET, k] - work[FRICTION_HALF, k] * ddq1[k]


@cached_njit()
def advance(state, ddq2, work):
    """One explicit-midpoint step of [q, dq, Q]: Q += q, q += h dq_mid, dq += h ddq2."""
    p = ddq2.shape[0]
    for k in range(p):
        state[2 * p + k] += state[k]
        state[k] += work[STEP, k] * work[DQ_MID, k]
        state[p + k] += work[STEP, k] * ddq2[k]
