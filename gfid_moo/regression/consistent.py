"""Physically consistent least squares, regularised toward a prior (the URDF), with the strength chosen by
blocked cross-validation.

theta = [inertial parameters of every body (10 each) | other unknowns (armature, friction, offsets, FLS
consequents)]; the data enter through normal equations G = A'A / N, g = A'tau / N of the weighted
regressor. Minimised:

    1/2 theta' G theta - g' theta
      + gamma (sum_b d(J_b, J0_b) + 1/2 sum_k ((theta_k - prior_k) / scale_k)^2)
      + 1/2 ridge sum_{k: scale_k = inf} G_kk theta_k^2 - mu sum_{k positive} log theta_k,

d(J, J0) = -log det(J0^-1 J) + tr(J0^-1 J) - 4 the log-det (Bregman) divergence of the pseudo-inertia J
from the prior's (Lee, Wensing and Park 2020): convex, zero at the prior, infinite where J stops being
positive definite, so every iterate is a real body. The problem is convex; damped Newton steps that stay
inside the feasible set reach its minimum.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.linalg import eigh

from gfid_moo.data.joint_data import DataError
from gfid_moo.robots.inertia import N_INERTIAL, PSEUDO_BASIS, pseudo_inertia
from gfid_moo.errors import UsageError

GAMMAS = np.logspace(-8, 1, 19)  # the regularisation strengths cross-validation chooses from
BARRIER = 1e-9  # mu: keeps positive unknowns (armature, viscous and Coulomb friction) > 0
MAX_NEWTON_STEPS = 200


class ConsistencyError(DataError):
    """A prior that is not a real body, or a system that cannot be solved."""


@dataclass(frozen=True, eq=False)
class ConsistentPrior:
    """What the fit is regularised toward: n_bodies bodies' inertial parameters (n_bodies, 10), each a real
    body, and per other unknown its prior value, scale (inf: only the ridge) and whether it must stay > 0."""

    inertial: np.ndarray
    other: np.ndarray
    scale: np.ndarray
    positive: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self):
        m = len(self.other)
        if np.shape(self.inertial)[1:] != (N_INERTIAL,) or any(np.shape(a) != (m,) for a in (self.scale, self.positive)):
            raise UsageError("a prior needs inertial (n_bodies, 10) and other, scale, positive of one length")
        if len(self.names) != self.n:
            raise UsageError(f"a prior of {self.n} unknowns needs {self.n} names, got {len(self.names)}")
        eig = np.linalg.eigvalsh(pseudo_inertia(self.inertial))
        if (eig[:, 0] <= 0).any():
            bad = int(np.flatnonzero(eig[:, 0] <= 0)[0])
            raise ConsistencyError(f"the prior's body {bad} is not a real body (pseudo-inertia eigenvalue "
                                   f"{eig[bad, 0]:.3g}); project it first")
        if (self.positive & ~np.isfinite(self.scale)).any():
            raise ConsistencyError("an unknown that must stay > 0 needs a finite scale")

    @property
    def n_bodies(self) -> int:
        return len(self.inertial)

    @property
    def n(self) -> int:
        return N_INERTIAL * self.n_bodies + len(self.other)

    @property
    def theta(self) -> np.ndarray:
        return np.concatenate([self.inertial.reshape(-1), self.other])

    @property
    def start(self) -> np.ndarray:
        """The prior with every positive unknown at least 1e-3 of its scale: inside the feasible set."""
        other = np.where(self.positive, np.maximum(self.other, 1e-3 * np.where(self.positive, self.scale, 0.0)),
                         self.other)
        return np.concatenate([self.inertial.reshape(-1), other])

    def extended(self, names, positive=None) -> "ConsistentPrior":
        """This prior with more unknowns of prior 0 and no scale (FLS consequents: the ridge only)."""
        k = len(names)
        positive = np.zeros(k, bool) if positive is None else np.asarray(positive, bool)
        return ConsistentPrior(self.inertial, np.concatenate([self.other, np.zeros(k)]),
                               np.concatenate([self.scale, np.full(k, np.inf)]),
                               np.concatenate([self.positive, positive]), self.names + tuple(names))


@dataclass(frozen=True, eq=False)
class ConsistentSolution:
    theta: np.ndarray
    gamma: float
    objective: float
    newton_steps: int
    converged: bool


class _Objective:
    """Value, gradient and Hessian of the module's objective for fixed G, g, gamma."""

    def __init__(self, prior: ConsistentPrior, gram: np.ndarray, rhs: np.ndarray, gamma: float, ridge: float):
        self.prior, self.gram, self.rhs, self.gamma = prior, gram, rhs, gamma
        nb = prior.n_bodies
        self.n_inertial = N_INERTIAL * nb
        self.j0 = pseudo_inertia(prior.inertial)
        self.j0_inv = np.linalg.inv(self.j0)
        self.logdet0 = np.linalg.slogdet(self.j0)[1]
        self.trace0 = np.einsum("bij,kji->bk", self.j0_inv, PSEUDO_BASIS)  # tr(J0^-1 A_k)
        scale = prior.scale
        quadratic = np.where(np.isfinite(scale), 1.0 / np.where(np.isfinite(scale), scale, 1.0) ** 2, 0.0)
        diag = np.diag(gram)[self.n_inertial:]
        self.curvature = gamma * quadratic + np.where(np.isfinite(scale), 0.0, ridge * diag)
        self.curvature = np.where(self.curvature > 0, self.curvature, max(ridge, 1e-14) * max(diag.max(initial=0), 1e-300))
        self.positive = np.flatnonzero(prior.positive) + self.n_inertial
        self.floor = 1e-12 * prior.scale[prior.positive]  # a positive unknown below this counts as 0

    def regulariser_hessian(self, theta: np.ndarray) -> np.ndarray:
        """The Hessian of the prior's terms alone (no data term, no barrier): for the diagnostics."""
        nb, ni = self.prior.n_bodies, self.n_inertial
        hess = np.zeros((len(theta), len(theta)))
        j = np.einsum("bk,kij->bij", theta[:ni].reshape(nb, N_INERTIAL), PSEUDO_BASIS)
        j_inv_a = np.einsum("bij,kjl->bkil", np.linalg.inv(j), PSEUDO_BASIS)
        for b in range(nb):
            rows = slice(N_INERTIAL * b, N_INERTIAL * (b + 1))
            hess[rows, rows] = self.gamma * np.einsum("kij,lji->kl", j_inv_a[b], j_inv_a[b])
        other = np.arange(ni, len(theta))
        hess[other, other] = self.curvature
        return hess

    def __call__(self, theta: np.ndarray, derivatives: bool = True):
        nb, ni = self.prior.n_bodies, self.n_inertial
        if not np.isfinite(theta).all():
            return np.inf, None, None
        j = np.einsum("bk,kij->bij", theta[:ni].reshape(nb, N_INERTIAL), PSEUDO_BASIS)
        try:
            chol = np.linalg.cholesky(j)
        except np.linalg.LinAlgError:
            return np.inf, None, None
        x = theta[self.positive]
        if (x <= self.floor).any():
            return np.inf, None, None
        delta = theta[ni:] - self.prior.other
        logdet = 2.0 * np.log(np.diagonal(chol, axis1=1, axis2=2)).sum(axis=1)
        trace = np.einsum("bij,bji->b", self.j0_inv, j)
        value = (0.5 * theta @ self.gram @ theta - self.rhs @ theta
                 + self.gamma * np.sum(self.logdet0 - logdet + trace - 4.0)
                 + 0.5 * np.sum(self.curvature * delta**2) - BARRIER * np.sum(np.log(x)))
        if not derivatives:
            return value, None, None
        grad = self.gram @ theta - self.rhs
        hess = self.gram.copy()
        chol_inv = np.linalg.inv(chol)
        j_inv = np.swapaxes(chol_inv, 1, 2) @ chol_inv
        j_inv_a = np.einsum("bij,kjl->bkil", j_inv, PSEUDO_BASIS)  # J^-1 A_k
        for b in range(nb):
            rows = slice(N_INERTIAL * b, N_INERTIAL * (b + 1))
            grad[rows] += self.gamma * (self.trace0[b] - np.einsum("kii->k", j_inv_a[b]))
            hess[rows, rows] += self.gamma * np.einsum("kij,lji->kl", j_inv_a[b], j_inv_a[b])
        other = np.arange(ni, len(theta))
        grad[ni:] += self.curvature * delta
        hess[other, other] += self.curvature
        grad[self.positive] -= BARRIER / x
        hess[self.positive, self.positive] += BARRIER / x**2
        return value, grad, hess


