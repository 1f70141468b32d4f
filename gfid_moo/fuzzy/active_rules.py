"""A population's active rules packed to the front, and the TSK output computed from them alone (the rules an
FLS uses are few of its grid's): the same f and df/dx as `tsk.evaluate`, to rounding."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from gfid_moo.compiled import cached_njit

from .population import TSKPopulation
from .tsk import LOG_MU_MIN, LOG_TINY


class ActiveRules(NamedTuple):
    """The active rules of some FLSs of a population, packed to the front in rule order (slots past `count`
    are padding), with each rule's MF per input."""

    rule: np.ndarray  # (n_fls, L) rule index l
    count: np.ndarray  # (n_fls,) active rules
    centres: np.ndarray  # (n_fls, L, n)
    inv_s2: np.ndarray  # (n_fls, L, n) 1 / sigma^2, 0 on irrelevant inputs
    log_weight: np.ndarray  # (n_fls, L) log omega_l
    relevant: np.ndarray  # (n_fls, n)

    @classmethod
    def of(cls, premise: TSKPopulation, fls: np.ndarray) -> "ActiveRules":
        """The active rules of FLSs `fls` (indices) of `premise`."""
        lay = premise.layout
        active = premise.rule_active[fls]
        count = active.sum(axis=1)
        width = max(int(count.max(initial=0)), 1)
        rule = np.argsort(~active, axis=1, kind="stable")[:, :width]
        grid = lay.rule_grid[rule]  # (n_fls, L, n)
        inputs = np.arange(lay.n_inputs)[None, None, :]
        relevant = premise.input_relevant[fls]
        centres = premise.centres[fls[:, None, None], inputs, grid]
        inv_s2 = np.where(relevant[:, None, :], 1.0 / premise.spreads[fls[:, None, None], inputs, grid] ** 2, 0.0)
        in_use = np.arange(width)[None, :] < count[:, None]
        log_weight = np.log(np.where(in_use, np.take_along_axis(premise.rule_weight[fls], rule, axis=1), 1.0))
        return cls(rule, count, centres, inv_s2, log_weight, np.ascontiguousarray(relevant))

    def columns(self, first_column: np.ndarray):
        """(FLS, design column, consequent index l (n + 1) + j) of every column `fill_fls_columns` writes."""
        n_fls, width = self.rule.shape
        n_in = self.relevant.shape[1]
        extended = np.concatenate([np.ones((n_fls, 1), bool), self.relevant], axis=1)
        valid = ((np.arange(width)[None, :] < self.count[:, None])[:, :, None] & extended[:, None, :])
        valid = valid.reshape(n_fls, -1)
        position = (self.rule[:, :, None] * (n_in + 1) + np.arange(n_in + 1)).reshape(n_fls, -1)
        local, r = np.nonzero(valid)
        rank = (np.cumsum(valid, axis=1) - 1)[local, r]
        return local, first_column[local] + rank, position[local, r]


    def consequents(self, pop: TSKPopulation, fls: np.ndarray) -> np.ndarray:
        """(n_fls, L, n + 1) the active rules' consequents, 0 on irrelevant inputs (they act as 0)."""
        taken = np.take_along_axis(pop.consequents[fls], self.rule[:, :, None], axis=1)
        taken[:, :, 1:] *= self.relevant[:, None, :]
        return taken


def evaluate_active(pop: TSKPopulation, fls: np.ndarray, x: np.ndarray, gradient: bool):
    """f (n_fls, K) and df/dx (n_fls, K, n) (None without gradient) of FLSs `fls` of `pop` at x (K, n)."""
    rules = ActiveRules.of(pop, fls)
    f, df = tsk_output(np.ascontiguousarray(x, dtype=float), rules.centres, rules.inv_s2, rules.log_weight,
                       rules.count, rules.consequents(pop, fls), gradient)
    return f, (df if gradient else None)


@cached_njit(nogil=True)
def rule_strengths(x_k, centres, inv_s2, log_weight, count, wbar, dlog):
    """wbar[:count] at one sample x_k (n,): omega_l w_l / sum over the active rules, in log space with a max
    shift; dlog[s, i] = d log mu / dx_i of slot s's MF (0 on irrelevant inputs)."""
    n_in = x_k.shape[0]
    shift = -np.inf
    for s in range(count):
        total = 0.0
        for i in range(n_in):
            d = x_k[i] - centres[s, i]
            total += max(-d * d * inv_s2[s, i], LOG_MU_MIN)
            dlog[s, i] = -2.0 * d * inv_s2[s, i]
        total += log_weight[s]
        wbar[s] = total
        shift = max(shift, total)
    norm = 0.0
    for s in range(count):
        wbar[s] = np.exp(max(wbar[s] - shift, LOG_TINY))
        norm += wbar[s]
    for s in range(count):
        wbar[s] /= norm


@cached_njit(nogil=True)
def tsk_output(x, centres, inv_s2, log_weight, count, consequents, gradient):
    """f = sum_l wbar_l y_l, y_l = c_l0 + sum_j c_lj x_j, and df/dx_i = sum_l wbar_l (y_l (d log w_l / dx_i
    - sum_m wbar_m d log w_m / dx_i) + c_li), per FLS over its active rules."""
    n_fls, n_slots, n_in = centres.shape
    n_samples = x.shape[0]
    f = np.zeros((n_fls, n_samples))
    df = np.zeros((n_fls, n_samples, n_in if gradient else 0))
    wbar = np.empty(n_slots)
    dlog = np.empty((n_slots, n_in))
    y = np.empty(n_slots)
    for fi in range(n_fls):
        m = count[fi]
        if m == 0:
            continue
        for k in range(n_samples):
            rule_strengths(x[k], centres[fi], inv_s2[fi], log_weight[fi], m, wbar, dlog)
            value = 0.0
            for s in range(m):
                total = consequents[fi, s, 0]
                for j in range(n_in):
                    total += consequents[fi, s, j + 1] * x[k, j]
                y[s] = total
                value += wbar[s] * total
            f[fi, k] = value
            if gradient:
                for i in range(n_in):
                    mean = 0.0
                    for s in range(m):
                        mean += wbar[s] * dlog[s, i]
                    total = 0.0
                    for s in range(m):
                        total += wbar[s] * (y[s] * (dlog[s, i] - mean) + consequents[fi, s, i + 1])
                    df[fi, k, i] = total
    return f, df
