"""Bit flips where they change the model (ExpressedBitflipMutation)."""
import numpy as np
import pytest

from gfid_moo import GreyBoxFuzzyProblem
from gfid_moo.algorithms.factory import make_algorithm
from gfid_moo.coding.gray_problem import GrayCodedProblem
from gfid_moo.operators.mutation import ExpressedBitflipMutation, born_fls, expressed_bits
from gfid_moo.fuzzy import evaluate
from gfid_moo.operators.sampling import GridSampling

from test_greybox_fuzzy import make_layout, uniform_data


def _problem(consequents="evolve", fls_switch=False, encoding="binary"):
    layout = make_layout("scara_paper", n_mfs=(2, 2, 2, 1))
    data = uniform_data(40, tau=np.random.default_rng(2).normal(size=(40, 4)))
    constants = np.random.default_rng(3).normal(size=layout.structure.n_unknowns)
    return GreyBoxFuzzyProblem(layout, data, constants, consequents=consequents, encoding=encoding, n_bits=6,
                               fls_switch=fls_switch, max_columns=None)


def _individuals(problem, n=12, seed=0):
    """Grid individuals (few FLSs on) and random ones (many on)."""
    return GridSampling(random_fraction=0.5)._do(problem, n, random_state=np.random.default_rng(seed))


@pytest.mark.parametrize("consequents, fls_switch", [("evolve", False), ("lsq", True)])
def test_flipping_a_bit_that_is_not_expressed_leaves_the_objectives_unchanged(consequents, fls_switch):
    problem = _problem(consequents, fls_switch)
    X = _individuals(problem)
    expressed = expressed_bits(problem, X)
    F = problem.evaluate(X, return_values_of=["F"])
    rng = np.random.default_rng(1)
    changed = 0
    for i in range(len(X)):
        silent = np.flatnonzero(~expressed[i])
        loud = np.flatnonzero(expressed[i])
        assert 0 < len(loud) < problem.n_var
        trials = np.repeat(X[i:i + 1], 40, axis=0)
        trials[np.arange(20), rng.choice(silent, 20)] ^= True
        trials[20 + np.arange(20), rng.choice(loud, 20)] ^= True
        G = problem.evaluate(trials, return_values_of=["F"])
        np.testing.assert_allclose(G[:20], np.repeat(F[i:i + 1], 20, axis=0), rtol=1e-12, atol=1e-12)
        changed += np.any(np.abs(G[20:] - F[i]) > 1e-12, axis=1).sum()
    assert changed > 0.2 * 20 * len(X)  # most expressed flips do change the model


@pytest.mark.parametrize("consequents, fls_switch", [("evolve", False), ("lsq", True)])
def test_the_mutation_flips_only_expressed_bits_about_flips_times_per_child(consequents, fls_switch):
    problem = _problem(consequents, fls_switch)
    X = np.repeat(_individuals(problem, 4), 50, axis=0)
    expressed = expressed_bits(problem, X)
    Y = ExpressedBitflipMutation(flips=2.0)._do(problem, X, random_state=np.random.default_rng(5))
    no_birth = np.all(born_fls(problem, problem.genes(X), problem.genes(Y)) == problem.genes(Y), axis=1)
    assert no_birth.mean() > 0.5
    flipped = X[no_birth] ^ Y[no_birth]
    assert not np.any(flipped & ~expressed[no_birth])
    assert 1.5 < flipped.sum(axis=1).mean() < 2.5
    again = ExpressedBitflipMutation(flips=2.0)._do(problem, X, random_state=np.random.default_rng(5))
    np.testing.assert_array_equal(Y, again)


def _fls_genes(problem, genes, c):
    return genes.reshape(len(genes), len(problem.layout.candidates), -1)[:, c]


