"""First-order TSK FLSs: structure genes, normalisation, gradients, least-squares basis (section 3)."""
import itertools

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gfid_moo.fuzzy import (
    TSKLayout,
    TSKPopulation,
    consequent_basis,
    decode,
    decode_premise,
    encode,
    evaluate,
    evaluate_active,
    memberships,
    normalised_strengths,
    structure_counts,
)

FAST = settings(max_examples=40, deadline=None)


@st.composite
def populations(draw, max_inputs=3, max_mfs=3, n_individuals=st.integers(1, 6), spread_min_frac=0.05):
    """A random layout, random genes inside its bounds, and samples (some beyond the range)."""
    n_mfs = tuple(draw(st.lists(st.integers(1, max_mfs), min_size=1, max_size=max_inputs)))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    n = len(n_mfs)
    lower = rng.uniform(-3, 1, n)
    upper = lower + rng.uniform(0.5, 4, n)
    layout = TSKLayout(n_mfs, lower, upper, spread_min_frac=spread_min_frac, consequent_scale=rng.uniform(0.5, 3))
    lo, hi = layout.gene_bounds()
    genes = rng.uniform(lo, hi, (draw(n_individuals), layout.n_genes))
    x = rng.uniform(lower - 0.25 * (upper - lower), upper + 0.25 * (upper - lower), (draw(st.integers(1, 12)), n))
    return decode(layout, genes), x


def all_on_population(layout, n_individuals=1, seed=0):
    """Every MF on and every rule weight in (0, 1]."""
    rng = np.random.default_rng(seed)
    lo, hi = layout.gene_bounds()
    genes = rng.uniform(lo, hi, (n_individuals, layout.n_genes))
    sl = layout.gene_slices()
    mf_block = genes[:, sl.mfs]
    mf_block[:, 2::3] = 0.5
    genes[:, sl.mfs] = mf_block
    genes[:, sl.weights] = rng.uniform(0.1, 2.0, (n_individuals, layout.n_rules))
    return decode(layout, genes)


def central_difference(fun, x, h):
    """d fun / dx for fun: (K, n) -> (..., K, ...) evaluated sample-wise; returns (..., n) last."""
    cols = []
    for i in range(x.shape[1]):
        step = np.zeros_like(x)
        step[:, i] = h[i]
        cols.append((fun(x + step) - fun(x - step)) / (2 * h[i]))
    return np.stack(cols, axis=-1)


# ---- layout and genes --------------------------------------------------------------------
@given(st.lists(st.integers(1, 4), min_size=1, max_size=4))
def test_gene_count_is_the_papers_N(n_mfs):
    layout = TSKLayout(n_mfs, np.zeros(len(n_mfs)), np.ones(len(n_mfs)))
    n, k = len(n_mfs), np.array(n_mfs)
    assert layout.n_genes == 3 * k.sum() + k.prod() * (n + 2)
    assert layout.n_premise_genes == 3 * k.sum() + k.prod()
    assert len(layout.gene_bounds()[0]) == len(layout.gene_labels()) == layout.n_genes
    assert (layout.max_n_mfs, layout.max_n_rules) == (k.sum(), k.prod())


def test_gene_bounds_follow_documented_order_and_intervals():
    layout = TSKLayout((2, 1), [0.0, -2.0], [1.0, 2.0], consequent_scale=[10.0, 1.0, 2.0])
    lo, hi = layout.gene_bounds()
    labels = layout.gene_labels()
    bounds = dict(zip(labels, zip(lo, hi)))
    assert labels[:6] == ["x1.mf1.centre", "x1.mf1.spread", "x1.mf1.switch",
                          "x1.mf2.centre", "x1.mf2.spread", "x1.mf2.switch"]
    assert bounds["x2.mf1.centre"] == (-2.0, 2.0)
    assert bounds["x2.mf1.spread"] == pytest.approx((0.05 * 4, 1.0 * 4))
    assert bounds["x1.mf2.switch"] == (-1.0, 1.0)
    assert bounds["rule2.weight"] == (-1.0, 2.0)
    assert bounds["rule2.c0"] == (-10.0, 10.0) and bounds["rule2.c2"] == (-2.0, 2.0)
    assert labels.index("rule1.weight") == 3 * 3 and labels.index("rule1.c0") == layout.n_premise_genes
    assert layout.gene_bounds(premise_only=True)[0].shape == (layout.n_premise_genes,)
    assert layout.rule_grid.tolist() == [[0, 0], [1, 0]]


