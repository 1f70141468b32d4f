"""Step 4 of the section-4 reduction: the scan of the candidate blocks for the one whose addition gives minA
the smallest kappa = lambda_max / lambda_r of G + A_j^T A_j. `ExactScan` evaluates every candidate; `Scan`
only those that rigorous lower bounds on kappa cannot exclude (branch and bound, with the same code and so to
the same bits); `SplitScan` runs `Scan` on parts of the candidates in threads."""
from __future__ import annotations

import numpy as np

from gfid_moo.regression.reduction_kernels import corrected_bounds, refine, stage1_bounds

RANK_RTOL = 1e-6
"""A singular value below RANK_RTOL * sigma_1 counts as zero (Gram eigenvalue below RANK_RTOL**2 * lambda_1)."""
TIE_RTOL = 1e-12
"""Criterion values within this relative distance are ties, resolved by the Step-2 order."""

_LAM_RTOL = RANK_RTOL**2
_EPS = np.finfo(float).eps
_EXACT_CHUNK = 2048
_DAVIDSON_ITERATIONS = 3
_SOURCE_BATCH = (256, 4096)         # first and largest batch taken from the stage-1 order
_LEVEL_BATCH = (32, 1024)           # ... from the pool of a refinement level
_EXACT_BATCH = (16, 64)             # ... evaluated exactly


