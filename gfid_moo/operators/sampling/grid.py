"""Initial FLSs as the engineer would draw them: evenly spaced MFs on a few inputs of a few candidates.

Uniform random genes give FLSs with MFs at random places and widths, half of them on, on every input of
every candidate: wide, ill-conditioned models far from any good one. Here every individual switches on
each candidate FLS with its own probability (drawn per individual in [0, 1/2], so sizes from the
constants-only model to large ones occur), and an on FLS uses 1-2 inputs, each with 2..k evenly spaced
MFs (neighbours cross at 0.5) and every rule weight 1; its consequents, when they are genes, start at 0,
so the FLS starts at its constant (section 5: FLSs and constants evolve together). The centres and
spreads are jittered, and genes that the structure leaves unused stay uniformly random. `GridSampling`
mixes such individuals with uniformly random ones: on the SCARA (3,000 evaluations, seeds 0-2) the mix
found the model every time, grid individuals alone once in three. Individual 0 is the constants-only model,
individual 1 the full grid (every candidate, every MF): the two ends of the front.
"""
from __future__ import annotations

import numpy as np
from pymoo.core.sampling import Sampling

from gfid_moo.coding.gray_problem import unwrapped
from gfid_moo.errors import UsageError

CROSSING = np.sqrt(1.0 / np.log(2.0))  # sigma / spacing at which neighbouring MFs cross at 0.5
JITTER = 0.1  # of the spacing, on centres and spreads
MAX_INPUTS = 2


def grid_genes(problem, n_samples: int, random_state: np.random.Generator) -> np.ndarray:
    """(n_samples, n_genes) real genes of a GreyBoxFuzzyProblem in its gene order."""
    tsk, n_c = problem.layout.tsk, len(problem.layout.candidates)
    lower, upper = problem.gene_lower, problem.gene_upper
    if n_samples == 0:
        return np.zeros((0, len(lower)))
    genes = lower + (upper - lower) * random_state.random((n_samples, len(lower)))
    per_fls = genes.reshape(n_samples, n_c, -1)
    offset = 1 if problem.fls_switch else 0
    mf_start = np.concatenate([[0], np.cumsum(tsk.n_mfs)[:-1]])
    span = tsk.input_upper - tsk.input_lower
    spread_bounds = (tsk.spread_min_frac * span, tsk.spread_max_frac * span)
    weights = slice(offset + 3 * tsk.max_n_mfs, offset + 3 * tsk.max_n_mfs + tsk.n_rules)
    consequents = slice(weights.stop, None)
    for i in range(n_samples):
        p_on = 0.5 * random_state.random()
        for c in range(n_c):
            fls = per_fls[i, c]
            switches = slice(offset + 2, weights.start, 3)
            fls[switches] = tsk.switch_bounds[0] * random_state.random(tsk.max_n_mfs)  # every MF off, near on
            fls[weights] = 1.0
            fls[consequents] = 0.0
            on = i > 0 and random_state.random() < p_on  # individual 0 is the constants-only model
            if problem.fls_switch:
                fls[0] = (upper[0] if on else lower[0]) * random_state.random()
            if not on:
                continue
            n_inputs = random_state.integers(1, min(MAX_INPUTS, tsk.n_inputs) + 1)
            for inp in random_state.choice(tsk.n_inputs, size=n_inputs, replace=False):
                k = tsk.n_mfs[inp]
                m = int(random_state.integers(min(2, k), k + 1))
                spacing = span[inp] / max(m - 1, 1)
                centres = np.linspace(tsk.input_lower[inp], tsk.input_upper[inp], m) if m > 1 else \
                    np.array([0.5 * (tsk.input_lower[inp] + tsk.input_upper[inp])])
                centres = centres + JITTER * spacing * random_state.uniform(-1, 1, m)
                spreads = CROSSING * 0.5 * spacing * (1 + JITTER * random_state.uniform(-1, 1, m))
                for j in range(m):
                    base = offset + 3 * (mf_start[inp] + j)
                    fls[base] = np.clip(centres[j], tsk.input_lower[inp], tsk.input_upper[inp])
                    fls[base + 1] = np.clip(spreads[j], spread_bounds[0][inp], spread_bounds[1][inp])
                    fls[base + 2] = tsk.switch_bounds[1] * random_state.uniform(0.1, 1.0)
    if n_samples > 1:  # individual 1: the other end of the front, every candidate on, every MF of every input
        per_fls[1] = full_grid(problem, per_fls[1])
    return per_fls.reshape(n_samples, -1)


def full_grid(problem, genes: np.ndarray) -> np.ndarray:
    """(n_candidates, genes per FLS): every candidate an FLS with evenly spaced MFs (crossing at 0.5) on every
    input, all on, rule weights 1, consequents 0; `genes` gives the shape and the unused genes."""
    tsk = problem.layout.tsk
    offset = 1 if problem.fls_switch else 0
    genes = genes.copy()
    if problem.fls_switch:
        genes[:, 0] = problem.gene_upper[0]
    mf_start = np.concatenate([[0], np.cumsum(tsk.n_mfs)[:-1]])
    span = tsk.input_upper - tsk.input_lower
    for inp, k in enumerate(tsk.n_mfs):
        spacing = span[inp] / max(k - 1, 1)
        centres = np.linspace(tsk.input_lower[inp], tsk.input_upper[inp], k) if k > 1 else \
            np.array([0.5 * (tsk.input_lower[inp] + tsk.input_upper[inp])])
        spread = np.clip(CROSSING * 0.5 * spacing, tsk.spread_min_frac * span[inp], tsk.spread_max_frac * span[inp])
        for j in range(k):
            base = offset + 3 * (mf_start[inp] + j)
            genes[:, base], genes[:, base + 1], genes[:, base + 2] = centres[j], spread, tsk.switch_bounds[1]
    weights = slice(offset + 3 * tsk.max_n_mfs, offset + 3 * tsk.max_n_mfs + tsk.n_rules)
    genes[:, weights] = 1.0
    genes[:, weights.stop:] = 0.0
    return genes


class GridSampling(Sampling):
    """pymoo Sampling for GreyBoxFuzzyProblems: `grid_genes` for all but `random_fraction` of the
    individuals, which get uniformly random genes (diversity the grid lacks); on a Gray-coded problem (binary, or a
    real one wrapped in GrayCodedProblem) the genes are encoded to the nearest bit strings and the random ones are
    random bits."""

    def __init__(self, random_fraction: float = 0.5):
        super().__init__()
        if not 0 <= random_fraction <= 1:
            raise UsageError(f"random_fraction must be in [0, 1], got {random_fraction}")
        self.random_fraction = random_fraction

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        n_random = int(round(self.random_fraction * n_samples))
        grid = grid_genes(unwrapped(problem), n_samples - n_random, random_state)
        if problem.codec is not None:
            return np.concatenate([problem.codec.encode(grid), random_state.random((n_random, problem.n_var)) < 0.5])
        uniform = problem.gene_lower + (problem.gene_upper - problem.gene_lower) * random_state.random(
            (n_random, problem.n_var))
        return np.concatenate([grid, uniform])
