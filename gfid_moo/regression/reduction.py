"""Training-data reduction by greedy block selection (section 4 Steps 1-4, stopping rule of section 6).

The regressor is given in block form, ``blocks[l]`` = A_l of eq. (6), shape (K, p, n): K samples, p rows
(one per joint), n unknowns. The reduction picks a small set M of blocks whose stacked matrix minA is well
conditioned. Where the paper's text is weak (Step 4's stopping rule, unscaled columns), the code does this:

* Columns are divided by their RMS over all K*p rows first (``scale_columns=True``): the condition number of
  the unscaled matrix is dominated by its largest column. ``cond_unscaled_`` reports the unscaled one too.
* cond is sigma_1 / sigma_r over the numerically nonzero singular values (sigma > RANK_RTOL * sigma_1), i.e.
  eq. (8) with the pseudo-inverse norm. Blocks are ranked by (rank descending, cond ascending): while minA is
  rank deficient a block raising its rank beats one that does not, and Step 2 sorts the single blocks by the
  same key, so Step 3 starts from a block of full row rank (a sample at rest has cond 1 but rank 1).
* Step 4 stops when cond < sn AND both extreme singular values of minA / sqrt(number of blocks), which do not
  grow with the number of rows, changed relatively by no more than ``tol`` in the last iteration; or at
  ``max_blocks``.
* Ties (relative difference <= TIE_RTOL) go to the block earliest in the Step-2 order, then the lowest index.

The criterion is computed from the Gram matrix, kappa = lambda_max / lambda_r of G + A_j^T A_j with
G = minA^T minA (kappa = cond^2); the reported ``cond_`` comes from an SVD of the stacked selection.
``method="exact"`` evaluates kappa for every candidate at every step. ``method="fast"`` evaluates it, with
the same code and so to the same bits, only for candidates that rigorous lower bounds on kappa cannot
exclude, and therefore selects the same blocks (gfid_moo.regression.reduction_scan).
"""
from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gfid_moo.regression.least_squares import column_rms, condition_number, singular_values
from gfid_moo.regression.reduction_scan import (  # noqa: F401 (RANK_RTOL, TIE_RTOL: part of the API)
    RANK_RTOL, TIE_RTOL, ExactScan, Scan, SplitScan, add_grams, block_spectra, rank_and_kappa,
)
from gfid_moo.errors import UsageError
from gfid_moo.threads import one_blas_thread

DEFAULT_SN = 4.0
"""S_n of section 4 (the paper's 4)."""
DEFAULT_TOL = 5e-4
"""Tolerance of the section-6 stopping rule (the paper's 0.0005)."""
_LAM_RTOL = RANK_RTOL**2
_SPLIT_MIN = 4096  # fewer candidates are not split between threads

HISTORY_DTYPE = np.dtype(
    [("n_blocks", np.int64), ("cond", float), ("sigma_max", float), ("sigma_min", float), ("rank", np.int64)]
)


@dataclass(frozen=True, eq=False)
class ReductionResult:
    """Outcome of :func:`reduce_training_set`.

    selected_      indices into the K blocks, in the order they were added (Step 3 first).
    cond_          sigma_1 / sigma_n of the stacked selection with scaled columns (from its SVD).
    cond_unscaled_ the same for the unscaled columns.
    column_scale_  (n,) divisor of each column (RMS over all rows; ones if scale_columns=False).
    history_       structured array, one row per iteration: n_blocks, cond (sigma_1 / sigma_r over nonzero
                   singular values), sigma_max, sigma_min (smallest nonzero) of minA / sqrt(n_blocks), rank.
    stop_reason_   "converged" (cond < sn and singular values settled), "max_blocks" or "exhausted".
    seconds_       wall time of the call [s].
    """

    selected_: np.ndarray
    cond_: float
    cond_unscaled_: float
    column_scale_: np.ndarray
    history_: np.ndarray
    stop_reason_: str
    seconds_: float
    method_: str
    n_exact_evaluations_: int

    @property
    def n_blocks_(self) -> int:
        return len(self.selected_)

    def __repr__(self) -> str:
        return (
            f"ReductionResult(n_blocks={self.n_blocks_}, cond={self.cond_:.4g}, "
            f"cond_unscaled={self.cond_unscaled_:.4g}, stop_reason={self.stop_reason_!r}, "
            f"method={self.method_!r}, seconds={self.seconds_:.3g})"
        )


# ----------------------------------------------------------------------------------------------- validation

