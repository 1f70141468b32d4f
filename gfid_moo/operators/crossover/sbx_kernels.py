"""The arithmetic of `sbx.cross_sbx` between its random draws and numpy's powers, in the order pymoo's numpy
expressions round it. The powers stay numpy's: numpy's vectorised pow differs from libm's in the last bit."""
from __future__ import annotations

import numpy as np

from gfid_moo.compiled import cached_njit


@cached_njit()
def crossed_positions(X, xl, xu, draw, prob_var, eps):
    """Flat indices (row-major, as np.nonzero) of the variables crossed: draw < the mating's prob_var, parents
    more than eps apart, xl != xu."""
    n_matings, n_var = draw.shape
    flat = np.empty(n_matings * n_var, np.int64)
    k = 0
    for i in range(n_matings):
        for j in range(n_var):
            if draw[i, j] < prob_var[i, 0] and not (abs(X[0, i, j] - X[1, i, j]) <= eps) and xl[j] != xu[j]:
                flat[k] = i * n_var + j
                k += 1
    return flat[:k]


@cached_njit()
def bound_distances(X, xl, xu, flat, eta):
    """Per crossed variable: y1 <= y2 the parents, delta = y2 - y1, beta of the lower and the upper bound
    (1 + 2 (y1 - xl) / delta, 1 + 2 (xu - y2) / delta), -(eta + 1) and 1 / (eta + 1)."""
    n = flat.shape[0]
    n_var = X.shape[2]
    y = np.empty((2, n))
    delta, beta_lower, beta_upper, power, exponent = np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        i, j = flat[k] // n_var, flat[k] % n_var
        p1, p2 = X[0, i, j], X[1, i, j]
        y1, y2 = (p1, p2) if p1 < p2 else (p2, p1)
        y[0, k], y[1, k] = y1, y2
        delta[k] = y2 - y1
        beta_lower[k] = 1.0 + (2.0 * (y1 - xl[j]) / delta[k])
        beta_upper[k] = 1.0 + (2.0 * (xu[j] - y2) / delta[k])
        power[k] = -(eta[i, 0] + 1.0)
        exponent[k] = 1.0 / (eta[i, 0] + 1.0)
    return y, delta, beta_lower, beta_upper, power, exponent


@cached_njit()
def spread_bases(beta_power, rand, exponent):
    """pymoo's calc_betaq up to its powers: alpha = 2 - beta^-(eta+1); where rand <= 1 / alpha the base
    rand alpha, where rand > 1 / alpha the base 1 / (2 - rand alpha); (indices, bases, exponents) of each."""
    alpha = 2.0 - beta_power
    inside = np.flatnonzero(rand <= 1.0 / alpha)
    outside = np.flatnonzero(rand > 1.0 / alpha)  # neither where 1 / alpha is nan
    base_in = rand[inside] * alpha[inside]
    base_out = 1.0 / (2.0 - rand[outside] * alpha[outside])
    return inside, base_in, exponent[inside], outside, base_out, exponent[outside]


@cached_njit()
def spread(n, inside, powered_in, outside, powered_out):
    """betaq: the powers at their indices, 0 where neither applies (nan)."""
    betaq = np.zeros(n)
    betaq[inside] = powered_in
    betaq[outside] = powered_out
    return betaq


@cached_njit()
def offspring(X, xl, xu, flat, y, delta, betaq_lower, betaq_upper, exchange_draw, prob_bin):
    """Q: the parents with the crossed variables' children c = ((y1 + y2) -+ betaq delta) / 2 (the first child
    nearer the first parent, exchanged where draw < prob_bin differs from p1 > p2), clamped to [xl, xu]."""
    Q = X.copy()
    n_var = X.shape[2]
    for k in range(flat.shape[0]):
        i, j = flat[k] // n_var, flat[k] % n_var
        p1, p2 = X[0, i, j], X[1, i, j]
        c1 = 0.5 * ((y[0, k] + y[1, k]) - betaq_lower[k] * delta[k])
        c2 = 0.5 * ((y[0, k] + y[1, k]) + betaq_upper[k] * delta[k])
        child1, child2 = (c1, c2) if p1 < p2 else (c2, c1)
        if (exchange_draw[k] < prob_bin[i, 0]) != (p1 > p2):
            child1, child2 = child2, child1
        Q[0, i, j], Q[1, i, j] = child1, child2
    for o in range(2):
        for i in range(Q.shape[1]):
            for j in range(n_var):
                if Q[o, i, j] < xl[j]:
                    Q[o, i, j] = xl[j]
                if Q[o, i, j] > xu[j]:
                    Q[o, i, j] = xu[j]
    return Q
