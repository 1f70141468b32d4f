"""Bit flips where they change the model.

The paper's chromosome codes every MF, rule weight and consequent of every candidate FLS, but a model uses
few of them: the genes of switched-off MFs, of inactive rules and of FLSs not in use, and all but the most
significant bit of a switch gene (its sign is all that is decoded), change nothing. On `scara_paper.toml`
that is over 98 % of the 15,840 bits, so a flip of 1 / n_var per bit almost never reaches a consequent of an FLS in
use. `ExpressedBitflipMutation` flips each *expressed* bit with probability flips / (expressed bits of the
individual): the same bit-flip operator on the bits that matter. Unexpressed genes are still inherited, so an
MF switched on beside MFs of its input finds the values its lineage carried.

When consequents are genes, a flip that switches on the first MF of an input gives birth to that input as
`GridSampling` draws one: every MF of the input on, evenly spaced. The rules it splits copy the weight and
consequents of the rule they come from, so the FLS's output is unchanged; an FLS born from none starts at its
constant (rule weights 1, consequents 0 to the code's resolution; section 5: FLSs and constants evolve
together). One MF alone on a new input is one linear rule, and a second one brings the place and consequents
its lineage left: either mostly spoils the fit before it can pay. On `scara_paper.toml` (`studies/paper_ga.py`,
mpga, 300,000 evaluations, 11 seeds) the median best error was 8.72 without births, 5.02 with births of whole
FLSs only and 4.61 with births of inputs; the chosen model had D11 and D12 of q2 in 3, 6 and 11 of 11 seeds.
"""
from __future__ import annotations

import numpy as np
from pymoo.core.mutation import Mutation

from gfid_moo.coding.gray_problem import unwrapped
from gfid_moo.operators.sampling.grid import full_grid
from gfid_moo.errors import UsageError


def _grey_box(problem):
    inner = unwrapped(problem)
    if not hasattr(inner, "layout") or getattr(problem, "codec", None) is None:
        raise TypeError(f"expressed-bit mutation needs a Gray-coded grey-box problem, got {type(problem).__name__}")
    return inner


def expressed_genes(problem, genes: np.ndarray) -> np.ndarray:
    """(N, n_genes) bool: genes of real gene vectors whose change can change the model."""
    decoded = problem.decode_genes(genes)
    pop, tsk = decoded.fls, problem.layout.tsk
    n_ind, n_c = decoded.fls_on.shape
    used = (decoded.fls_on & ~pop.is_constant.reshape(n_ind, n_c)).reshape(-1, 1)
    mf_on = np.zeros((n_ind * n_c, tsk.max_n_mfs), bool)
    mf_on[:, tsk.mf_flat_index[tsk.mf_mask]] = pop.mf_on[:, tsk.mf_mask]
    mf = np.zeros((n_ind * n_c, tsk.max_n_mfs, 3), bool)
    mf[:, :, 0] = mf[:, :, 1] = mf_on & used  # centre, spread of the MFs in use
    mf[:, :, 2] = True  # every MF switch: MFs can be switched on and off
    weights = pop.rule_present & decoded.fls_on.reshape(-1, 1)  # a weight can make an idle FLS active
    parts = [mf.reshape(n_ind * n_c, -1), weights]
    if problem.fls_switch:
        parts.insert(0, np.ones((n_ind * n_c, 1), bool))
    if problem.consequents == "evolve":
        columns = np.concatenate([np.ones((n_ind * n_c, 1), bool), pop.input_relevant], axis=1)
        parts.append((pop.rule_active[:, :, None] & columns[:, None, :] & used[:, :, None]).reshape(n_ind * n_c, -1))
    return np.concatenate(parts, axis=1).reshape(n_ind, -1)


