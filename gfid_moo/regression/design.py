"""Baseline selections of regressor blocks to compare the reduction of section 4 against.

`random_subset` draws blocks uniformly; `greedy_d_optimal` maximises log det of the (column-scaled) Gram
matrix of the stacked selection one block at a time, the classical D-optimal experiment design criterion.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from gfid_moo.regression.least_squares import column_rms
from gfid_moo.regression.reduction import check_blocks
from gfid_moo.errors import UsageError
from gfid_moo.threads import one_blas_thread

DEFAULT_RIDGE = 1e-8
"""Start matrix of the greedy D-optimal design: ridge * (mean diagonal of one block's Gram) * I."""


def _check_size(size, k):
    if not isinstance(size, (int, np.integer)) or isinstance(size, bool) or not 1 <= size <= k:
        raise UsageError(f"size must be an integer in [1, K={k}], got {size!r}")
    return int(size)


def random_subset(k: int, size: int, rng: np.random.Generator) -> np.ndarray:
    """`size` distinct block indices out of `k`, drawn uniformly by `rng`, sorted ascending."""
    if not isinstance(k, (int, np.integer)) or isinstance(k, bool) or k < 1:
        raise UsageError(f"K must be a positive integer, got {k!r}")
    size = _check_size(size, k)
    if not isinstance(rng, np.random.Generator):
        raise UsageError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    return np.sort(rng.choice(int(k), size=size, replace=False)).astype(np.int64)


def _logdet_spd(m: np.ndarray) -> np.ndarray:
    """log det of symmetric positive definite matrices stored as (p, p, K), by a vectorised Cholesky."""
    p = m.shape[0]
    low = np.zeros_like(m)
    logdet = np.zeros(m.shape[2])
    for j in range(p):
        d = m[j, j] - np.einsum("kj,kj->j", low[j, :j], low[j, :j]) if j else m[j, j].copy()
        d = np.maximum(d, np.finfo(float).tiny)
        low[j, j] = np.sqrt(d)
        logdet += np.log(d)
        for i in range(j + 1, p):
            s = m[i, j] - (np.einsum("kj,kj->j", low[i, :j], low[j, :j]) if j else 0.0)
            low[i, j] = s / low[j, j]
    return logdet


def greedy_d_optimal(blocks, size: int, scale_columns: bool = True, ridge: float = DEFAULT_RIDGE) -> np.ndarray:
    """Greedy D-optimal selection of `size` blocks, indices in the order added.

    Each step adds the block maximising det(G + A^T A) = det(G) det(I_p + A G^-1 A^T) (matrix determinant
    lemma), G being the Gram matrix of the selection so far. G starts as ridge * p_mean * I (p_mean = mean
    diagonal entry of one block's Gram matrix), so while the selection is rank deficient the lemma still
    applies and the unexplored directions dominate the gain. Ties go to the lowest index.
    """
    blocks = check_blocks(blocks)
    k, p, n = blocks.shape
    size = _check_size(size, k)
    if not isinstance(scale_columns, (bool, np.bool_)):
        raise UsageError(f"scale_columns must be True or False, got {scale_columns!r}")
    if not (np.isfinite(ridge) and ridge > 0):
        raise UsageError(f"ridge must be a finite number > 0, got {ridge!r}")
    scale = column_rms(blocks) if scale_columns else np.ones(n)
    pairs = [(a, b) for a in range(p) for b in range(a, p)]
    with one_blas_thread():
        x = np.ascontiguousarray((blocks / scale).transpose(2, 1, 0))   # (n, p, K)
        xf = x.reshape(n, p * k)
        gram = ridge * (np.einsum("ij,ij->", xf, xf) / (k * n)) * np.eye(n)
        free = np.ones(k, bool)
        selected = []
        m = np.empty((p, p, k))
        for _ in range(size):
            inv_chol = solve_triangular(np.linalg.cholesky(gram), np.eye(n), lower=True)
            z = (inv_chol @ xf).reshape(n, p, k)                        # L^-1 A_j^T, G = L L^T
            for a, b in pairs:                                          # I_p + A G^-1 A^T
                np.einsum("ij,ij->j", z[:, a], z[:, b], out=m[a, b])
                m[b, a] = m[a, b]
                if a == b:
                    m[a, a] += 1.0
            gain = np.where(free, _logdet_spd(m), -np.inf)
            j = int(np.argmax(gain))
            selected.append(j)
            free[j] = False
            a_j = x[:, :, j]
            gram = gram + a_j @ a_j.T
    return np.array(selected, dtype=np.int64)


def log_det_information(blocks, indices, scale_columns: bool = True) -> float:
    """log det of the Gram matrix of the stacked blocks `indices` (columns scaled by their RMS over all blocks)."""
    blocks = np.asarray(blocks, dtype=np.float64)
    indices = np.asarray(indices)
    scale = column_rms(blocks) if scale_columns else np.ones(blocks.shape[2])
    stacked = (blocks[indices] / scale).reshape(-1, blocks.shape[2])
    sign, logdet = np.linalg.slogdet(stacked.T @ stacked)
    return float(logdet) if sign > 0 else -np.inf
