"""Parameters of N TSK FLSs sharing one `TSKLayout`, decoded from genes (section 3)."""
from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np

from .layout import TSKLayout

from gfid_moo.errors import UsageError


class StructureCounts(NamedTuple):
    """Per individual (N,) ints: on MFs, active rules, relevant inputs (NofMFs, NofRules of eq. (10))."""

    n_mfs: np.ndarray
    n_rules: np.ndarray
    n_inputs: np.ndarray


def _array(name, value, shape, dtype=float) -> np.ndarray:
    a = np.array(value, dtype=dtype)
    if a.shape != shape:
        raise UsageError(f"{name} must have shape {shape}, got {a.shape}")
    if dtype is float and not np.all(np.isfinite(a)):
        raise UsageError(f"{name} must be finite (no NaN or inf)")
    return a


@dataclass(frozen=True, eq=False)
class TSKPopulation:
    """N FLSs of one layout as arrays (the Pinocchio `Data` to the layout's `Model`).

    centres, spreads  (N, n, kmax) in input units; spreads > 0 on existing MFs
    mf_on             (N, n, kmax) bool switch of each MF
    rule_weight       (N, M) omega_l in [0, 1], rules in `layout.rule_grid` order
    consequents       (N, M, n + 1) [c_l0, c_l1, .., c_ln] or None (least-squares mode)
    Padding entries (MF j >= k_i) are ignored: stored as off, centre 0, spread 1.

    Structure (section 3, resolved as follows):
    - input i is relevant iff at least one of its MFs is on; an irrelevant input is dropped
      from the premise and from the consequents (its c_li act as 0);
    - rule l is active iff omega_l > 0 and, on every relevant input, its MF is on; on an
      irrelevant input only the rule with MF index 0 survives, so active rules form a grid
      over relevant inputs without duplicates;
    - an FLS without an active rule is constant (`is_constant`); it evaluates to zeros. This
      includes all MFs off: no relevant input leaves no rule (not a lone bias rule).
    Arrays are copied and read-only, so the cached structure cannot go stale.
    """

    layout: TSKLayout
    centres: np.ndarray
    spreads: np.ndarray
    mf_on: np.ndarray
    rule_weight: np.ndarray
    consequents: np.ndarray | None = None

    def __post_init__(self):
        lay = self.layout
        if not isinstance(lay, TSKLayout):
            raise TypeError(f"layout must be a TSKLayout, got {type(lay).__name__}")
        rule_weight = np.array(self.rule_weight, dtype=float)
        if rule_weight.ndim != 2:
            raise UsageError(f"rule_weight must have shape (N, {lay.n_rules}), got {rule_weight.shape}")
        n_ind = rule_weight.shape[0]
        mf_shape = (n_ind, lay.n_inputs, lay.kmax)
        rule_weight = _array("rule_weight", rule_weight, (n_ind, lay.n_rules))
        if np.any((rule_weight < 0) | (rule_weight > 1)):
            raise UsageError("rule_weight must lie in [0, 1] (decode clips the weight genes)")
        mask = lay.mf_mask[None]
        centres = np.where(mask, _array("centres", self.centres, mf_shape), 0.0)
        spreads = np.where(mask, _array("spreads", self.spreads, mf_shape), 1.0)
        if np.any(spreads <= 0):
            raise UsageError("spreads must be > 0 on every existing MF")
        mf_on = np.array(self.mf_on)
        if mf_on.dtype != bool:
            raise UsageError(f"mf_on must be a bool array, got dtype {mf_on.dtype}")
        mf_on = _array("mf_on", mf_on, mf_shape, dtype=bool) & mask
        fields = dict(centres=centres, spreads=spreads, mf_on=mf_on, rule_weight=rule_weight)
        if self.consequents is not None:
            fields["consequents"] = _array(
                "consequents", self.consequents, (n_ind, lay.n_rules, lay.n_inputs + 1)
            )
        for name, a in fields.items():
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def __len__(self) -> int:
        return self.rule_weight.shape[0]

    def __getitem__(self, index) -> "TSKPopulation":
        """Sub-population; an int keeps the individual axis (N = 1)."""
        if isinstance(index, (int, np.integer)):
            index = slice(index, index + 1) if index != -1 else slice(-1, None)
        pick = lambda a: None if a is None else a[index]  # noqa: E731
        return TSKPopulation(
            self.layout, pick(self.centres), pick(self.spreads), pick(self.mf_on),
            pick(self.rule_weight), pick(self.consequents),
        )

    def with_consequents(self, consequents) -> "TSKPopulation":
        """Same premise, new consequents (N, M, n + 1) or (N, M (n + 1)), e.g. from least squares."""
        c = np.asarray(consequents, dtype=float)
        lay = self.layout
        if c.ndim == 2 and c.shape == (len(self), lay.n_consequent_genes):
            c = c.reshape(len(self), lay.n_rules, lay.n_inputs + 1)
        return replace(self, consequents=c)

    # ---- structure (section 3) ----------------------------------------------------------
    @cached_property
    def input_relevant(self) -> np.ndarray:
        """(N, n) bool: input has at least one MF on."""
        return self.mf_on.any(axis=2)

    @cached_property
    def rule_present(self) -> np.ndarray:
        """(N, M) bool: the rule's MF is on for every relevant input (index 0 on irrelevant inputs),
        whatever its weight; no rule is present without a relevant input."""
        grid = self.layout.rule_grid  # (M, n)
        on = self.mf_on[:, np.arange(self.layout.n_inputs)[None, :], grid]  # (N, M, n)
        rel = self.input_relevant[:, None, :]
        ok = np.where(rel, on, grid[None] == 0)
        return ok.all(axis=2) & self.input_relevant.any(axis=1)[:, None]

    @cached_property
    def rule_active(self) -> np.ndarray:
        """(N, M) bool: present (see `rule_present`) and weight > 0."""
        return self.rule_present & (self.rule_weight > 0)

    @cached_property
    def is_constant(self) -> np.ndarray:
        """(N,) bool: no active rule; the caller falls back to its constant."""
        return ~self.rule_active.any(axis=1)

    def structure_counts(self) -> StructureCounts:
        return structure_counts(self)