def switch_genes(problem) -> np.ndarray:
    """(n_genes,) bool: genes decoded by their sign alone (MF switches, FLS switches)."""
    tsk = problem.layout.tsk
    offset = 1 if problem.fls_switch else 0
    per_fls = np.zeros(problem.n_genes // len(problem.layout.candidates), bool)
    per_fls[offset + 2: offset + 3 * tsk.max_n_mfs: 3] = True
    if problem.fls_switch:
        per_fls[0] = True
    return np.tile(per_fls, len(problem.layout.candidates))


def expressed_bits(problem, X) -> np.ndarray:
    """(N, n_var) bool: bits of Gray-coded chromosomes X whose flip can change the model (a switch gene's
    sign is its most significant bit, the others are not expressed)."""
    grey = _grey_box(problem)
    return _expressed_bits_of(grey, _gene_values(problem, grey, np.atleast_2d(X)), problem.codec.n_bits)


def _expressed_bits_of(grey, genes: np.ndarray, n_bits: int) -> np.ndarray:
    bits = np.repeat(expressed_genes(grey, genes), n_bits, axis=1).reshape(len(genes), -1, n_bits)
    bits[:, switch_genes(grey), 1:] = False
    return bits.reshape(len(genes), -1)


def _gene_values(problem, grey, X) -> np.ndarray:
    return problem.decode(X) if grey is not problem else grey.genes(X)


def born_fls(problem, before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """Real genes `after` (N, n_genes) in which every FLS input that had no MF on in `before` and has some on now
    is born: all its MFs on, evenly spaced (`full_grid`). The rules it splits copy the weight and consequents of
    the rule they come from (slope 0 on the new input), so the FLS's output is unchanged; an FLS born from none
    gets rule weights 1 and consequents 0 (at its constant). Evolve mode only: in lsq mode `after` is returned."""
    if problem.consequents != "evolve":
        return after
    tsk, n_c = problem.layout.tsk, len(problem.layout.candidates)
    shape = (len(after), n_c, tsk.n_inputs, tsk.kmax)
    was_on = problem.decode_genes(before).fls.mf_on.reshape(shape).any(axis=3)
    now_on = problem.decode_genes(after).fls.mf_on.reshape(shape).any(axis=3)
    new_input = ~was_on & now_on  # (N, n_c, n)
    if not new_input.any():
        return after
    genes = after.reshape(len(after), n_c, -1).copy()
    offset = 1 if problem.fls_switch else 0
    grid = full_grid(problem, genes[0])
    weights = slice(offset + 3 * tsk.max_n_mfs, offset + 3 * tsk.max_n_mfs + tsk.n_rules)
    n_cols = tsk.n_inputs + 1
    for i, c in zip(*np.nonzero(new_input.any(axis=2))):
        mfs = np.flatnonzero(new_input[i, c][tsk.mf_input])  # every MF of the inputs born
        for part in range(3):  # centre, spread, switch
            genes[i, c, offset + 3 * mfs + part] = grid[c, offset + 3 * mfs + part]
        consequents = genes[i, c, weights.stop:].reshape(tsk.n_rules, n_cols)  # a view: written in place
        if not was_on[i, c].any():
            genes[i, c, weights] = 1.0
            consequents[:] = 0.0
        else:  # rule (.., j on a new input, ..) is split from rule (.., 0, ..), the one active before
            born = new_input[i, c]
            parent_grid = np.where(born[None, :], 0, tsk.rule_grid)
            parent = np.ravel_multi_index(parent_grid.T, tsk.n_mfs)
            genes[i, c, weights] = genes[i, c, weights][parent]
            consequents[:] = consequents[parent]
            consequents[:, 1:][:, born] = 0.0
    return genes.reshape(after.shape)


class ExpressedBitflipMutation(Mutation):
    """Each expressed bit (see `expressed_bits`) flips with probability flips / (expressed bits of the
    individual); for Gray-coded grey-box problems. In evolve mode an input switched on is born (`born_fls`)."""

    def __init__(self, flips: float = 1.0, prob: float = 1.0):
        super().__init__(prob=prob)
        if not (np.isfinite(flips) and flips > 0):
            raise UsageError(f"flips must be a positive number, got {flips!r}")
        self.flips = float(flips)

    def _do(self, problem, X, random_state=None, **kwargs):
        grey = _grey_box(problem)
        before = _gene_values(problem, grey, X)
        expressed = _expressed_bits_of(grey, before, problem.codec.n_bits)
        rate = self.flips / np.maximum(expressed.sum(axis=1, keepdims=True), 1)
        Y = np.asarray(X, bool) ^ (expressed & (random_state.random(X.shape) < rate))
        if grey.consequents != "evolve":
            return Y
        after = _gene_values(problem, grey, Y)
        reborn = born_fls(grey, before, after)
        changed = np.flatnonzero(np.any(reborn != after, axis=1))
        Y[changed] = problem.codec.encode(reborn[changed])
        return Y