def test_weight_genes_clip_to_unit_interval_and_switch_is_sign():
    layout = TSKLayout((2,), [0.0], [1.0])  # genes: 2 MFs x 3, 2 weights, 2 x 2 consequents
    genes = np.array([[0.2, 0.3, 0.7, 0.8, 0.3, -0.1, -0.5, 1.5, 1, 2, 3, 4],
                      [0.2, 0.3, 0.0, 0.8, 0.3, 1e-9, 0.4, 2.0, 1, 2, 3, 4]])
    pop = decode(layout, genes)
    np.testing.assert_array_equal(pop.rule_weight, [[0.0, 1.0], [0.4, 1.0]])
    np.testing.assert_array_equal(pop.mf_on[:, 0], [[True, False], [False, True]])
    np.testing.assert_array_equal(pop.consequents, [[[1, 2], [3, 4]]] * 2)


@FAST
@given(populations())
def test_encode_then_decode_reproduces_the_population(case):
    pop, x = case
    again = decode(pop.layout, encode(pop))
    for name in ("centres", "spreads", "mf_on", "rule_weight", "consequents"):
        np.testing.assert_array_equal(getattr(again, name), getattr(pop, name))


def test_premise_decode_plus_consequents_equals_full_decode():
    layout = TSKLayout((2, 3), [0, 0], [1, 1])
    genes = np.random.default_rng(1).uniform(*layout.gene_bounds(), (4, layout.n_genes))
    full = decode(layout, genes)
    part = decode_premise(layout, genes[:, : layout.n_premise_genes])
    assert part.consequents is None
    x = np.random.default_rng(2).uniform(0, 1, (5, 2))
    merged = part.with_consequents(genes[:, layout.n_premise_genes:])
    np.testing.assert_array_equal(evaluate(merged, x).f, evaluate(full, x).f)


def reference_output(pop, i, x):
    """Section 3 written out for individual i, rule by rule in linear space, structure rules
    applied from scratch: returns f (K,), active rule count."""
    lay = pop.layout
    relevant = [pop.mf_on[i, j, :k].any() for j, k in enumerate(lay.n_mfs)]
    num, den, n_active = np.zeros(len(x)), np.zeros(len(x)), 0
    for l, mfs in enumerate(itertools.product(*(range(k) for k in lay.n_mfs))):
        on = all(pop.mf_on[i, j, m] if relevant[j] else m == 0 for j, m in enumerate(mfs))
        weight = pop.rule_weight[i, l]
        if not (on and weight > 0 and any(relevant)):
            continue
        n_active += 1
        w = np.ones(len(x))
        y = np.full(len(x), pop.consequents[i, l, 0])
        for j, m in enumerate(mfs):
            if relevant[j]:
                w *= np.exp(-((x[:, j] - pop.centres[i, j, m]) ** 2) / pop.spreads[i, j, m] ** 2)
                y += pop.consequents[i, l, j + 1] * x[:, j]
        num += weight * w * y
        den += weight * w
    return (num / den if n_active else np.zeros(len(x))), n_active