def rank_and_kappa(lam: np.ndarray):
    """Eigenvalues (m, n) ascending of Gram matrices -> numerical rank and lambda_max / lambda_r."""
    top = lam[:, -1]
    rank = np.count_nonzero(lam > _LAM_RTOL * top[:, None], axis=1)
    low = np.take_along_axis(lam, np.minimum(lam.shape[1] - rank, lam.shape[1] - 1)[:, None], axis=1)[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        kappa = np.where(rank > 0, top / low, np.inf)
    return rank, kappa


def block_spectra(blocks: np.ndarray) -> np.ndarray:
    """Eigenvalues (K, min(p, n)) of A_l A_l^T (or A_l^T A_l), i.e. squared singular values of each block."""
    k, p, n = blocks.shape
    small = blocks @ blocks.transpose(0, 2, 1) if p <= n else blocks.transpose(0, 2, 1) @ blocks
    return np.linalg.eigvalsh(small)


def add_grams(gram: np.ndarray, blocks: np.ndarray) -> np.ndarray:
    """gram + A^T A for every block A in `blocks` (m, p, n) -> (m, n, n).

    Elementwise, row by row, so a candidate's matrix is bit for bit the same whatever batch it is in:
    the exact and the fast method see identical numbers.
    """
    out = np.repeat(gram[None], blocks.shape[0], axis=0)
    for i in range(blocks.shape[1]):
        row = blocks[:, i, :]
        out += row[:, :, None] * row[:, None, :]
    return out


def _evaluate(gram, blocks_s, idx):
    """Step 4 criterion of the candidates `idx`: rank and kappa of gram + A_j^T A_j (eigvalsh)."""
    ranks, kappas = [], []
    for start in range(0, len(idx), _EXACT_CHUNK):
        part = idx[start:start + _EXACT_CHUNK]
        r, c = rank_and_kappa(np.linalg.eigvalsh(add_grams(gram, blocks_s[part])))
        ranks.append(r)
        kappas.append(c)
    if not ranks:
        return np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(ranks), np.concatenate(kappas)


def _pick(idx, rank, kappa, position):
    """Best candidate: highest rank, then lowest kappa (ties within TIE_RTOL), then earliest in Step 2."""
    top = rank.max()
    ok = rank == top
    kmin = kappa[ok].min()
    tied = ok & (kappa <= kmin * (1 + TIE_RTOL))
    cands = idx[tied]
    return int(cands[np.argmin(position[cands])])


def _ratio(lb, ub):
    """Lower bound lb / ub on kappa; 0 (excludes nothing) where rounding left ub <= 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(ub > 0, lb / np.where(ub > 0, ub, 1.0), 0.0)


def _ascending(bound, idx, prefix=2048):
    """The `prefix` entries of idx with the smallest bound, sorted by it (all of idx if fewer)."""
    if idx.size > prefix:
        idx = idx[np.argpartition(bound[idx], prefix - 1)[:prefix]]
    return idx[np.argsort(bound[idx])]


def _margin(kappa_best: float, n: int) -> float:
    """Relative slack covering rounding in bounds and exact values (errors grow like n eps kappa)."""
    return 1e-9 + 1e3 * n * _EPS * kappa_best


# ------------------------------------------------------------------ Step 4, branch and bound (fast)

def _pair_root(a, b, c):
    h = a - c
    h *= 0.5
    h *= h
    h += b * b
    return np.sqrt(h, out=h)


def _pair_min(a, b, c):
    """Smaller eigenvalue of [[a, b], [b, c]]."""
    s = a + c
    s *= 0.5
    s -= _pair_root(a, b, c)
    return s


def _pair_max(a, b, c):
    s = a + c
    s *= 0.5
    s += _pair_root(a, b, c)
    return s


def _pair_vector(a, b, c, ev):
    """Unit eigenvector (y1, y2) of [[a, b], [b, c]] for its eigenvalue `ev` (any unit vector if degenerate)."""
    u1, u2 = b, ev - a
    w1, w2 = ev - c, b
    use_u = u1 * u1 + u2 * u2 >= w1 * w1 + w2 * w2
    y1 = np.where(use_u, u1, w1)
    y2 = np.where(use_u, u2, w2)
    norm = np.sqrt(y1 * y1 + y2 * y2)
    ok = norm > 0
    safe = np.where(ok, norm, 1.0)
    return np.where(ok, y1 / safe, 1.0), np.where(ok, y2 / safe, 0.0)


def _davidson_step(lam, w, x, bx, theta, low, fixed):
    """One Davidson step for diag(lam) + B^T B (w = B^T, (n, p, m)): Ritz pair on span{x, t}, with
    t = (theta - lam)^-1 (residual) orthogonalised to x; coordinates in `fixed` are left out of t.
    x has unit columns, bx = B x and theta = R(x); returns the new (theta, x, bx) with theta no worse."""
    g = np.einsum("kpm,pm->km", w, bx)                     # B^T B x
    gx = lam[:, None] * x + g                              # G' x
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (gx - theta * x) / (theta - lam[:, None])
    for s in fixed:
        t[s] = 0.0
    t[~np.isfinite(t)] = 0.0
    t -= np.einsum("km,km->m", x, t) * x
    norm = np.sqrt(np.einsum("km,km->m", t, t))
    ok = norm > 1e-12
    t *= np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)
    bt = np.einsum("kpm,km->pm", w, t)
    h12 = np.einsum("km,km->m", gx, t)
    h22 = np.einsum("k,km,km->m", lam, t, t) + np.einsum("pm,pm->m", bt, bt)
    mu = (_pair_min if low else _pair_max)(theta, h12, h22)
    better = (mu < theta) if low else (mu > theta)
    better &= ok
    c1, c2 = _pair_vector(theta, h12, h22, mu)
    x = np.where(better, c1 * x + c2 * t, x)
    bx = np.where(better, c1 * bx + c2 * bt, bx)
    return np.where(better, mu, theta), x, bx


class Scan:
    """Step 4 by branch and bound; selects exactly what `_ExactScan` selects.

    In the eigenbasis of G = V diag(lam) V^T a candidate's Gram matrix is diag(lam) + B^T B, B = A_j V. For
    any trial vector x the Rayleigh quotient R(x) lies in [lambda'_min, lambda'_max], so
    kappa' >= R(x_top) / R(x_low): a lower bound whatever x is, tight when x is close to an extreme
    eigenvector. Levels, each on fewer candidates: 1 (all): the Ritz value on the 2 lowest eigenvectors,
    the Rayleigh quotients of the 3 highest and sigma_max(A_j)^2; 2: Ritz values on span{x, A_j^T A_j x}
    from the level-1 vectors (`reduction_kernels.corrected_bounds`); 3: Davidson steps from pairs of low /
    high eigenvectors (`reduction_kernels.refine`); 4: the exact kappa. The search is best first: it always
    works on the lowest bound of any level, and ends when every bound exceeds the best exact value times
    (1 + TIE_RTOL) plus a rounding margin. While G is rank deficient, level 1 uses Cauchy interlacing on the
    null space of G and level 2 a trial vector orthogonal to the null space of G + A_j^T A_j.
    """

    def __init__(self, blocks_s, position, block_top=None):
        self.blocks_s = blocks_s                                     # (K, p, n)
        k, p, n = blocks_s.shape
        self.flat = blocks_s.reshape(k * p, n)
        self.position = position
        # lambda'_max >= sigma_max(A_j)^2 since G is positive semidefinite
        self.block_top = block_spectra(blocks_s)[:, -1] if block_top is None else block_top
        self.aat = np.einsum("jpn,jqn->jpq", blocks_s, blocks_s)                      # A_j A_j^T, (K, p, p)
        self.n_exact = 0
        lo = [c for c in ((0, 1), (1, 2), (0, 2)) if max(c) < n] or [(0,)]
        self.starts = [s for c in lo for s in ((c, True), (tuple(n - 1 - i for i in c), False))]

    def _stage1(self, lam, vec):
        """Bounds for all candidates (`stage1_bounds`); the projections w_a = A_j v_a (a in self.known: 0, 1,
        n-3, n-2, n-1) and d_a = R(v_a) are kept for the next level, shapes (K, p, 5) and (K, 5)."""
        n = lam.size
        k, p = self.blocks_s.shape[:2]
        self.known = [0, 1, n - 3, n - 2, n - 1] if n >= 5 else list(range(n))
        self.w = (self.flat @ vec[:, self.known]).reshape(k, p, len(self.known))
        self.d = np.empty((k, len(self.known)))
        lb, ub = np.empty(k), np.empty(k)
        stage1_bounds(self.w, lam[self.known], self.block_top, min(3, n), self.d, lb, ub)
        return lb, ub

    # -- bounds while G is rank deficient (rank r < n)
    def _rank_deficient_bounds(self, lam, vec, r, r_max):
        """Lower bounds on kappa' of every candidate, valid for a candidate that reaches rank r_max.

        With S = the d0 = n - r null eigenvectors of G and W = A_j V_S, Cauchy interlacing on S and Weyl give
        lambda'_k <= max(lam_S) + mu_k(W^T W), k = n - r_max + 1 the index of the smallest nonzero eigenvalue
        at rank r_max; mu_k (the smallest eigenvalue of W W^T or W^T W, or 0) is bounded here by 2 x 2
        principal submatrices.
        """
        n = lam.size
        k, p = self.blocks_s.shape[:2]
        d0 = n - r
        cols = list(range(d0)) + ([n - 2, n - 1] if n - 2 >= d0 else [n - 1])
        w = (self.flat @ vec[:, cols]).reshape(k, p, len(cols)).transpose(2, 1, 0)
        w0 = w[:d0]
        c = np.einsum("iaj,ibj->abj", w0, w0) if p <= d0 else np.einsum("apj,bpj->abj", w0, w0)
        kth = n - r_max + 1
        if kth > d0 - c.shape[0]:
            mu = c[np.arange(c.shape[0]), np.arange(c.shape[0])].min(axis=0)
            for a in range(c.shape[0]):
                for b in range(a + 1, c.shape[0]):
                    np.minimum(mu, _pair_min(c[a, a], c[a, b], c[b, b]), out=mu)
        else:
            mu = np.zeros(k)
        top = w[d0:]
        dt = np.einsum("apj,apj->aj", top, top) + lam[cols[d0:], None]
        lb = np.maximum(dt.max(axis=0), self.block_top)
        if len(top) == 2:
            np.maximum(lb, _pair_max(dt[0], np.einsum("pj,pj->j", top[0], top[1]), dt[1]), out=lb)
        ub = lam[:d0].max() + mu
        with np.errstate(divide="ignore", invalid="ignore"):
            return lb, np.where(ub > 0, lb / ub, np.inf)

    def _rank_deficient_stage2(self, lam, vec, idx, lb, r, lim):
        """Sharper bounds for the candidates idx (kept if <= lim). At rank r + p the null space of G' is
        N' = null(G) & null(A_j), and lambda'_k = min R(x) over x orthogonal to N'. Trial x: the Ritz vector of
        W^T W in the row space of W (orthogonal to N') and a Davidson step into range(G). lambda'_max: the
        stage-2 starts on the top eigenvectors."""
        n = lam.size
        p = self.blocks_s.shape[1]
        m = len(idx)
        d0 = n - r
        sub = self.blocks_s[idx].reshape(m * p, n)
        w = np.ascontiguousarray((vec.T @ sub.T).reshape(n, m, p).transpose(0, 2, 1))   # (n, p, m) = B^T
        ws = w[:d0]
        if p <= d0:                                    # smallest nonzero eigenvector of W^T W: W^T v
            _, evec = np.linalg.eigh(np.einsum("ipm,iqm->mpq", ws, ws))
            z = np.einsum("ipm,mp->im", ws, evec[:, :, 0])
        else:
            _, evec = np.linalg.eigh(np.einsum("ipm,jpm->mij", ws, ws))
            z = evec[:, :, 0].T
        x = np.zeros((n, m))
        x[:d0] = z / np.maximum(np.sqrt(np.einsum("im,im->m", z, z)), np.finfo(float).tiny)
        bx = np.einsum("kpm,km->pm", w, x)
        theta = np.einsum("k,km,km->m", lam, x, x) + np.einsum("pm,pm->m", bx, bx)
        ub, _, _ = _davidson_step(lam, w, x, bx, theta, True, range(d0))
        lb = lb.copy()
        for support, low in self.starts:
            if low or min(support) < d0:
                continue
            x = np.zeros((n, m))
            if len(support) == 1:
                x[support[0]] = 1.0
                theta = lam[support[0]] + np.einsum("pm,pm->m", w[support[0]], w[support[0]])
                bx = w[support[0]]
            else:
                a, b = support
                da = lam[a] + np.einsum("pm,pm->m", w[a], w[a])
                db = lam[b] + np.einsum("pm,pm->m", w[b], w[b])
                off = np.einsum("pm,pm->m", w[a], w[b])
                theta = _pair_max(da, off, db)
                x[a], x[b] = _pair_vector(da, off, db, theta)
                bx = x[a] * w[a] + x[b] * w[b]
            theta, _, _ = _davidson_step(lam, w, x, bx, theta, False, support)
            np.maximum(lb, theta, out=lb)
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(ub > 0, lb / np.where(ub > 0, ub, 1.0), np.inf)
        bound[np.isnan(bound)] = 0.0                   # no bound (e.g. 0/0 on degenerate columns): keep it
        ok = bound <= lim
        return idx[ok], bound[ok]

    def evaluated(self, gram, available):
        """(idx, rank, kappa) of the candidates evaluated exactly: all within the tie band of the best."""
        if not available.any():
            return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
        n = gram.shape[0]
        lam, vec = np.linalg.eigh(gram)
        r = int(np.count_nonzero(lam > _LAM_RTOL * lam[-1]))
        # rank of any candidate <= rank(G) + p; counting G's eigenvalues with a looser threshold keeps this
        # bound safe when one of them lies near the rank threshold
        r_max = min(n, int(np.count_nonzero(lam > 1e-2 * _LAM_RTOL * lam[-1])) + self.blocks_s.shape[1])
        if r == n:
            lb1, ub1 = self._stage1(lam, vec)
            bound = _ratio(lb1, ub1)

            middle = lam[2:n - 3] if n > 5 else np.zeros(1)           # eigenvalues outside self.known

            def corrected(take, lim):
                lb, ub, keep = np.empty(take.size), np.empty(take.size), np.empty(take.size, bool)
                corrected_bounds(self.w, self.d, self.aat, lam[self.known], middle.max(), middle.min(), take,
                                 lb1[take], ub1[take], lim, lb, ub, keep)
                take = take[keep]
                lb1[take], ub1[take] = lb[keep], ub[keep]
                return take, _ratio(lb[keep], ub[keep])

            vec_c = np.ascontiguousarray(vec)

            def davidson(take, lim):
                lb, ub, keep = np.empty(take.size), np.empty(take.size), np.empty(take.size, bool)
                refine(self.blocks_s, vec_c, lam, take, lb1[take], ub1[take], lim, _DAVIDSON_ITERATIONS, lb, ub, keep)
                return take[keep], _ratio(lb[keep], ub[keep])

            levels = [corrected, davidson] if n >= 5 else [davidson]
        else:
            lb1, bound = self._rank_deficient_bounds(lam, vec, r, r_max)

            def rank_deficient(take, lim):
                return self._rank_deficient_stage2(lam, vec, take, lb1[take], r, lim)

            # the stage-2 argument needs N' = null(G) & null(A_j), i.e. rank r + p or n
            levels = [rank_deficient] if r_max == r + self.blocks_s.shape[1] or r_max == n else []

        found = {"idx": [], "rank": [], "kappa": [], "best": np.inf, "rank_best": -1}

        def evaluate(idx, lim=None):
            if idx.size == 0:
                return idx, None
            rk, kp = _evaluate(gram, self.blocks_s, idx)
            self.n_exact += len(idx)
            found["idx"].append(idx)
            found["rank"].append(rk)
            found["kappa"].append(kp)
            top = rk.max()
            if top > found["rank_best"]:
                found["rank_best"], found["best"] = top, kp[rk == top].min()
            elif top == found["rank_best"]:
                found["best"] = min(found["best"], kp[rk == top].min())
            return idx, None

        def limit():
            # a candidate whose bound exceeds this cannot reach kappa <= best (1 + TIE_RTOL); no pruning
            # when rounding could be of the order of kappa itself (kappa near 1 / (n eps))
            margin = _margin(found["best"], n)
            if found["rank_best"] < r_max or margin >= 0.5:
                return np.inf
            return found["best"] * (1 + TIE_RTOL) / (1 - margin)

        # best first over the levels: always process the candidates with the lowest bound at any level (the
        # deepest level on ties), so nothing whose bound exceeds the best value is refined or evaluated,
        # except for the batching
        steps = levels + [evaluate]
        sizes = [_SOURCE_BATCH] + [_LEVEL_BATCH] * (len(levels) - 1) + [_EXACT_BATCH]
        batches = [first for first, _ in sizes]                       # each doubles when used, up to its cap
        pools = [None] + [(np.zeros(0, np.int64), np.zeros(0)) for _ in levels]   # pools[s] waits for steps[s]
        cand = np.flatnonzero(available)
        order = _ascending(bound, cand)
        ptr = 0
        while True:
            lim = limit()
            if ptr >= len(order) and ptr < len(cand):       # past the sorted prefix: sort the rest
                cand = cand[bound[cand] <= lim]
                seen = np.zeros(bound.size, bool)
                seen[order[:ptr]] = True
                order = np.concatenate([order[:ptr], _ascending(bound, cand[~seen[cand]])])
            heads = [bound[order[ptr]] if ptr < len(order) else np.inf]
            heads += [pool[1].min() if pool[1].size else np.inf for pool in pools[1:]]
            h = min(heads)
            if h > lim or h == np.inf:
                break
            level = max(i for i, v in enumerate(heads) if v == h)
            if level == 0:
                take = order[ptr:ptr + batches[0]]
                take = take[bound[take] <= lim]
                ptr = ptr + batches[0] if len(take) == batches[0] else len(order)
            else:
                idx, b = pools[level]
                pick = np.argpartition(b, batches[level] - 1)[:batches[level]] if b.size > batches[level] \
                    else np.arange(b.size)
                pick = pick[b[pick] <= lim]
                left = np.ones(b.size, bool)
                left[pick] = False
                pools[level] = (idx[left], b[left])
                take = idx[pick]
            batches[level] = min(2 * batches[level], sizes[level][1])
            kept, b = steps[level](take, lim)
            if b is not None and kept.size:
                pools[level + 1] = (np.concatenate([pools[level + 1][0], kept]),
                                    np.concatenate([pools[level + 1][1], b]))

        if limit() == np.inf:
            # nothing can be pruned yet (no candidate of the top rank r_max, e.g. a 0/1 velocity column leaves
            # every candidate rank-deficient): the candidates whose bound is inf are evaluated too, as the full
            # scan evaluates every candidate
            done = np.zeros(available.size, bool)
            for idx in found["idx"]:
                done[idx] = True
            evaluate(np.flatnonzero(available & ~done))
        return tuple(np.concatenate(found[key]) for key in ("idx", "rank", "kappa"))

    def choose(self, gram, available):
        """Index of the block minimising (rank desc, kappa asc) of gram + A_j^T A_j, as the full scan would."""
        return _pick(*self.evaluated(gram, available), self.position)


class SplitScan:
    """`_Scan` on contiguous parts of the candidates, run in threads; the pick over the union of what the
    parts evaluated is the full scan's: each part evaluates every candidate of its own within the tie band
    of its own best, which is no better than the overall best."""

    def __init__(self, blocks_s, position, executor, n_parts):
        self.bounds = np.linspace(0, len(blocks_s), n_parts + 1).astype(int)
        self.parts = [Scan(blocks_s[a:b], position[a:b]) for a, b in zip(self.bounds[:-1], self.bounds[1:])]
        self.position = position
        self.executor = executor

    @property
    def n_exact(self):
        return sum(part.n_exact for part in self.parts)

    def choose(self, gram, available):
        jobs = [self.executor.submit(part.evaluated, gram, available[a:b])
                for part, a, b in zip(self.parts, self.bounds[:-1], self.bounds[1:])]
        found = [job.result() for job in jobs]
        idx = np.concatenate([f[0] + a for f, a in zip(found, self.bounds[:-1])])
        return _pick(idx, np.concatenate([f[1] for f in found]), np.concatenate([f[2] for f in found]),
                     self.position)


class ExactScan:
    """The plain Step 4: every remaining block is evaluated at every step."""

    def __init__(self, blocks_s, position):
        self.blocks_s = blocks_s
        self.position = position
        self.n_exact = 0

    def choose(self, gram, available):
        idx = np.flatnonzero(available)
        rank, kappa = _evaluate(gram, self.blocks_s, idx)
        self.n_exact += len(idx)
        return _pick(idx, rank, kappa, self.position)
