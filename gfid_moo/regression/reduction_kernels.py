"""Compiled per-candidate refinement for the reduction's branch and bound (see `reduction._Scan`).

For a candidate block A_j and the eigen decomposition G = V diag(lam) V^T, the Gram matrix of G + A_j^T A_j
in the eigenbasis is diag(lam) + B^T B with B = A_j V (p x n). Every bound below is the Rayleigh quotient of
an explicit unit vector, so lambda'_min <= ub and lambda'_max >= lb whatever the vectors are; Davidson steps
only make them tighter.
"""
from __future__ import annotations

import numpy as np

from gfid_moo.compiled import REORDER_SUMS, cached_njit


@cached_njit(fastmath=REORDER_SUMS)
def _pair_min(a, b, c):
    return 0.5 * (a + c) - np.sqrt((0.5 * (a - c)) ** 2 + b * b)


@cached_njit(fastmath=REORDER_SUMS)
def _pair_max(a, b, c):
    return 0.5 * (a + c) + np.sqrt((0.5 * (a - c)) ** 2 + b * b)


@cached_njit(fastmath=REORDER_SUMS)
def _pair_vector(a, b, c, ev):
    """Unit eigenvector of [[a, b], [b, c]] for its eigenvalue ev (e1 if degenerate)."""
    u1, u2 = b, ev - a
    w1, w2 = ev - c, b
    if u1 * u1 + u2 * u2 < w1 * w1 + w2 * w2:
        u1, u2 = w1, w2
    norm = np.sqrt(u1 * u1 + u2 * u2)
    if norm == 0.0:
        return 1.0, 0.0
    return u1 / norm, u2 / norm


@cached_njit(fastmath=REORDER_SUMS)
def _side(bmat, lam, a, b, low, iterations, x, bx, t, bt, gx):
    """Extreme Ritz value on the pair (v_a, v_b), improved by Davidson steps: an upper bound on lambda'_min
    (low) or a lower bound on lambda'_max. x, bx, t, bt, gx are work arrays."""
    p, n = bmat.shape
    daa = lam[a]
    dbb = lam[b]
    dab = 0.0
    for q in range(p):
        daa += bmat[q, a] * bmat[q, a]
        dbb += bmat[q, b] * bmat[q, b]
        dab += bmat[q, a] * bmat[q, b]
    theta = _pair_min(daa, dab, dbb) if low else _pair_max(daa, dab, dbb)
    ya, yb = _pair_vector(daa, dab, dbb, theta)
    x[:] = 0.0
    x[a] = ya
    x[b] = yb
    for q in range(p):
        bx[q] = ya * bmat[q, a] + yb * bmat[q, b]
    for _ in range(iterations):
        for k in range(n):                                   # gx = G' x, t = (theta - lam)^-1 (G' x - theta x)
            s = lam[k] * x[k]
            for q in range(p):
                s += bmat[q, k] * bx[q]
            gx[k] = s
            gap = theta - lam[k]
            t[k] = (s - theta * x[k]) / gap if gap != 0.0 else 0.0
        proj = 0.0
        for k in range(n):
            proj += x[k] * t[k]
        norm = 0.0
        for k in range(n):
            t[k] -= proj * x[k]
            norm += t[k] * t[k]
        norm = np.sqrt(norm)
        if not norm > 1e-12:
            break
        h12 = 0.0
        h22 = 0.0
        for k in range(n):
            t[k] /= norm
            h12 += gx[k] * t[k]
            h22 += lam[k] * t[k] * t[k]
        for q in range(p):
            s = 0.0
            for k in range(n):
                s += bmat[q, k] * t[k]
            bt[q] = s
            h22 += s * s
        mu = _pair_min(theta, h12, h22) if low else _pair_max(theta, h12, h22)
        if not ((mu < theta) if low else (mu > theta)):
            break
        c1, c2 = _pair_vector(theta, h12, h22, mu)
        for k in range(n):
            x[k] = c1 * x[k] + c2 * t[k]
        for q in range(p):
            bx[q] = c1 * bx[q] + c2 * bt[q]
        converged = abs(theta - mu) <= 1e-15 * abs(theta)
        theta = mu
        if converged:
            break
    return theta