@FAST
@given(populations(spread_min_frac=0.3))
def test_output_matches_rule_by_rule_reference(case):
    pop, x = case
    out = evaluate(pop, x)
    counts = structure_counts(pop)
    for i in range(len(pop)):
        f_ref, n_active = reference_output(pop, i, x)
        np.testing.assert_allclose(out.f[i], f_ref, rtol=1e-10, atol=1e-10)
        assert counts.n_rules[i] == n_active
        assert out.is_constant[i] == (n_active == 0)


@FAST
@given(populations())
def test_memberships_are_the_gaussians_of_section_3_on_inputs_with_an_mf_on(case):
    pop, x = case
    lay = pop.layout
    mu = memberships(pop, x)
    for s_flat, (i, j) in enumerate((i, j) for i in range(lay.n_inputs) for j in range(lay.n_mfs[i])):
        gaussian = np.exp(-(((x[:, i][None] - pop.centres[:, i, j, None]) / pop.spreads[:, i, j, None]) ** 2))
        expected = np.where(pop.input_relevant[:, i, None], gaussian, 1.0)
        np.testing.assert_allclose(mu[:, :, s_flat], expected, rtol=1e-12, atol=1e-300)


# ---- normalisation -------------------------------------------------------------------------
@FAST
@given(populations())
def test_normalised_strengths_sum_to_one_over_active_rules(case):
    pop, x = case
    wbar, _ = normalised_strengths(pop, x)
    assert np.all(np.isfinite(wbar)) and np.all(wbar >= 0)
    sums = wbar.sum(axis=2)
    np.testing.assert_allclose(sums[~pop.is_constant], 1.0, rtol=1e-12)
    np.testing.assert_array_equal(sums[pop.is_constant], 0.0)
    assert np.all(wbar[np.broadcast_to(~pop.rule_active[:, None, :], wbar.shape)] == 0)


def test_strengths_stay_normalised_where_every_gaussian_underflows():
    layout = TSKLayout((3, 2), [0, 0], [1, 1], spread_min_frac=0.01)
    pop = all_on_population(layout, n_individuals=3)
    x = np.array([[1e4, -1e4], [50.0, 50.0], [-300.0, 0.5]])
    assert np.all(np.exp(-((x[:, :1] - 0.5) ** 2) / 0.01**2) == 0)  # plain exp would give 0 / 0
    wbar, dwbar = normalised_strengths(pop, x)
    out = evaluate(pop, x)
    assert np.all(np.isfinite(dwbar)) and np.all(np.isfinite(out.f)) and np.all(np.isfinite(out.df_dx))
    np.testing.assert_allclose(wbar.sum(axis=2), 1.0, rtol=1e-12)