def solve_consistent(prior: ConsistentPrior, gram: np.ndarray, rhs: np.ndarray, gamma: float,
                     ridge: float = 1e-6, start: np.ndarray | None = None) -> ConsistentSolution:
    """The minimum of the module's objective (damped Newton from `start`, default the prior)."""
    n = prior.n
    if gram.shape != (n, n) or rhs.shape != (n,):
        raise UsageError(f"normal equations of {n} unknowns need G ({n}, {n}) and g ({n},), "
                         f"got {gram.shape} and {rhs.shape}")
    if not gamma > 0:
        raise UsageError(f"the regularisation strength must be > 0, got {gamma}")
    objective = _Objective(prior, gram, rhs, gamma, ridge)
    theta = prior.start if start is None else np.array(start, dtype=float)
    value, grad, hess = objective(theta)
    if not np.isfinite(value):
        theta = prior.start
        value, grad, hess = objective(theta)
    converged, step_count = False, 0
    positive = objective.positive
    for step_count in range(1, MAX_NEWTON_STEPS + 1):
        d = 1.0 / np.sqrt(np.maximum(np.diag(hess), 1e-300))
        try:
            step = -d * np.linalg.solve(hess * np.outer(d, d), grad * d)
        except np.linalg.LinAlgError:
            step = -d * np.linalg.lstsq(hess * np.outer(d, d), grad * d, rcond=None)[0]
        decrement = -grad @ step
        if not decrement > 1e-12 * max(1.0, abs(value)):
            converged = True
            break
        shrinking = step[positive] < 0
        t = 1.0
        if shrinking.any():  # stay inside x > 0 (fraction to the boundary)
            t = min(1.0, 0.99 * float(np.min(-theta[positive][shrinking] / step[positive][shrinking])))
        while True:
            trial = objective(theta + t * step)
            if trial[0] <= value - 0.25 * t * decrement:
                break
            t *= 0.5
            if t < 1e-14:
                break
        if t < 1e-14:
            converged = True  # no descent left to the machine's precision
            break
        theta = theta + t * step
        value, grad, hess = trial
    return ConsistentSolution(theta, float(gamma), float(value), step_count, converged)


