"""Immutable description of one first-order TSK FLS family: inputs, MF grid, gene layout (section 3)."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import NamedTuple

import numpy as np

from gfid_moo.errors import UsageError

MAX_MFS = 9  # per input, in problem and model files: the rule grid grows as the product over inputs


class GeneSlices(NamedTuple):
    """Column ranges of one chromosome; see `TSKLayout` for the order inside each range."""

    mfs: slice
    weights: slice
    consequents: slice


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _interval(name: str, value) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise UsageError(f"{name} must be a finite interval (lower, upper) with lower < upper, got {value!r}")
    return lo, hi


@dataclass(frozen=True, eq=False)
class TSKLayout:
    """What an FLS of this family is: n inputs, k_i Gaussian MFs on input i, the full grid of rules.

    Section 3: M = prod k_i rules, N = sum 3 k_i + M (n + 2) genes per FLS.

    Gene intervals (genes are values in these units, a Gray codec maps bits onto them):
      centre      [input_lower_i, input_upper_i]
      spread      [spread_min_frac, spread_max_frac] * (input_upper_i - input_lower_i)
      switch      switch_bounds, default [-1, 1]; > 0 means the MF is on
      rule weight weight_bounds, default [-1, 2], clipped to [0, 1] on decode
      consequent  consequent_bounds * consequent_scale; the scale is a scalar or one value
                  per consequent column (bias, x_1 .. x_n), e.g. to match torque units.

    Gene order of a chromosome (`gene_bounds`, `gene_labels`):
      1. for input i = 1..n, for MF j = 1..k_i: centre, spread, switch      3 sum k_i genes
      2. for rule l = 1..M: weight                                         M genes
      3. for rule l = 1..M: c_l0, c_l1, .., c_ln                           M (n + 1) genes
    Rules follow `rule_grid` (C order: the last input's MF index runs fastest).
    Blocks 1-2 are the premise and structure genes (`n_premise_genes`); they come first so
    that least-squares ("hybrid") mode, where consequents are not genes, uses the prefix.
    The paper counts the weight with its rule; keeping it in the prefix only reorders genes.
    """

    n_mfs: tuple[int, ...]
    input_lower: np.ndarray
    input_upper: np.ndarray
    spread_min_frac: float = 0.05
    spread_max_frac: float = 1.0
    switch_bounds: tuple[float, float] = (-1.0, 1.0)
    weight_bounds: tuple[float, float] = (-1.0, 2.0)
    consequent_bounds: tuple[float, float] = (-1.0, 1.0)
    consequent_scale: float | np.ndarray = 1.0

    def __post_init__(self):
        try:
            n_mfs = tuple(int(k) for k in self.n_mfs)
        except TypeError:
            raise UsageError(f"n_mfs must be a sequence of ints (k_1, .., k_n), got {self.n_mfs!r}") from None
        if len(n_mfs) == 0 or min(n_mfs) < 1 or any(int(k) != k for k in self.n_mfs):
            raise UsageError(f"n_mfs must hold at least one int, each >= 1, got {self.n_mfs!r}")
        n = len(n_mfs)
        lower = np.array(self.input_lower, dtype=float).reshape(-1)
        upper = np.array(self.input_upper, dtype=float).reshape(-1)
        for name, arr in (("input_lower", lower), ("input_upper", upper)):
            if arr.shape != (n,):
                raise UsageError(f"{name} must have shape ({n},) to match n_mfs, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise UsageError(f"{name} must be finite, got {arr}")
        if np.any(upper <= lower):
            raise UsageError(f"input_upper must exceed input_lower on every input, got {lower} and {upper}")
        smin, smax = _interval("(spread_min_frac, spread_max_frac)", (self.spread_min_frac, self.spread_max_frac))
        if smin <= 0:
            raise UsageError(f"spread_min_frac must be > 0, got {smin}")
        scale = np.array(self.consequent_scale, dtype=float)
        if scale.ndim == 0:
            scale = np.full(n + 1, float(scale))
        if scale.shape != (n + 1,) or not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise UsageError(
                f"consequent_scale must be a positive scalar or have shape ({n + 1},) "
                f"(bias, x_1..x_n), got {np.shape(self.consequent_scale)} {self.consequent_scale!r}"
            )
        set_ = object.__setattr__
        set_(self, "n_mfs", n_mfs)
        set_(self, "input_lower", _readonly(lower))
        set_(self, "input_upper", _readonly(upper))
        set_(self, "spread_min_frac", smin)
        set_(self, "spread_max_frac", smax)
        switch = _interval("switch_bounds", self.switch_bounds)
        if not switch[0] <= 0 < switch[1]:
            raise UsageError(f"switch_bounds must contain off (<= 0) and on (> 0) values, got {switch}")
        set_(self, "switch_bounds", switch)
        set_(self, "weight_bounds", _interval("weight_bounds", self.weight_bounds))
        set_(self, "consequent_bounds", _interval("consequent_bounds", self.consequent_bounds))
        set_(self, "consequent_scale", _readonly(scale))

    # Value semantics despite array fields (dataclass eq would compare arrays elementwise).
    def _key(self):
        return (
            self.n_mfs,
            tuple(self.input_lower),
            tuple(self.input_upper),
            self.spread_min_frac,
            self.spread_max_frac,
            self.switch_bounds,
            self.weight_bounds,
            self.consequent_bounds,
            tuple(self.consequent_scale),
        )

    def __eq__(self, other):
        return isinstance(other, TSKLayout) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    # ---- sizes -------------------------------------------------------------------------
    @property
    def n_inputs(self) -> int:
        return len(self.n_mfs)

    @property
    def kmax(self) -> int:
        """Padded MF axis length of population arrays."""
        return max(self.n_mfs)

    @property
    def n_rules(self) -> int:
        """M = prod k_i, the complete rule grid (section 3)."""
        return int(np.prod(self.n_mfs))

    @property
    def max_n_mfs(self) -> int:
        """sum k_i: maxNofMFs of eq. (10)."""
        return int(sum(self.n_mfs))

    @property
    def max_n_rules(self) -> int:
        """prod k_i: maxNofRules of eq. (10)."""
        return self.n_rules

    @property
    def n_premise_genes(self) -> int:
        """Centre, spread, switch per MF and one weight per rule: 3 sum k_i + M."""
        return 3 * self.max_n_mfs + self.n_rules

    @property
    def n_consequent_genes(self) -> int:
        return self.n_rules * (self.n_inputs + 1)

    @property
    def n_genes(self) -> int:
        """The paper's N = sum_j 3 k_j + (prod_j k_j)(n + 2) (section 3)."""
        return self.n_premise_genes + self.n_consequent_genes

    def gene_slices(self) -> GeneSlices:
        s = 3 * self.max_n_mfs
        return GeneSlices(slice(0, s), slice(s, self.n_premise_genes), slice(self.n_premise_genes, self.n_genes))

    # ---- grids and index maps ----------------------------------------------------------
    @cached_property
    def rule_grid(self) -> np.ndarray:
        """(M, n) int: MF index of each rule on each input, C order (last input fastest)."""
        grid = np.indices(self.n_mfs).reshape(self.n_inputs, -1).T
        return _readonly(np.ascontiguousarray(grid, dtype=np.intp))

    @cached_property
    def mf_mask(self) -> np.ndarray:
        """(n, kmax) bool: True where MF j exists on input i (False is padding)."""
        return _readonly(np.arange(self.kmax)[None, :] < np.array(self.n_mfs)[:, None])

    @cached_property
    def mf_flat_index(self) -> np.ndarray:
        """(n, kmax) int: position of MF (i, j) in the MF gene block (0 on padding)."""
        offsets = np.concatenate([[0], np.cumsum(self.n_mfs)[:-1]])
        idx = offsets[:, None] + np.arange(self.kmax)[None, :]
        return _readonly(np.where(self.mf_mask, idx, 0).astype(np.intp))

    @cached_property
    def mf_input(self) -> np.ndarray:
        """(sum k_i,) int: input of each MF in flat (gene) order."""
        return _readonly(np.repeat(np.arange(self.n_inputs), self.n_mfs).astype(np.intp))

    @cached_property
    def rule_mf_index(self) -> np.ndarray:
        """(M, n) int: flat index of the MF rule l uses on input i."""
        offsets = np.concatenate([[0], np.cumsum(self.n_mfs)[:-1]]).astype(np.intp)
        return _readonly(offsets[None, :] + self.rule_grid)

    @cached_property
    def rule_mf_indicator(self) -> np.ndarray:
        """(M, sum k_i) float 0/1: rule l uses MF s; turns sums over MFs into one matmul."""
        a = np.zeros((self.n_rules, self.max_n_mfs))
        a[np.arange(self.n_rules)[:, None], self.rule_mf_index] = 1.0
        return _readonly(a)

    @cached_property
    def mf_input_indicator(self) -> np.ndarray:
        """(sum k_i, n) float 0/1: MF s lies on input i."""
        return _readonly((self.mf_input[:, None] == np.arange(self.n_inputs)[None, :]).astype(float))

    # ---- gene bounds ---------------------------------------------------------------------
    def gene_bounds(self, premise_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) arrays of length n_genes (or n_premise_genes) in the documented order."""
        span = self.input_upper - self.input_lower
        k = np.array(self.n_mfs)
        per_mf_lo = np.stack(
            [np.repeat(self.input_lower, k), np.repeat(self.spread_min_frac * span, k),
             np.full(k.sum(), self.switch_bounds[0])], axis=1,
        ).reshape(-1)
        per_mf_hi = np.stack(
            [np.repeat(self.input_upper, k), np.repeat(self.spread_max_frac * span, k),
             np.full(k.sum(), self.switch_bounds[1])], axis=1,
        ).reshape(-1)
        lower = [per_mf_lo, np.full(self.n_rules, self.weight_bounds[0])]
        upper = [per_mf_hi, np.full(self.n_rules, self.weight_bounds[1])]
        if not premise_only:
            lower.append(np.tile(self.consequent_bounds[0] * self.consequent_scale, self.n_rules))
            upper.append(np.tile(self.consequent_bounds[1] * self.consequent_scale, self.n_rules))
        return np.concatenate(lower), np.concatenate(upper)

    def gene_labels(self, premise_only: bool = False) -> list[str]:
        """Readable names in gene order, e.g. 'x2.mf1.spread', 'rule3.weight', 'rule3.c0'."""
        labels = [
            f"x{i + 1}.mf{j + 1}.{part}"
            for i, k in enumerate(self.n_mfs)
            for j in range(k)
            for part in ("centre", "spread", "switch")
        ]
        labels += [f"rule{l + 1}.weight" for l in range(self.n_rules)]
        if not premise_only:
            labels += [f"rule{l + 1}.c{j}" for l in range(self.n_rules) for j in range(self.n_inputs + 1)]
        return labels