def structure_counts(pop: TSKPopulation) -> StructureCounts:
    """On MFs (an on MF makes its input relevant), active rules and relevant inputs per FLS.

    Maxima for eq. (10) are `layout.max_n_mfs`, `layout.max_n_rules`, `layout.n_inputs`.
    """
    return StructureCounts(
        pop.mf_on.sum(axis=(1, 2)), pop.rule_active.sum(axis=1), pop.input_relevant.sum(axis=1)
    )


def _check_genes(layout: TSKLayout, genes, n_cols: int, what: str) -> np.ndarray:
    g = np.asarray(genes, dtype=float)
    if g.ndim == 1:
        g = g[None]
    if g.ndim != 2 or g.shape[1] != n_cols:
        raise UsageError(f"genes must have shape (N, {n_cols}) ({what} of layout {layout.n_mfs}), got {np.shape(genes)}")
    if not np.all(np.isfinite(g)):
        raise UsageError("genes must be finite (no NaN or inf)")
    return g


def _decode_premise(layout: TSKLayout, g: np.ndarray) -> dict:
    sl = layout.gene_slices()
    mf = g[:, sl.mfs].reshape(len(g), layout.max_n_mfs, 3)[:, layout.mf_flat_index]  # (N, n, kmax, 3)
    spreads = mf[..., 1]
    if np.any(spreads[:, layout.mf_mask] <= 0):
        raise UsageError("spread genes must be > 0 (see layout.gene_bounds())")
    return dict(
        centres=mf[..., 0],
        spreads=np.where(layout.mf_mask, spreads, 1.0),
        mf_on=(mf[..., 2] > 0) & layout.mf_mask,  # switch gene > 0: MF on
        rule_weight=np.clip(g[:, sl.weights], 0.0, 1.0),  # weight genes in [-1, 2] clipped to [0, 1]
    )


def decode(layout: TSKLayout, genes) -> TSKPopulation:
    """Genes (N, layout.n_genes) in `layout` gene order -> population with consequents.

    Genes are used as values (no clipping to the search box except the rule weight clip);
    a 1-D array is one individual.
    """
    g = _check_genes(layout, genes, layout.n_genes, "n_genes")
    cons = g[:, layout.gene_slices().consequents].reshape(len(g), layout.n_rules, layout.n_inputs + 1)
    return TSKPopulation(layout, consequents=cons, **_decode_premise(layout, g))


def decode_premise(layout: TSKLayout, genes) -> TSKPopulation:
    """Premise and structure genes (N, layout.n_premise_genes) -> population with consequents=None.

    For least-squares mode: fill consequents later with `pop.with_consequents`.
    """
    g = _check_genes(layout, genes, layout.n_premise_genes, "n_premise_genes")
    return TSKPopulation(layout, **_decode_premise(layout, g))


def encode(pop: TSKPopulation) -> np.ndarray:
    """Inverse of `decode` (or `decode_premise` when consequents is None): genes (N, n_genes).

    Switches encode as +1 / -1 and weights as their value, so decode(encode(pop)) == pop.
    """
    lay = pop.layout
    n_ind = len(pop)
    mask = lay.mf_mask
    switch = np.where(pop.mf_on, lay.switch_bounds[1], lay.switch_bounds[0])
    mf = np.stack([pop.centres[:, mask], pop.spreads[:, mask], switch[:, mask]], axis=2)
    parts = [mf.reshape(n_ind, -1), pop.rule_weight]
    if pop.consequents is not None:
        parts.append(pop.consequents.reshape(n_ind, -1))
    return np.concatenate(parts, axis=1)