def check_blocks(blocks, column_names: Sequence[str] | None = None, name: str = "blocks") -> np.ndarray:
    """Return `blocks` as a float64 (K, p, n) array; raise ValueError naming what is wrong.

    Checks: 3-D, real numeric, finite, K*p >= n, no column identically zero, full column rank of the
    stacked (column-scaled) matrix. Offending columns are named by index and, if given, `column_names`.
    """
    arr = np.asarray(blocks)
    if arr.ndim != 3:
        raise UsageError(f"{name} must be a 3-D array (K samples, p joints, n unknowns), got shape {arr.shape}")
    if arr.dtype.kind not in "fiu":
        raise UsageError(f"{name} must hold real numbers, got dtype {arr.dtype}")
    arr = np.asarray(arr, dtype=np.float64)
    k, p, n = arr.shape
    if k == 0 or p == 0 or n == 0:
        raise UsageError(f"{name} must not be empty, got shape {arr.shape}")
    if column_names is not None and len(column_names) != n:
        raise UsageError(f"column_names must name the {n} columns of {name}, got {len(column_names)} names")
    if k * p < n:
        raise UsageError(f"{name} has K*p = {k}*{p} = {k * p} rows, fewer than its n = {n} columns")
    bad = ~np.isfinite(arr)
    if bad.any():
        l, i, j = (int(v) for v in np.argwhere(bad)[0])
        raise UsageError(f"{name} must be finite, found {arr[l, i, j]} at [{l}, {i}, {j}]")

    def label(cols):
        cols = [int(c) for c in cols]
        if column_names is None:
            return f"column(s) {cols}"
        return f"column(s) {cols} ({', '.join(repr(str(column_names[c])) for c in cols)})"

    scale = column_rms(arr)
    zero = np.flatnonzero(scale == 0.0)
    if zero.size:
        raise UsageError(f"{name}: {label(zero)} identically zero; the unknowns cannot be identified")
    flat = arr.reshape(k * p, n) / scale
    gram = flat.T @ flat
    lam, vec = np.linalg.eigh(gram)
    null = lam <= _LAM_RTOL * lam[-1]
    if null.any():
        weights = np.abs(vec[:, null]).max(axis=1)
        cols = np.flatnonzero(weights > 0.05)
        raise UsageError(
            f"{name}: the full regressor is rank deficient (rank {n - int(null.sum())} of {n}); "
            f"{label(cols)} are linearly dependent (collinear)"
        )
    return arr


def _check_settings(k, sn, tol, max_blocks, method, scale_columns):
    if not isinstance(scale_columns, (bool, np.bool_)):
        raise UsageError(f"scale_columns must be True or False, got {scale_columns!r}")
    if not (isinstance(sn, (int, float, np.integer, np.floating)) and np.isfinite(sn) and sn > 1):
        raise UsageError(f"sn must be a finite number > 1 (a condition number bound), got {sn!r}")
    if not (isinstance(tol, (int, float, np.integer, np.floating)) and not np.isnan(tol) and tol >= 0):
        raise UsageError(f"tol must be a number >= 0 (relative change of singular values), got {tol!r}")
    if method not in ("fast", "exact"):
        raise UsageError(f"method must be 'fast' or 'exact', got {method!r}")
    if max_blocks is None:
        return k
    if not isinstance(max_blocks, (int, np.integer)) or isinstance(max_blocks, bool) or not 1 <= max_blocks <= k:
        raise UsageError(f"max_blocks must be None or an integer in [1, K={k}], got {max_blocks!r}")
    return int(max_blocks)


def _check_reachable(blocks_s, sn, column_names):
    """Refuse, before the O(K^2) scan, a bound S_n that the whole record does not meet: a selection is no
    better conditioned than the record it comes from, so Step 4 would select every block."""
    flat = blocks_s.reshape(-1, blocks_s.shape[2])
    lam = np.linalg.eigvalsh(flat.T @ flat)
    cond = np.sqrt(lam[-1] / lam[0]) if lam[0] > _LAM_RTOL * lam[-1] else np.inf
    if cond >= sn:
        what = f"the {blocks_s.shape[2]} unknowns" if column_names is None else f"{len(column_names)} unknowns"
        raise UsageError(f"the whole record's condition number (scaled columns) is {cond:.4g} >= S_n = {sn:g} for "
                         f"{what}: no selection can reach S_n; use S_n above {cond:.3g}, a structure with fewer "
                         "unknowns, or more exciting data")


def _check_threads(n_threads):
    if n_threads is None:
        return max(1, min(2, os.cpu_count() or 1))
    if not isinstance(n_threads, (int, np.integer)) or isinstance(n_threads, bool) or n_threads < 1:
        raise UsageError(f"n_threads must be None or an integer >= 1, got {n_threads!r}")
    return int(n_threads)


# ----------------------------------------------------------------------------------------- small helpers

def block_conditions(blocks: np.ndarray):
    """Step 1: cond (eq. (8), nonzero singular values) and rank of every single block, shapes (K,)."""
    rank, kappa = rank_and_kappa(block_spectra(blocks))
    return np.sqrt(kappa), rank


