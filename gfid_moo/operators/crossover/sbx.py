"""pymoo's simulated binary crossover (pymoo 0.6.2, `pymoo.operators.crossover.sbx`) with the same random draws
and the same arithmetic on every crossed variable, computed on the crossed variables only: pymoo computes both
branches of the spread factor and the bounds of every variable of every mating, then keeps half of them. The
offspring are pymoo's to the bit (tests/test_operators.py)."""
from __future__ import annotations

import numpy as np
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SimulatedBinaryCrossover

EPS = 1.0e-14  # parents closer than this in a variable are not crossed in it


def _spread(beta, eta, rand):
    """The spread factor betaq of each crossed variable for the bound distance beta (pymoo's calc_betaq)."""
    alpha = 2.0 - np.power(beta, -(eta + 1.0))
    exponent = 1.0 / (eta + 1.0)
    inside, outside = rand <= 1.0 / alpha, rand > 1.0 / alpha
    betaq = np.zeros(beta.shape)
    betaq[inside] = np.power(rand[inside] * alpha[inside], exponent[inside])
    betaq[outside] = np.power(1.0 / (2.0 - rand[outside] * alpha[outside]), exponent[outside])
    return betaq


def cross_sbx(X, xl, xu, eta, prob_var, prob_bin, random_state):
    """Two offspring (2, n_matings, n_var) of the parents X (2, n_matings, n_var); eta, prob_var, prob_bin
    (n_matings, 1)."""
    _, n_matings, n_var = X.shape
    cross = random_state.random((n_matings, n_var)) < prob_var
    cross[np.abs(X[0] - X[1]) <= EPS] = False
    cross[:, xl == xu] = False
    rows, columns = np.nonzero(cross)
    p1, p2 = X[0][cross], X[1][cross]
    smaller = p1 < p2
    y1, y2 = np.where(smaller, p1, p2), np.where(smaller, p2, p1)
    lower, upper = xl[columns], xu[columns]
    eta, prob_bin = eta[rows, 0], prob_bin[rows, 0]
    rand = random_state.random(len(eta))

    delta = y2 - y1
    c1 = 0.5 * ((y1 + y2) - _spread(1.0 + (2.0 * (y1 - lower) / delta), eta, rand) * delta)
    c2 = 0.5 * ((y1 + y2) + _spread(1.0 + (2.0 * (upper - y2) / delta), eta, rand) * delta)
    child1, child2 = np.where(smaller, c1, c2), np.where(smaller, c2, c1)
    exchange = np.bitwise_xor(random_state.random(len(prob_bin)) < prob_bin, p1 > p2)
    child1, child2 = np.where(exchange, (child2, child1), (child1, child2))

    Q = np.copy(X)
    Q[0, cross], Q[1, cross] = child1, child2
    for offspring in Q:  # pymoo's repair_clamp
        offspring[...] = np.where(offspring < xl, xl, offspring)
        offspring[...] = np.where(offspring > xu, xu, offspring)
    return Q


class SBX(SimulatedBinaryCrossover):
    """pymoo's SBX (same parameters and defaults), computed on the crossed variables only."""

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        _, n_matings, _ = X.shape
        eta, prob_var, prob_exch, prob_bin = get(self.eta, self.prob_var, self.prob_exch, self.prob_bin,
                                                 size=(n_matings, 1))
        rand = random_state.random((len(prob_bin), 1))
        prob_bin[rand > prob_exch] = 0.0
        Q = cross_sbx(X.astype(float), problem.xl, problem.xu, eta, prob_var, prob_bin, random_state)
        if self.n_offsprings == 1:
            rand = random_state.random(size=n_matings) < 0.5
            Q[0, rand] = Q[1, rand]
            Q = Q[[0]]
        return Q