class NormalSystem(NamedTuple):
    """G = A'A / N, g = A'tau / N, tau'tau / N of N weighted equations."""

    gram: np.ndarray
    rhs: np.ndarray
    tau2: float
    rows: float


@dataclass(frozen=True, eq=False)
class FoldGrams:
    """Normal equations of a regressor per fold and joint: G (F, p, n, n), g (F, p, n), c = tau_j' tau_j (F, p),
    with each equation's weight (JointData.weight) where given, and the weights' sums (F, p) (the sample counts
    when unweighted); any joint weighting is then a sum."""

    gram: np.ndarray
    rhs: np.ndarray
    tau2: np.ndarray
    counts: np.ndarray  # (F, p) sum of the equations' weights

    @classmethod
    def accumulate(cls, chunks, n_folds: int) -> "FoldGrams":
        """From (design (k, p, n), tau (k, p), fold (k,) ints in [0, n_folds), weight (k, p) or None) chunks."""
        gram = rhs = tau2 = counts = None
        for design, tau, fold, weight in chunks:
            k, p, n = design.shape
            if gram is None:
                gram, rhs = np.zeros((n_folds, p, n, n)), np.zeros((n_folds, p, n))
                tau2, counts = np.zeros((n_folds, p)), np.zeros((n_folds, p))
            for f in np.unique(fold):
                rows = fold == f
                w = np.ones((int(rows.sum()), p)) if weight is None else weight[rows]
                for j in range(p):
                    a = np.ascontiguousarray(design[rows, j, :])
                    wa = a if weight is None else a * w[:, j, None]
                    gram[f, j] += wa.T @ a
                    rhs[f, j] += wa.T @ tau[rows, j]
                tau2[f] += np.sum(w * tau[rows] ** 2, axis=0)
                counts[f] += w.sum(axis=0)
        if gram is None:
            raise DataError("no samples to fit")
        return cls(gram, rhs, tau2, counts)

    @property
    def n_folds(self) -> int:
        return len(self.counts)

    def system(self, weights: np.ndarray, folds=None) -> "NormalSystem":
        """The folds' (default all) normal equations per equation, each joint's equations times weights (p,)."""
        folds = np.arange(self.n_folds) if folds is None else np.asarray(folds)
        w2 = np.asarray(weights, dtype=float) ** 2
        rows = max(float(np.sum(self.counts[folds][:, w2 > 0])), 1.0)
        return NormalSystem(np.einsum("fpij,p->ij", self.gram[folds], w2) / rows,
                            np.einsum("fpi,p->i", self.rhs[folds], w2) / rows,
                            float(np.einsum("fp,p->", self.tau2[folds], w2) / rows), rows)

    def sse(self, theta: np.ndarray, folds=None) -> np.ndarray:
        """(p,) weighted sum of squared torque errors of theta on the folds (default all)."""
        folds = np.arange(self.n_folds) if folds is None else np.asarray(folds)
        sse = (np.einsum("i,fpij,j->p", theta, self.gram[folds], theta) - 2 * np.einsum("fpi,i->p", self.rhs[folds], theta)
               + self.tau2[folds].sum(axis=0))
        return np.maximum(sse, 0.0)

    def rms_error(self, theta: np.ndarray, folds=None) -> np.ndarray:
        """(p,) (weighted) RMS torque error of theta on the folds (default all)."""
        folds = np.arange(self.n_folds) if folds is None else np.asarray(folds)
        return np.sqrt(self.sse(theta, folds) / np.maximum(self.counts[folds].sum(axis=0), 1e-300))

    def rms_torque(self) -> np.ndarray:
        return np.sqrt(self.tau2.sum(axis=0) / np.maximum(self.counts.sum(axis=0), 1e-300))