def step2_order(cond: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Step 2: block indices sorted by rank descending, then cond ascending, then index."""
    return np.lexsort((np.arange(len(cond)), cond, -rank))


# ------------------------------------------------------------------------------------------ main entry

def reduce_training_set(
    blocks,
    sn: float = DEFAULT_SN,
    tol: float = DEFAULT_TOL,
    scale_columns: bool = True,
    max_blocks: int | None = None,
    method: str = "fast",
    column_names: Sequence[str] | None = None,
    n_threads: int | None = None,
) -> ReductionResult:
    """Select a small, well-conditioned set of regressor blocks (section 4 Steps 1-4, section 6).

    blocks        (K, p, n) regressor blocks A_l of eq. (6).
    sn            condition-number bound S_n (> 1); the paper uses 4.
    tol           bound on the relative change of sigma_max and sigma_min of minA / sqrt(n_blocks) in the
                  last iteration (section 6; the paper uses 0.0005). tol=inf gives the plain Step-4 rule.
    scale_columns divide every column by its RMS before selecting (recommended).
    max_blocks    hard limit on the number of selected blocks (default K; then an S_n that the whole record
                  does not meet is refused before the scan, which would select every block).
    method        "fast" (branch and bound) or "exact" (full scan); both select the same blocks.
    column_names  optional names of the n columns for error messages.
    n_threads     threads for the fast method (default: up to 2, the cores); the selection does not depend
                  on it.
    """
    t0 = time.perf_counter()
    blocks = check_blocks(blocks, column_names)
    k, p, n = blocks.shape
    unbounded = max_blocks is None
    max_blocks = _check_settings(k, sn, tol, max_blocks, method, scale_columns)
    n_threads = _check_threads(n_threads)
    scale = column_rms(blocks) if scale_columns else np.ones(n)

    with one_blas_thread(), ThreadPoolExecutor(n_threads) as executor:
        blocks_s = blocks / scale if scale_columns else blocks
        if unbounded:
            _check_reachable(blocks_s, sn, column_names)
        cond1, rank1 = block_conditions(blocks_s)                      # Step 1
        order = step2_order(cond1, rank1)                              # Step 2
        position = np.empty(k, np.int64)
        position[order] = np.arange(k)
        if method == "exact":
            scan = ExactScan(blocks_s, position)
        elif n_threads == 1 or k < _SPLIT_MIN:
            scan = Scan(blocks_s, position)
        else:
            scan = SplitScan(blocks_s, position, executor, n_threads)

        selected = [int(order[0])]                                     # Step 3
        available = np.ones(k, bool)
        available[order[0]] = False
        gram = add_grams(np.zeros((n, n)), blocks_s[order[:1]])[0]
        history = [_history_row(gram, 1)]
        stop_reason = "exhausted"
        while True:                                                    # Step 4
            if len(selected) >= max_blocks:
                stop_reason = "max_blocks" if len(selected) < k else "exhausted"
                break
            j = scan.choose(gram, available)
            selected.append(j)
            available[j] = False
            gram = add_grams(gram, blocks_s[j:j + 1])[0]
            history.append(_history_row(gram, len(selected)))
            if _converged(history[-2], history[-1], n, sn, tol):       # section 6 stopping rule
                stop_reason = "converged"
                break
        n_exact = scan.n_exact
        sel = np.array(selected, dtype=np.int64)
        cond_scaled = condition_number(singular_values(blocks_s[sel].reshape(-1, n)))
        cond_unscaled = condition_number(singular_values(blocks[sel].reshape(-1, n)))
    return ReductionResult(
        selected_=sel,
        cond_=cond_scaled,
        cond_unscaled_=cond_unscaled,
        column_scale_=scale,
        history_=np.array(history, dtype=HISTORY_DTYPE),
        stop_reason_=stop_reason,
        seconds_=time.perf_counter() - t0,
        method_=method,
        n_exact_evaluations_=int(n_exact),
    )


def warm_up() -> float:
    """Load (or, on the first run after an install, compile) the numba kernels; returns the seconds taken,
    which a timed call of `reduce_training_set` then no longer includes."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(0)
    reduce_training_set(rng.normal(size=(_SPLIT_MIN, 2, 6)), max_blocks=8)
    return time.perf_counter() - t0


def _history_row(gram, n_blocks):
    lam = np.linalg.eigvalsh(gram[None])
    rank, kappa = rank_and_kappa(lam)
    rank = int(rank[0])
    lam = lam[0]
    low = lam[lam.size - rank] if rank else 0.0
    return (n_blocks, float(np.sqrt(kappa[0])), float(np.sqrt(lam[-1] / n_blocks)),
            float(np.sqrt(max(low, 0.0) / n_blocks)), rank)


def _converged(prev, cur, n, sn, tol):
    _, _, smax0, smin0, rank0 = prev
    _, cond, smax, smin, rank = cur
    if rank < n or rank0 < n or not cond < sn:
        return False
    return abs(smax / smax0 - 1) <= tol and abs(smin / smin0 - 1) <= tol


