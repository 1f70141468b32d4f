"""Vectorised first-order TSK evaluation over a population and samples, with analytic d/dx (section 3).

f(x) = sum_l omega_l w_l(x) y_l(x) / sum_l omega_l w_l(x), w_l = prod_i mu_{l(i)}(x_i),
mu(x) = exp(-(x - c)^2 / sigma^2), y_l = c_l0 + sum_j c_lj x_j. The rule weight omega_l scales
numerator and denominator alike. Strengths are computed in log space (max-shift over active
rules), so far from all centres they still sum to 1 instead of giving 0/0.
Shapes: N individuals, K samples, n inputs, M rules, S = sum k_i MFs (flat, gene order).
Sums over the rule grid are matmuls with the layout's 0/1 indicator matrices; gradient arrays
are built with the small input axis outermost and returned as transposed views.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .population import TSKPopulation

from gfid_moo.errors import UsageError

_OFF = -1e300  # log(omega w) of an inactive rule: finite, exp of -inf is slow
LOG_MU_MIN = -1e250  # keeps sum_i log mu finite and far above _OFF for any finite x
LOG_TINY = -700.0  # exp() floor above the subnormal range (underflow is slow); exp(-700) ~ 1e-304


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


class _Premise(NamedTuple):
    wbar: np.ndarray  # (N, K, M)
    dlog_mu: np.ndarray | None  # (N, K, S): d log mu_s / dx_{input(s)}, 0 on irrelevant inputs
    mean: np.ndarray | None  # (N, K, n): sum_l wbar_l d log w_l / dx_i


def _check(pop, x) -> np.ndarray:
    if not isinstance(pop, TSKPopulation):
        raise TypeError(f"pop must be a TSKPopulation, got {type(pop).__name__}")
    a = np.asarray(x, dtype=float)
    n = pop.layout.n_inputs
    if a.ndim != 2 or a.shape[1] != n:
        raise UsageError(f"x must have shape (K, {n}) (samples by inputs), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise UsageError("x must be finite (no NaN or inf)")
    return a


def _distances(pop: TSKPopulation, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x_i(s) - c_s (N, K, S) and 1 / sigma_s^2 (N, 1, S), the latter 0 on irrelevant inputs (mu = 1)."""
    lay = pop.layout
    on_relevant = pop.input_relevant[:, lay.mf_input]  # (N, S)
    inv_s2 = np.where(on_relevant, 1.0 / pop.spreads[:, lay.mf_mask] ** 2, 0.0)[:, None, :]
    dist = x[None, :, lay.mf_input] - pop.centres[:, lay.mf_mask][:, None, :]  # (N, K, S)
    return dist, inv_s2


def memberships(pop: TSKPopulation, x) -> np.ndarray:
    """mu_s(x) = exp(-(x_i(s) - c_s)^2 / sigma_s^2) (N, K, S) of every MF s (flat, gene order: on or off;
    1 on an input without an MF on) at x (K, n)."""
    dist, inv_s2 = _distances(pop, _check(pop, x))
    return np.exp(-dist * dist * inv_s2)


def _premise(pop: TSKPopulation, x: np.ndarray, gradient: bool) -> _Premise:
    lay = pop.layout
    dist, inv_s2 = _distances(pop, x)
    log_mu = np.maximum(-dist * dist * inv_s2, LOG_MU_MIN)  # irrelevant inputs: 0
    z = log_mu @ lay.rule_mf_indicator.T  # log w_l = sum_i log mu_{l(i)}(x_i), (N, K, M)
    active = pop.rule_active
    z += np.where(active, np.log(np.where(active, pop.rule_weight, 1.0)), _OFF)[:, None, :]
    shift = z.max(axis=2, keepdims=True)
    shift[shift <= _OFF / 2] = 0.0  # constant FLS: no active rule
    z -= shift
    np.maximum(z, LOG_TINY, out=z)
    e = np.exp(z, out=z)
    e *= active[:, None, :]  # exactly 0 on inactive rules; the strongest active rule gives 1
    total = e.sum(axis=2, keepdims=True)
    total[total == 0] = 1.0
    wbar = np.divide(e, total, out=e)
    if not gradient:
        return _Premise(wbar, None, None)
    dlog_mu = -2.0 * dist * inv_s2
    mean = ((wbar @ lay.rule_mf_indicator) * dlog_mu) @ lay.mf_input_indicator
    return _Premise(wbar, dlog_mu, mean)