@dataclass(frozen=True, eq=False)
class CrossValidation:
    """Held-out errors of a fit per fold: the error of each fold is its RMS error per measured joint relative
    to the joint's RMS torque over all folds, averaged over those joints."""

    gamma: float
    fold_errors: np.ndarray  # (F,) of the chosen gamma
    curve: np.ndarray  # (len(gammas),) mean over folds per gamma
    gammas: np.ndarray

    @property
    def mean(self) -> float:
        return float(np.mean(self.fold_errors))

    @property
    def spread(self) -> float:
        return float(np.std(self.fold_errors))


def held_out_errors(grams: FoldGrams, fit, measured: np.ndarray, held=None, per_joint: bool = False):
    """(F,) relative held-out error of fit(training folds) -> theta on each fold of `held` (default all;
    the folds not in `held` are never held out, always fitted on; see CrossValidation); with per_joint also
    (p,) every joint's RMS error over all held-out samples relative to its RMS torque."""
    held = np.arange(grams.n_folds) if held is None else np.asarray(held)
    scale = np.where(grams.rms_torque() > 0, grams.rms_torque(), 1.0)
    errors = np.empty(len(held))
    sse = np.zeros(len(scale))
    for i, f in enumerate(held):
        theta = fit(np.delete(held, i))
        errors[i] = np.mean((grams.rms_error(theta, [f]) / scale)[measured])
        sse += grams.sse(theta, [f])
    if not per_joint:
        return errors
    pooled = np.sqrt(sse / np.maximum(grams.counts[held].sum(axis=0), 1e-300)) / scale
    return errors, np.where(measured, pooled, np.nan)


