"""Compiled parts of the consequent least squares: the FLS columns of the design matrices, from the active rules
only, and the leave-one-sample-out residuals from the hat matrix's diagonal blocks.

Column (l, j) of the FLS standing for unknown u (phi = wbar_l x_j, x_0 = 1, `consequents.LeastSquaresFit`):
tau_u = phi W_u + x_j sum_m (d wbar_l / dx_m) V_um + wbar_l V_uj, with wbar_l = omega_l w_l / sum_m omega_m w_m
over the active rules (`fuzzy.active_rules.rule_strengths`).
"""
from __future__ import annotations

import numpy as np

from gfid_moo.compiled import cached_njit
from gfid_moo.fuzzy.active_rules import rule_strengths


@cached_njit(nogil=True)
def fill_fls_columns(a_t, rows, first_column, x, w_u, v_u, centres, inv_s2, log_weight, n_active, relevant,
                     gradient):
    """Write every FLS f's columns into a_t[rows[f], first_column[f]:]: rule slots in order, in each the bias
    and then the relevant inputs. a_t (N, C, K p) the design matrices transposed; x (K, n); w_u (K, p); v_u (K, p, n) (dD/dx -> tau, used
    when gradient); centres, inv_s2 (n_fls, L, n) of each active rule's MF per input (inv_s2 = 0 on irrelevant
    inputs); log_weight (n_fls, L) log omega; n_active (n_fls,); relevant (n_fls, n)."""
    n_fls, n_slots, n_in = centres.shape
    n_samples, n_joints = w_u.shape
    z = np.empty(n_slots)
    dlog = np.empty((n_slots, n_in))
    dwbar = np.empty((n_slots, n_in))
    mean = np.empty(n_in)
    along = np.empty((n_slots, n_joints))
    for f in range(n_fls):
        count = n_active[f]
        if count == 0:
            continue
        row_of = rows[f]
        for k in range(n_samples):
            rule_strengths(x[k], centres[f], inv_s2[f], log_weight[f], count, z, dlog)
            if gradient:
                for i in range(n_in):
                    mean[i] = 0.0
                    for s in range(count):
                        mean[i] += z[s] * dlog[s, i]
                for s in range(count):
                    for i in range(n_in):
                        dwbar[s, i] = (dlog[s, i] - mean[i]) * z[s]
                    for pj in range(n_joints):
                        total = dwbar[s, 0] * v_u[k, pj, 0]
                        for i in range(1, n_in):
                            total += dwbar[s, i] * v_u[k, pj, i]
                        along[s, pj] = total
            column = first_column[f]
            for s in range(count):
                for j in range(n_in + 1):
                    if j > 0 and not relevant[f, j - 1]:
                        continue
                    x_j = 1.0 if j == 0 else x[k, j - 1]
                    base = z[s] * x_j
                    for pj in range(n_joints):
                        value = base * w_u[k, pj]
                        if gradient:
                            value += along[s, pj] * x_j
                            if j > 0:
                                value += z[s] * v_u[k, pj, j - 1]
                        a_t[row_of, column, k * n_joints + pj] = value
                    column += 1


@cached_njit(nogil=True)
def fill_constant_columns(a_t, rows, column, w_u):
    """a_t[rows[i], column[i]] = W_u (K p,) flattened: the constant column of unknown u."""
    for i in range(rows.shape[0]):
        a_t[rows[i], column[i]] = w_u


@cached_njit(nogil=True)
def press_residuals(spread_t, a_s, residual, block):
    """Leave-one-sample-out residuals (N, R): per sample k, (I - H_kk)^-1 r_k with H_kk = S_k A_k' the hat
    matrix's diagonal block, S' = (A'A + ridge)^-1 A' (spread_t) and A' (a_s) on unit-scaled columns, (N, C, R)."""
    n_ind, n_cols, n_rows = a_s.shape
    n_blocks = n_rows // block
    out = np.empty((n_ind, n_rows))
    hat = np.empty((block, block, n_blocks))
    m = np.empty((block, block))
    rhs = np.empty(block)
    for ind in range(n_ind):
        hat[:] = 0.0
        for c in range(n_cols):  # H_kk is symmetric: its upper triangle, each entry a sum over columns
            spread = spread_t[ind, c].reshape(n_blocks, block)
            column = a_s[ind, c].reshape(n_blocks, block)
            for i in range(block):
                for j in range(i, block):
                    entry = hat[i, j]
                    for k in range(n_blocks):
                        entry[k] += spread[k, i] * column[k, j]
        for k in range(n_blocks):
            for i in range(block):
                for j in range(block):
                    m[i, j] = (1.0 if i == j else 0.0) - (hat[i, j, k] if j >= i else hat[j, i, k])
                rhs[i] = residual[ind, k * block + i]
            _solve_in_place(m, rhs)
            for i in range(block):
                out[ind, k * block + i] = rhs[i]
    return out


@cached_njit(nogil=True)
def _solve_in_place(m, rhs):
    """rhs <- m^-1 rhs by Gaussian elimination with partial pivoting (m is overwritten)."""
    n = m.shape[0]
    for col in range(n):
        pivot = col
        for r in range(col + 1, n):
            if abs(m[r, col]) > abs(m[pivot, col]):
                pivot = r
        if pivot != col:
            for c in range(n):
                m[col, c], m[pivot, c] = m[pivot, c], m[col, c]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for r in range(col + 1, n):
            factor = m[r, col] / m[col, col]
            for c in range(col, n):
                m[r, c] -= factor * m[col, c]
            rhs[r] -= factor * rhs[col]
    for r in range(n - 1, -1, -1):
        total = rhs[r]
        for c in range(r + 1, n):
            total -= m[r, c] * rhs[c]
        rhs[r] = total / m[r, r]