@cached_njit(fastmath=REORDER_SUMS, nogil=True)
def refine(blocks, vec, lam, idx, lb, ub, lim, iterations, out_lb, out_ub, out_keep):
    """Tighter bounds for the candidates idx: out_lb <= lambda'_max, out_ub >= lambda'_min. Starts are the
    pair (0, 1) of the lowest and the pairs of the 3 highest eigenvectors, then the other low pairs; a
    candidate is dropped (out_keep False) as soon as its bound lb / ub exceeds lim."""
    _, p, n = blocks.shape
    bmat = np.empty((p, n))
    x = np.empty(n)
    t = np.empty(n)
    gx = np.empty(n)
    bx = np.empty(p)
    bt = np.empty(p)
    starts = [(0, 1, True), (n - 1, n - 2, False), (n - 2, n - 3, False), (1, 2, True),
              (n - 1, n - 3, False), (0, 2, True)]
    for c in range(idx.size):
        j = idx[c]
        bmat[:] = 0.0
        for q in range(p):
            for i in range(n):
                a = blocks[j, q, i]
                for k in range(n):
                    bmat[q, k] += a * vec[i, k]
        lo, hi = lb[c], ub[c]
        keep = True
        for a, b, low in starts:
            if a < 0 or b < 0 or a >= n or b >= n:
                continue
            theta = _side(bmat, lam, a, b, low, iterations, x, bx, t, bt, gx)
            if low:
                hi = min(hi, theta)
            else:
                lo = max(lo, theta)
            if hi > 0.0 and lo / hi > lim:
                keep = False
                break
        out_lb[c] = lo
        out_ub[c] = hi
        out_keep[c] = keep


@cached_njit(fastmath=REORDER_SUMS)
def _top_vector3(h00, h01, h02, h11, h12, h22):
    """Unit eigenvector of the largest eigenvalue of a symmetric 3 x 3 matrix (closed form; e1 if degenerate)."""
    q = (h00 + h11 + h22) / 3.0
    off = h01 * h01 + h02 * h02 + h12 * h12
    scale = np.sqrt(((h00 - q) ** 2 + (h11 - q) ** 2 + (h22 - q) ** 2 + 2.0 * off) / 6.0)
    if not scale > 0.0:
        return 1.0, 0.0, 0.0
    b00, b11, b22 = (h00 - q) / scale, (h11 - q) / scale, (h22 - q) / scale
    b01, b02, b12 = h01 / scale, h02 / scale, h12 / scale
    det = b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02) + b02 * (b01 * b12 - b11 * b02)
    theta = q + 2.0 * scale * np.cos(np.arccos(min(1.0, max(-1.0, 0.5 * det))) / 3.0)
    r = ((h00 - theta, h01, h02), (h01, h11 - theta, h12), (h02, h12, h22 - theta))
    best, y0, y1, y2 = 0.0, 1.0, 0.0, 0.0
    for u, v in ((r[0], r[1]), (r[0], r[2]), (r[1], r[2])):
        c0 = u[1] * v[2] - u[2] * v[1]
        c1 = u[2] * v[0] - u[0] * v[2]
        c2 = u[0] * v[1] - u[1] * v[0]
        norm = np.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
        if norm > best:
            best, y0, y1, y2 = norm, c0 / norm, c1 / norm, c2 / norm
    return y0, y1, y2


@cached_njit(fastmath=REORDER_SUMS)
def _corrected(theta, xk, wk, lam_known, lam_rest, aat, low, z, aatz):
    """Extreme Ritz value on span{x, t}, t = A^T A x, x = sum_a xk_a v_a (unit, R(x) = theta), w_a = A v_a
    (wk is (p, a)); z, aatz are work arrays.

    t enters through v_a . t = w_a . z (z = A x) and |t|^2 = z^T A A^T z; t^T G t is bounded by lam_rest
    (above for low, below otherwise) on the part of t outside the known eigenvectors, which keeps the value
    on the safe side (an extreme eigenvalue of a 2 x 2 matrix is monotone in its diagonal)."""
    p, na = wk.shape
    for q in range(p):
        v = 0.0
        for a in range(na):
            v += wk[q, a] * xk[a]
        z[q] = v
    t2 = 0.0
    s = 0.0
    u2 = 0.0
    for q in range(p):
        v = 0.0
        for r in range(p):
            v += aat[q, r] * z[r]
        aatz[q] = v
        t2 += z[q] * v
        s += z[q] * z[q]
        u2 += v * v
    h12 = t2
    h22 = u2
    known = 0.0
    for a in range(na):
        c = 0.0
        for q in range(p):
            c += wk[q, a] * z[q]
        h12 += lam_known[a] * xk[a] * c
        h22 += lam_known[a] * c * c
        known += c * c
    h22 += lam_rest * max(t2 - known, 0.0)
    nt2 = t2 - s * s                                  # |t - (x . t) x|^2
    if not nt2 > 1e-3 * t2:
        return theta
    off = (h12 - s * theta) / np.sqrt(nt2)
    diag = (h22 - 2.0 * s * h12 + s * s * theta) / nt2
    value = _pair_min(theta, off, diag) if low else _pair_max(theta, off, diag)
    return min(value, theta) if low else max(value, theta)


