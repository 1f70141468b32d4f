"""Compiled per-step arithmetic of the closed loop (`closed_loop.run_pid`) around its two aba calls.

Each kernel does in one call what were three to five small numpy operations, the same operations in the same
order (products and sums rounded separately, as numpy's are), so the simulated data keep their bits. The
controller's sum K [q, dq, Q] stays numpy's dot: OpenBLAS orders its fused multiply-adds differently for
different numbers of joints.
"""
from __future__ import annotations

from gfid_moo.compiled import cached_njit


@cached_njit()
def midpoint_stage(state, half, ddq1, net, friction_half, row, q_mid, dq_mid, tau_mid):
    """The midpoint's state and torque: q + h/2 dq, dq + h/2 ddq1, net - f h/2 ddq1; row[:] = state."""
    p = net.shape[0]
    row[:] = state
    for i in range(p):
        q_mid[i] = state[i] + half[i] * state[p + i]
        dq_mid[i] = state[p + i] + half[i] * ddq1[i]
        tau_mid[i] = net[i] - friction_half[i] * ddq1[i]


@cached_njit()
def advance(state, step, dq_mid, ddq2):
    """One explicit-midpoint step of [q, dq, Q]: Q += q, q += h dq_mid, dq += h ddq2."""
    p = dq_mid.shape[0]
    for i in range(p):
        state[2 * p + i] += state[i]
        state[i] += step[i] * dq_mid[i]
        state[p + i] += step[i] * ddq2[i]