# ---- special structures ----------------------------------------------------------------------
def test_one_mf_per_input_gives_exactly_the_linear_consequent():
    layout = TSKLayout((1, 1, 1), [-1, -1, -1], [1, 1, 1])
    pop = all_on_population(layout, n_individuals=4)
    x = np.random.default_rng(3).uniform(-5, 5, (30, 3))
    c = pop.consequents[:, 0, :]  # (N, n + 1)
    out = evaluate(pop, x)
    np.testing.assert_allclose(out.f, c[:, :1] + c[:, 1:] @ x.T, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(out.df_dx, np.broadcast_to(c[:, None, 1:], out.df_dx.shape), atol=1e-14)


@pytest.mark.parametrize("switch_off", ["all_mfs", "all_weights"])
def test_no_active_rule_gives_constant_flag_and_zeros(switch_off):
    layout = TSKLayout((2, 3), [0, 0], [1, 1])
    pop = all_on_population(layout, n_individuals=2)
    if switch_off == "all_mfs":
        pop = TSKPopulation(layout, pop.centres, pop.spreads, np.zeros_like(pop.mf_on), pop.rule_weight, pop.consequents)
    else:
        pop = TSKPopulation(layout, pop.centres, pop.spreads, pop.mf_on, np.zeros_like(pop.rule_weight), pop.consequents)
    x = np.random.default_rng(4).uniform(0, 1, (7, 2))
    out = evaluate(pop, x)
    basis = consequent_basis(pop, x)
    assert out.is_constant.all()
    for a in (out.f, out.df_dx, basis.phi, basis.dphi_dx):
        np.testing.assert_array_equal(a, 0.0)
    counts = structure_counts(pop)
    assert counts.n_rules.tolist() == [0, 0]
    assert counts.n_mfs.tolist() == ([0, 0] if switch_off == "all_mfs" else [5, 5])


def test_irrelevant_input_does_not_change_output_when_varied():
    layout = TSKLayout((2, 3, 2), [0, 0, 0], [1, 1, 1])
    pop = all_on_population(layout, n_individuals=3, seed=5)
    mf_on = pop.mf_on.copy()
    mf_on[:, 1, :] = False  # input 2 irrelevant, its consequent genes stay non-zero
    pop = TSKPopulation(layout, pop.centres, pop.spreads, mf_on, pop.rule_weight, pop.consequents)
    assert np.all(pop.consequents[:, :, 2] != 0)
    x = np.random.default_rng(6).uniform(0, 1, (9, 3))
    ref = evaluate(pop, x)
    for value in (-50.0, 0.3, 7.0):
        moved = x.copy()
        moved[:, 1] = value
        out = evaluate(pop, moved)
        np.testing.assert_array_equal(out.f, ref.f)
        np.testing.assert_array_equal(out.df_dx, ref.df_dx)
    np.testing.assert_array_equal(ref.df_dx[:, :, 1], 0.0)
    phi = consequent_basis(pop, x).phi.reshape(3, 9, layout.n_rules, 4)
    np.testing.assert_array_equal(phi[..., 2], 0.0)


def test_irrelevant_input_keeps_one_canonical_rule_per_relevant_grid_point():
    layout = TSKLayout((3, 2, 2), [0, 0, 0], [1, 1, 1])
    pop = all_on_population(layout)
    mf_on = pop.mf_on.copy()
    mf_on[0, 0, 1] = False  # 2 of 3 MFs on input 1
    mf_on[0, 2, :] = False  # input 3 irrelevant
    pop = TSKPopulation(layout, pop.centres, pop.spreads, mf_on, pop.rule_weight, pop.consequents)
    active = layout.rule_grid[pop.rule_active[0]]
    assert len(active) == 2 * 2
    assert np.all(active[:, 2] == 0) and np.all(active[:, 0] != 1)
    assert len({tuple(r[:2]) for r in active}) == len(active)
    assert structure_counts(pop) == (pytest.approx([4]), pytest.approx([4]), pytest.approx([2]))


# ---- gradients and least squares basis ---------------------------------------------------------
@FAST
@given(populations(n_individuals=st.integers(1, 3)))
def test_gradients_match_central_differences(case):
    pop, x = case
    h = 1e-6 * (pop.layout.input_upper - pop.layout.input_lower)

    def close(analytic, numeric):
        scale = max(1.0, np.abs(numeric).max())
        np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * scale)

    _, dwbar = normalised_strengths(pop, x)
    close(dwbar, central_difference(lambda z: normalised_strengths(pop, z, gradient=False).wbar, x, h))
    close(evaluate(pop, x).df_dx, central_difference(lambda z: evaluate(pop, z, gradient=False).f, x, h))
    close(consequent_basis(pop, x).dphi_dx,
          central_difference(lambda z: consequent_basis(pop, z, gradient=False).phi, x, h))


@FAST
@given(populations())
def test_consequent_basis_times_consequents_equals_output(case):
    pop, x = case
    basis = consequent_basis(pop, x)
    out = evaluate(pop, x)
    c = pop.consequents.reshape(len(pop), -1)
    np.testing.assert_allclose(np.einsum("nkc,nc->nk", basis.phi, c), out.f, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.einsum("nkci,nc->nki", basis.dphi_dx, c), out.df_dx, rtol=1e-10, atol=1e-10)