@cached_njit(fastmath=REORDER_SUMS, nogil=True)
def corrected_bounds(w, d, aat, lam_known, lam_rest_low, lam_rest_top, idx, lb, ub, lim, out_lb, out_ub, out_keep):
    """`_corrected` bounds for the candidates idx from w (K, p, 5) = A_j [v_0, v_1, v_{n-3}, v_{n-2}, v_{n-1}]
    and d (K, 5) their Rayleigh quotients: lambda'_min from x on the pair (v_0, v_1), lambda'_max from x on
    the 3 highest; a candidate is dropped (out_keep False) as soon as lb / ub exceeds lim."""
    p = w.shape[1]
    xk = np.zeros(5)
    z = np.empty(p)
    aatz = np.empty(p)
    for c in range(idx.size):
        j = idx[c]
        wk = w[j]
        dj = d[j]
        off = 0.0
        for q in range(p):
            off += wk[q, 0] * wk[q, 1]
        theta = _pair_min(dj[0], off, dj[1])
        xk[:] = 0.0
        xk[0], xk[1] = _pair_vector(dj[0], off, dj[1], theta)
        hi = min(ub[c], _corrected(theta, xk, wk, lam_known, lam_rest_low, aat[j], True, z, aatz))
        lo = lb[c]
        keep = not (hi > 0.0 and lo / hi > lim)
        if keep:
            h01 = 0.0
            h02 = 0.0
            h12 = 0.0
            for q in range(p):
                h01 += wk[q, 2] * wk[q, 3]
                h02 += wk[q, 2] * wk[q, 4]
                h12 += wk[q, 3] * wk[q, 4]
            y0, y1, y2 = _top_vector3(dj[2], h01, h02, dj[3], h12, dj[4])
            theta = (y0 * y0 * dj[2] + y1 * y1 * dj[3] + y2 * y2 * dj[4]
                     + 2.0 * (y0 * y1 * h01 + y0 * y2 * h02 + y1 * y2 * h12))
            xk[0] = 0.0
            xk[1] = 0.0
            xk[2], xk[3], xk[4] = y0, y1, y2
            lo = max(lo, _corrected(theta, xk, wk, lam_known, lam_rest_top, aat[j], False, z, aatz))
            keep = not (hi > 0.0 and lo / hi > lim)
        out_lb[c] = lo
        out_ub[c] = hi
        out_keep[c] = keep


@cached_njit(fastmath=REORDER_SUMS, nogil=True)
def stage1_bounds(w, lam_known, block_top, n_top, out_d, out_lb, out_ub):
    """For every candidate: d_a = R(v_a) = lam_a + |w_a|^2 (w (K, p, a) = A_j v_a), lambda'_max >=
    max(d of the last n_top, sigma_max(A_j)^2), lambda'_min <= the lower Ritz value on (v_0, v_1)."""
    k, p, na = w.shape
    for j in range(k):
        top = block_top[j]
        for a in range(na):
            v = lam_known[a]
            for q in range(p):
                v += w[j, q, a] * w[j, q, a]
            out_d[j, a] = v
            if a >= na - n_top and v > top:
                top = v
        out_lb[j] = top
        if na == 1:
            out_ub[j] = out_d[j, 0]
        else:
            off = 0.0
            for q in range(p):
                off += w[j, q, 0] * w[j, q, 1]
            out_ub[j] = _pair_min(out_d[j, 0], off, out_d[j, 1])