def test_an_fls_switched_on_is_born_on_that_input_at_its_constant():
    problem = _problem()
    tsk = problem.layout.tsk
    X = _individuals(problem, 12)
    genes = problem.genes(X)
    decoded = problem.decode_genes(genes)
    off = ~decoded.fls.mf_on.reshape(len(X), len(problem.layout.candidates), -1).any(axis=2)
    i, c = (int(v[0]) for v in np.nonzero(off))
    switch_on = genes.copy()
    mf = 2  # the first MF of input 2 (flat index 2: input 1 has two MFs)
    _fls_genes(problem, switch_on, c)[i, 3 * mf + 2] = 1.0
    born = born_fls(problem, genes[i:i + 1], switch_on[i:i + 1])
    fls = problem.decode_genes(born).fls[[c]]
    assert fls.mf_on[0, 1].sum() == tsk.n_mfs[1] and fls.mf_on[0].sum() == tsk.n_mfs[1]  # every MF of input 2 only
    np.testing.assert_allclose(np.sort(fls.centres[0, 1, :tsk.n_mfs[1]]), np.linspace(-1, 1, tsk.n_mfs[1]))
    assert np.all(fls.rule_weight[0] == 1) and not np.any(fls.consequents)
    decoded = problem.decode_genes(np.concatenate([genes[i:i + 1], born]))
    predicted = problem.torques(decoded, problem.workspace)
    error = problem.error(predicted.tau, problem.workspace.tau)
    assert error[1] == pytest.approx(error[0], rel=1e-12)  # born at its constant: the error is unchanged
    assert problem._structure(decoded, predicted.used)[0][1] > problem._structure(decoded, predicted.used)[0][0]
    Y = problem.codec.encode(born)
    mutated = ExpressedBitflipMutation(flips=1e-9)._do(problem, problem.codec.encode(switch_on[i:i + 1]),
                                                       random_state=np.random.default_rng(0))
    np.testing.assert_array_equal(mutated, problem.codec.encode(switch_on[i:i + 1]))  # no flip, no birth
    np.testing.assert_array_equal(born_fls(problem, born, born), born)  # an FLS already on is not reborn
    assert Y.shape == (1, problem.n_var)


def test_an_input_switched_on_splits_the_rules_and_leaves_the_fls_output_unchanged():
    problem = _problem()
    genes = problem.genes(_individuals(problem, 12))
    decoded = problem.decode_genes(genes)
    n_c = len(problem.layout.candidates)
    relevant = decoded.fls.input_relevant.reshape(len(genes), n_c, -1)
    used = decoded.fls_on & ~decoded.fls.is_constant.reshape(len(genes), n_c)
    i, c = next((i, c) for i, c in zip(*np.nonzero(used)) if not relevant[i, c, 1])
    grown = genes.copy()
    _fls_genes(problem, grown, c)[i, 3 * 2 + 2] = 1.0  # the first MF of input 2 on
    born = born_fls(problem, genes[i:i + 1], grown[i:i + 1])
    before, after = problem.decode_genes(genes[i:i + 1]).fls[[c]], problem.decode_genes(born).fls[[c]]
    assert after.mf_on[0, 1].all() and after.rule_active.sum() == 2 * before.rule_active.sum()
    x = np.random.default_rng(4).uniform(-1, 1, (50, problem.layout.tsk.n_inputs))
    np.testing.assert_allclose(evaluate(after, x, gradient=False).f, evaluate(before, x, gradient=False).f,
                               rtol=1e-10, atol=1e-12)


def test_lsq_mode_has_no_births():
    problem = _problem("lsq", True)
    genes = problem.genes(_individuals(problem, 6))
    flipped = genes[::-1].copy()
    np.testing.assert_array_equal(born_fls(problem, genes, flipped), flipped)


def test_a_switch_gene_expresses_only_its_sign_bit():
    problem = _problem()
    X = _individuals(problem, 2)
    bits = expressed_bits(problem, X).reshape(2, problem.n_genes, problem.n_bits)
    per_fls = problem.n_genes // len(problem.layout.candidates)
    switches = np.arange(2, 3 * problem.layout.tsk.max_n_mfs, 3)
    genes = (np.arange(len(problem.layout.candidates))[:, None] * per_fls + switches[None, :]).ravel()
    assert bits[:, genes, 0].all() and not bits[:, genes, 1:].any()


def test_the_factory_gives_gray_coded_grey_box_problems_the_problem_s_mutation():
    evolve = _problem()
    assert isinstance(make_algorithm("mpga", evolve, 8).mutation, ExpressedBitflipMutation)
    assert isinstance(make_algorithm("nsga2", evolve, 8).mating.mutation, ExpressedBitflipMutation)
    wrapped = GrayCodedProblem(_problem("lsq", True, "real"), n_bits=6)
    assert isinstance(make_algorithm("mpga", wrapped, 8).mutation, ExpressedBitflipMutation)
    assert isinstance(make_algorithm("mpga", wrapped, 8).initialization.sampling, GridSampling)
    literal = _problem()
    literal.mutation = "bitflip"
    assert not isinstance(make_algorithm("mpga", literal, 8).mutation, ExpressedBitflipMutation)


def test_a_problem_refuses_an_unknown_mutation_and_a_real_problem_the_bit_mutation():
    layout = make_layout()
    with pytest.raises(ValueError, match="mutation must be one of"):
        GreyBoxFuzzyProblem(layout, uniform_data(20), np.zeros(layout.structure.n_unknowns), mutation="gauss")
    with pytest.raises(TypeError, match="Gray-coded grey-box problem"):
        expressed_bits(_problem("lsq", True, "real"), np.zeros((1, 10), bool))