def _dwbar_t(pop: TSKPopulation, prem: _Premise, out=None) -> np.ndarray:
    """(N, K, n, M): d wbar_l / dx_i = wbar_l (d log w_l / dx_i - sum_m wbar_m d log w_m / dx_i)."""
    dlog_w = np.take(prem.dlog_mu, pop.layout.rule_mf_index.T, axis=2)  # (N, K, n, M)
    dlog_w -= prem.mean[..., None]
    return np.multiply(dlog_w, prem.wbar[:, :, None, :], out=out)


def _extended_inputs(pop: TSKPopulation, x: np.ndarray) -> np.ndarray:
    """(N, K, n + 1): [1, x_1, .., x_n] with irrelevant inputs set to 0."""
    xr = np.where(pop.input_relevant[:, None, :], x[None], 0.0)
    return np.concatenate([np.ones(xr.shape[:2] + (1,)), xr], axis=2)


def normalised_strengths(pop: TSKPopulation, x, gradient: bool = True) -> Strengths:
    """wbar (N, K, M) = omega_l w_l / sum_m omega_m w_m over active rules (0 on inactive rules
    and on constant FLSs), and d wbar / dx (N, K, M, n) unless gradient=False."""
    prem = _premise(pop, _check(pop, x), gradient)
    if not gradient:
        return Strengths(prem.wbar, None)
    return Strengths(prem.wbar, _dwbar_t(pop, prem).transpose(0, 1, 3, 2))


def evaluate(pop: TSKPopulation, x, gradient: bool = True) -> TSKOutput:
    """f (N, K), df/dx (N, K, n) and is_constant (N,); constant FLSs give f = 0, df/dx = 0."""
    x = _check(pop, x)
    if pop.consequents is None:
        raise UsageError("evaluate needs pop.consequents; use consequent_basis or pop.with_consequents")
    lay = pop.layout
    prem = _premise(pop, x, gradient)
    cons = pop.consequents  # (N, M, n + 1)
    y = _extended_inputs(pop, x) @ cons.transpose(0, 2, 1)  # y_l, with c_lj = 0 on irrelevant inputs
    u = prem.wbar * y
    f = u.sum(axis=2)
    if not gradient:
        return TSKOutput(f, None, pop.is_constant)
    # df/dx_i = sum_l (d wbar_l / dx_i) y_l + sum_l wbar_l c_li, without forming d wbar / dx
    df = ((u @ lay.rule_mf_indicator) * prem.dlog_mu) @ lay.mf_input_indicator
    df -= prem.mean * f[:, :, None]
    df += (prem.wbar @ cons[:, :, 1:]) * pop.input_relevant[:, None, :]
    return TSKOutput(f, df, pop.is_constant)


def consequent_basis(pop: TSKPopulation, x, gradient: bool = True) -> ConsequentBasis:
    """Phi (N, K, M (n + 1)) with f = Phi @ consequents.reshape(N, -1) per individual, and
    dPhi/dx (N, K, M (n + 1), n), a transposed view (np.ascontiguousarray for C order).

    Column l (n + 1) + j is wbar_l x_j (x_0 = 1); columns of inactive rules and irrelevant
    inputs are 0. For a fixed premise f is linear in the consequents (Takagi-Sugeno 1985; the
    least-squares half of ANFIS's hybrid learning, Jang 1993)."""
    x = _check(pop, x)
    lay = pop.layout
    n_ind, n_smp, n = len(pop), len(x), lay.n_inputs
    prem = _premise(pop, x, gradient)
    xe = _extended_inputs(pop, x)  # (N, K, n + 1)
    phi = np.einsum("nkm,nkj->nkmj", prem.wbar, xe).reshape(n_ind, n_smp, -1)
    if not gradient:
        return ConsequentBasis(phi, None)
    # d(wbar_l x_j)/dx_i = (d wbar_l / dx_i) x_j + wbar_l [j = i] rel_i: one matmul per (i, l)
    left = np.empty((n_ind, n_smp, n, lay.n_rules, 2))  # [d wbar_l / dx_i, wbar_l]
    _dwbar_t(pop, prem, out=left[..., 0])
    left[..., 1] = prem.wbar[:, :, None, :]
    eye = np.zeros((n_ind, n, n + 1))
    eye[:, np.arange(n), np.arange(1, n + 1)] = pop.input_relevant
    shape = (n_ind, n_smp, n, 1, n + 1)
    right = np.concatenate(
        [np.broadcast_to(xe[:, :, None, None, :], shape), np.broadcast_to(eye[:, None, :, None, :], shape)], axis=3
    )
    dphi = left @ right  # (N, K, n, M, n + 1)
    return ConsequentBasis(phi, dphi.reshape(n_ind, n_smp, n, -1).transpose(0, 1, 3, 2))
