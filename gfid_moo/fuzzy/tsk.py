"""Vectorised first-order TSK evaluation over a population and samples, with analytic d/dx (section 3).

f(x) = sum_l omega_l w_l(x) y_l(x) / sum_l omega_l w_l(x), w_l = prod_i mu_{l(i)}(x_i),
mu(x) = exp(-(x - c)^2 / sigma^2), y_l = c_l0 + sum_j c_lj x_j. The rule weight omega_l scales
numerator and denominator alike. Strengths are computed in log space (max-shift over active
rules), so far from all centres they still sum to 1 instead of giving 0/0.
Shapes: N individuals, K samples, n inputs, M rules.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .population import TSKPopulation


class Strengths(NamedTuple):
    wbar: np.ndarray  # (N, K, M)
    dwbar_dx: np.ndarray | None  # (N, K, M, n)


class TSKOutput(NamedTuple):
    f: np.ndarray  # (N, K)
    df_dx: np.ndarray | None  # (N, K, n)
    is_constant: np.ndarray  # (N,)


class ConsequentBasis(NamedTuple):
    phi: np.ndarray  # (N, K, M (n + 1))
    dphi_dx: np.ndarray | None  # (N, K, M (n + 1), n)


def _check(pop, x) -> np.ndarray:
    if not isinstance(pop, TSKPopulation):
        raise TypeError(f"pop must be a TSKPopulation, got {type(pop).__name__}")
    a = np.asarray(x, dtype=float)
    n = pop.layout.n_inputs
    if a.ndim != 2 or a.shape[1] != n:
        raise ValueError(f"x must have shape (K, {n}) (samples by inputs), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise ValueError("x must be finite (no NaN or inf)")
    return a


def _strengths(pop: TSKPopulation, x: np.ndarray, gradient: bool) -> Strengths:
    lay = pop.layout
    rel = pop.input_relevant[:, None, :, None]  # (N, 1, n, 1)
    dist = x[None, :, :, None] - pop.centres[:, None]  # (N, K, n, kmax)
    inv_s2 = 1.0 / pop.spreads[:, None] ** 2
    log_mu = np.where(rel, -dist * dist * inv_s2, 0.0)  # irrelevant inputs leave the premise
    grid = lay.rule_grid
    log_w = np.zeros(log_mu.shape[:2] + (lay.n_rules,))
    for i in range(lay.n_inputs):
        log_w += log_mu[:, :, i, grid[:, i]]  # log of w_l = prod_i mu_{l(i)}(x_i)
    active = pop.rule_active[:, None, :]  # (N, 1, M)
    z = np.where(active, log_w + np.log(np.where(active, pop.rule_weight[:, None, :], 1.0)), -np.inf)
    shift = z.max(axis=2, keepdims=True)
    shift = np.where(np.isfinite(shift), shift, 0.0)
    e = np.exp(z - shift)  # 0 on inactive rules, 1 on the strongest active one
    total = e.sum(axis=2, keepdims=True)
    wbar = e / np.where(total > 0, total, 1.0)
    if not gradient:
        return Strengths(wbar, None)
    dlog_mu = np.where(rel, -2.0 * dist * inv_s2, 0.0)
    dlog_w = dlog_mu[:, :, np.arange(lay.n_inputs)[None, :], grid]  # (N, K, M, n)
    mean = np.einsum("nkm,nkmi->nki", wbar, dlog_w)
    return Strengths(wbar, wbar[..., None] * (dlog_w - mean[:, :, None, :]))


def _extended_inputs(pop: TSKPopulation, x: np.ndarray) -> np.ndarray:
    """(N, K, n + 1): [1, x_1, .., x_n] with irrelevant inputs set to 0."""
    xr = np.where(pop.input_relevant[:, None, :], x[None], 0.0)
    return np.concatenate([np.ones(xr.shape[:2] + (1,)), xr], axis=2)


def normalised_strengths(pop: TSKPopulation, x, gradient: bool = True) -> Strengths:
    """wbar (N, K, M): omega_l w_l / sum_m omega_m w_m over active rules, 0 on inactive rules and
    on constant FLSs; and d wbar / dx (N, K, M, n) unless gradient=False."""
    return _strengths(pop, _check(pop, x), gradient)


def evaluate(pop: TSKPopulation, x, gradient: bool = True) -> TSKOutput:
    """f (N, K), df/dx (N, K, n) and is_constant (N,); constant FLSs give f = 0, df/dx = 0."""
    x = _check(pop, x)
    if pop.consequents is None:
        raise ValueError("evaluate needs pop.consequents; use consequent_basis or pop.with_consequents")
    wbar, dwbar = _strengths(pop, x, gradient)
    cons = pop.consequents  # (N, M, n + 1)
    y = np.einsum("nkj,nmj->nkm", _extended_inputs(pop, x), cons)  # y_l with irrelevant c_lj = 0
    f = np.einsum("nkm,nkm->nk", wbar, y)
    if not gradient:
        return TSKOutput(f, None, pop.is_constant)
    df = np.einsum("nkmi,nkm->nki", dwbar, y)
    df += np.einsum("nkm,nmi->nki", wbar, cons[:, :, 1:]) * pop.input_relevant[:, None, :]
    return TSKOutput(f, df, pop.is_constant)


def consequent_basis(pop: TSKPopulation, x, gradient: bool = True) -> ConsequentBasis:
    """Phi (N, K, M (n + 1)) with f = Phi @ consequents.reshape(N, -1) (per individual), and
    dPhi/dx (N, K, M (n + 1), n). Column l (n + 1) + j is wbar_l x_j (x_0 = 1); columns of
    inactive rules and irrelevant inputs are 0. For a fixed premise f is linear in the
    consequents (hybrid / ANFIS least squares; NOTES "Fuzzy systems and least squares")."""
    x = _check(pop, x)
    lay = pop.layout
    n_ind, n_smp = len(pop), len(x)
    n_cols = lay.n_consequent_genes
    wbar, dwbar = _strengths(pop, x, gradient)
    xe = _extended_inputs(pop, x)  # (N, K, n + 1)
    phi = (wbar[:, :, :, None] * xe[:, :, None, :]).reshape(n_ind, n_smp, n_cols)
    if not gradient:
        return ConsequentBasis(phi, None)
    dphi = dwbar[:, :, :, None, :] * xe[:, :, None, :, None]  # (N, K, M, n + 1, n)
    rel = pop.input_relevant
    for i in range(lay.n_inputs):
        dphi[:, :, :, i + 1, i] += wbar * rel[:, None, None, i]
    return ConsequentBasis(phi, dphi.reshape(n_ind, n_smp, n_cols, lay.n_inputs))