@FAST
@given(populations())
def test_vectorised_call_equals_individual_by_individual_loop(case):
    pop, x = case
    out, basis = evaluate(pop, x), consequent_basis(pop, x)
    counts = structure_counts(pop)
    for i in range(len(pop)):
        one = pop[i]
        o1, b1 = evaluate(one, x), consequent_basis(one, x)
        np.testing.assert_allclose(o1.f[0], out.f[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(o1.df_dx[0], out.df_dx[i], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(b1.dphi_dx[0], basis.dphi_dx[i], rtol=1e-12, atol=1e-12)
        assert o1.is_constant[0] == out.is_constant[i]
        assert [int(a[0]) for a in structure_counts(one)] == [int(a[i]) for a in counts]


def test_single_fls_on_twenty_thousand_samples():
    layout = TSKLayout((3, 3, 3), [-1, -1, -1], [1, 1, 1])
    pop = all_on_population(layout)
    x = np.random.default_rng(7).uniform(-1, 1, (20000, 3))
    out = evaluate(pop, x)
    basis = consequent_basis(pop, x)
    assert out.f.shape == (1, 20000) and basis.dphi_dx.shape == (1, 20000, 27 * 4, 3)
    np.testing.assert_allclose(basis.phi[0] @ pop.consequents.reshape(-1), out.f[0], atol=1e-12)


def test_layout_and_population_are_immutable_values():
    layout = TSKLayout((2, 2), [0, 0], [1, 1])
    assert layout == TSKLayout((2, 2), np.zeros(2), np.ones(2)) and len({layout, TSKLayout((2, 2), [0, 0], [1, 1])}) == 1
    assert layout != TSKLayout((2, 2), [0, 0], [1, 2])
    pop = all_on_population(layout)
    with pytest.raises(ValueError):
        pop.centres[0, 0, 0] = 5.0
    with pytest.raises(ValueError):
        layout.input_lower[0] = 1.0


# ---- validation at the door ----------------------------------------------------------------------
def test_inputs_are_validated_with_named_shapes():
    layout = TSKLayout((2, 2), [0, 0], [1, 1])
    pop = all_on_population(layout)
    with pytest.raises(ValueError, match=r"x must have shape \(K, 2\).*\(5, 3\)"):
        evaluate(pop, np.zeros((5, 3)))
    with pytest.raises(ValueError, match=r"genes must have shape \(N, 28\).*\(2, 27\)"):
        decode(layout, np.zeros((2, 27)))
    with pytest.raises(ValueError, match="needs pop.consequents"):
        evaluate(decode_premise(layout, encode(pop)[:, : layout.n_premise_genes]), np.zeros((1, 2)))
    with pytest.raises(ValueError, match="input_lower must have shape"):
        TSKLayout((2, 2), [0], [1, 1])
    with pytest.raises(ValueError, match="rule_weight must lie in"):
        TSKPopulation(layout, pop.centres, pop.spreads, pop.mf_on, pop.rule_weight * 2)


@FAST
@given(populations(n_individuals=st.integers(1, 5)))
def test_the_active_rules_give_the_grid_evaluation_s_output_and_gradient(case):
    pop, x = case
    expected = evaluate(pop, x)
    fls = np.arange(len(pop))
    f, df = evaluate_active(pop, fls, x, gradient=True)
    scale = np.abs(expected.f).max(initial=1.0)
    np.testing.assert_allclose(f, expected.f, rtol=1e-12, atol=1e-12 * scale)
    np.testing.assert_allclose(df, expected.df_dx, rtol=1e-10, atol=1e-10 * np.abs(expected.df_dx).max(initial=1.0))
    picked = fls[::-1][: max(1, len(pop) // 2)]
    f_picked, none = evaluate_active(pop, picked, x, gradient=False)
    assert none is None
    np.testing.assert_array_equal(f_picked, f[picked])
