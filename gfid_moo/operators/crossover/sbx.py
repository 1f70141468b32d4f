"""pymoo's simulated binary crossover (pymoo 0.6.2, `pymoo.operators.crossover.sbx`) with the same random draws
and the same arithmetic on every crossed variable, computed on the crossed variables only: pymoo computes both
branches of the spread factor and the bounds of every variable of every mating, then keeps half of them. The
offspring are pymoo's to the bit (tests/test_operators.py)."""
from __future__ import annotations

import numpy as np
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SimulatedBinaryCrossover

from gfid_moo.operators.crossover.sbx_kernels import (bound_distances, crossed_positions, offspring, spread,
                                                     spread_bases)

EPS = 1.0e-14  # parents closer than this in a variable are not crossed in it


def _spread(beta, power, exponent, rand):
    """The spread factor betaq of each crossed variable for the bound distance beta (pymoo's calc_betaq)."""
    inside, base_in, exponent_in, outside, base_out, exponent_out = spread_bases(np.power(beta, power), rand,
                                                                               exponent)
    return spread(len(beta), inside, np.power(base_in, exponent_in), outside, np.power(base_out, exponent_out))


def cross_sbx(X, xl, xu, eta, prob_var, prob_bin, random_state):
    """Two offspring (2, n_matings, n_var) of the parents X (2, n_matings, n_var); eta, prob_var, prob_bin
    (n_matings, 1)."""
    _, n_matings, n_var = X.shape
    xl, xu = np.asarray(xl, float), np.asarray(xu, float)
    flat = crossed_positions(X, xl, xu, random_state.random((n_matings, n_var)), prob_var, EPS)
    y, delta, beta_lower, beta_upper, power, exponent = bound_distances(X, xl, xu, flat, eta)
    rand = random_state.random(len(flat))
    betaq_lower = _spread(beta_lower, power, exponent, rand)
    betaq_upper = _spread(beta_upper, power, exponent, rand)
    return offspring(X, xl, xu, flat, y, delta, betaq_lower, betaq_upper, random_state.random(len(flat)), prob_bin)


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