def choose_gamma(prior: ConsistentPrior, grams: FoldGrams, weights: np.ndarray, measured: np.ndarray,
                 gammas=GAMMAS, ridge: float = 1e-6, held=None) -> CrossValidation:
    """The gamma of `gammas` with the lowest mean held-out error (leave one fold of `held` out, default all),
    from the largest down, each fit warm-started at the previous one's solution."""
    held = np.arange(grams.n_folds) if held is None else np.asarray(held)
    if len(held) < 2:
        raise DataError("choosing the regularisation needs at least 2 folds")
    gammas = np.sort(np.asarray(gammas, dtype=float))[::-1]
    starts = {}
    all_errors = []
    for gamma in gammas:
        def fit(folds, gamma=gamma):
            key = tuple(folds)
            system = grams.system(weights, folds)
            solution = solve_consistent(prior, system.gram, system.rhs, gamma, ridge, starts.get(key))
            starts[key] = solution.theta
            return solution.theta

        all_errors.append(held_out_errors(grams, fit, measured, held))
    all_errors = np.array(all_errors)
    curve = all_errors.mean(axis=1)
    best = int(np.argmin(curve))
    order = np.argsort(gammas)
    return CrossValidation(float(gammas[best]), all_errors[best], curve[order], gammas[order])


@dataclass(frozen=True, eq=False)
class Determination:
    """What the data determine of combinations beta = M theta (M: e.g. the base parameters of the physical
    ones): the directions where the prior outweighs the data (data curvature below the prior's), each named
    by its largest components, and the covariance of beta under the residual's noise."""

    undetermined: list  # [{"ratio": data / prior curvature, "combination": {name: weight}}]
    covariance: np.ndarray  # (len(beta), len(beta))
    noise_rms: float

    @property
    def std(self) -> np.ndarray:
        return np.sqrt(np.maximum(np.diag(self.covariance), 0.0))


def determination(prior: ConsistentPrior, system: NormalSystem, solution: ConsistentSolution, mapping=None,
                  names=None, ridge: float = 1e-6, n_names: int = 3) -> Determination:
    """Determination of beta = mapping theta (default theta itself, names the prior's); the data term must
    depend on theta through beta only (mapping of full row rank)."""
    gram, rhs, tau2, rows = system
    theta = solution.theta
    mapping = np.eye(prior.n) if mapping is None else np.asarray(mapping, dtype=float)
    names = prior.names if names is None else tuple(names)
    regulariser = _Objective(prior, gram, rhs, solution.gamma, ridge).regulariser_hessian(theta)
    regulariser = 0.5 * (regulariser + regulariser.T)
    left = np.linalg.pinv(mapping.T)  # (M M')^-1 M: a left inverse of M'
    data_beta = left @ gram @ left.T
    prior_beta = np.linalg.inv(mapping @ np.linalg.solve(regulariser, mapping.T))
    ratios, vectors = _generalised_eigh(0.5 * (data_beta + data_beta.T), 0.5 * (prior_beta + prior_beta.T))
    sse = max(float(theta @ gram @ theta - 2 * rhs @ theta) + tau2, 0.0)
    noise2 = sse * rows / max(rows - len(names), 1.0)  # per weighted equation
    covariance = noise2 / rows * mapping @ np.linalg.solve(gram + regulariser, mapping.T)
    undetermined = []
    for i in np.flatnonzero(ratios < 1.0):
        v = vectors[:, i] * np.sqrt(np.maximum(np.diag(prior_beta), 0.0))
        v = v / np.max(np.abs(v))
        top = np.argsort(-np.abs(v))[:n_names]
        undetermined.append({"ratio": float(ratios[i]),
                             "combination": {names[k]: round(float(v[k]), 3) for k in top}})
    return Determination(undetermined, covariance, float(np.sqrt(noise2)))


def _generalised_eigh(a: np.ndarray, b: np.ndarray, rcond: float = 1e-12):
    """eigh(a, b); where rounding leaves b slightly indefinite, its eigenvalues below rcond times its largest
    raised to that floor."""
    try:
        return eigh(a, b)
    except np.linalg.LinAlgError:
        pass
    floor_values, floor_vectors = np.linalg.eigh(b)
    floor_values = np.maximum(floor_values, rcond * max(floor_values.max(), 1e-300))
    whiten = floor_vectors / np.sqrt(floor_values)
    ratios, rotated = np.linalg.eigh(whiten.T @ a @ whiten)
    return ratios, whiten @ rotated

