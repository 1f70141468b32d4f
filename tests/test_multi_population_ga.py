"""MultiPopulationGA, the paper's GA as a pymoo algorithm, and GrayCodedProblem (sections 3, 5)."""
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pymoo.core.callback import Callback
from pymoo.core.problem import Problem
from pymoo.optimize import minimize
from pymoo.problems import get_problem
from pymoo.problems.single.knapsack import create_random_knapsack_problem
from pymoo.util.dominator import Dominator

from gfid_moo.algorithms import MultiPopulationGA
from gfid_moo.coding.gray_problem import GrayCodedProblem
from gfid_moo.operators import Migration


class OneMax(Problem):
    def __init__(self, n_var=30):
        super().__init__(n_var=n_var, n_obj=1, xl=0, xu=1, vtype=bool)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = -np.sum(x, axis=1)


def knapsack_optimum(problem) -> float:
    """Largest profit within capacity (dynamic programming over integer weights)."""
    best = np.zeros(problem.C + 1)
    for w, p in zip(problem.W, problem.P):
        if w <= problem.C:
            best[w:] = np.maximum(best[w:], best[:-w] + p)
    return best[-1]


def small_ga(**kwargs):
    return MultiPopulationGA(**{"n_subpopulations": 4, "subpopulation_size": 20, **kwargs})


def run_state(res):
    """Everything a run produced that a reproduction must match bit for bit."""
    return (
        res.algorithm.evaluator.n_eval,
        res.algorithm.pop.get("X").tobytes(),
        res.algorithm.pop.get("F").tobytes(),
        res.archive.get("X").tobytes(),
        res.X.tobytes(),
    )


# --- optimisation -----------------------------------------------------------------------------


def test_finds_the_optimum_of_onemax():
    res = minimize(OneMax(30), small_ga(migration=Migration(interval=10)), ("n_gen", 60), seed=1)
    assert res.F[0] == -30


def test_finds_the_optimum_of_a_constrained_knapsack():
    problem = create_random_knapsack_problem(30)
    res = minimize(problem, MultiPopulationGA(), ("n_gen", 80), seed=1)
    assert res.CV[0] <= 0
    assert -res.F[0] == knapsack_optimum(problem)


def test_minimises_a_real_valued_problem_through_gray_coding():
    problem = GrayCodedProblem(get_problem("sphere", n_var=3), n_bits=12)  # sum (x - 0.5)^2 on [0, 1]^3
    res = minimize(problem, small_ga(), ("n_gen", 60), seed=2)
    assert res.F[0] < 1e-2
    assert np.all(np.abs(problem.decode(res.X) - 0.5) < 0.1)


def test_infeasible_solutions_are_never_preferred_over_feasible_ones():
    class CheckOrder(Callback):
        def notify(self, algorithm):
            for sub in algorithm.subpops:
                fitness, feasible = algorithm.fitness.do(sub), sub.get("FEAS")[:, 0]
                if feasible.any() and (~feasible).any():
                    assert fitness[feasible].min() > fitness[~feasible].max()
            self.data.setdefault("feasible_seen", []).append(bool(algorithm.pop.get("FEAS").any()))
            if algorithm.pop.get("FEAS").any():
                assert algorithm.opt[0].feas

    callback = CheckOrder()
    minimize(create_random_knapsack_problem(30), small_ga(), ("n_gen", 15), seed=4, callback=callback)
    # the random start is infeasible, so both situations were checked
    assert not callback.data["feasible_seen"][0] and callback.data["feasible_seen"][-1]


def test_subpopulation_sizes_stay_constant_through_migrations():
    class Sizes(Callback):
        def notify(self, algorithm):
            self.data.setdefault("sizes", []).append([len(sub) for sub in algorithm.subpops])

    callback = Sizes()
    ga = small_ga(migration=Migration(interval=2, rate=0.3, topology="complete"))
    minimize(OneMax(20), ga, ("n_gen", 9), seed=0, callback=callback)
    assert callback.data["sizes"] == [[20] * 4] * 9


# --- reproducibility and checkpoints ----------------------------------------------------------


def test_same_seed_reproduces_a_run_exactly():
    problem = create_random_knapsack_problem(30)
    a = minimize(problem, small_ga(migration=Migration(interval=3, topology="complete")), ("n_gen", 12), seed=7)
    b = minimize(problem, small_ga(migration=Migration(interval=3, topology="complete")), ("n_gen", 12), seed=7)
    assert run_state(a) == run_state(b)


def test_different_seeds_give_different_runs():
    problem = create_random_knapsack_problem(30)
    a = minimize(problem, small_ga(), ("n_gen", 5), seed=7)
    b = minimize(problem, small_ga(), ("n_gen", 5), seed=8)
    assert a.algorithm.pop.get("X").tobytes() != b.algorithm.pop.get("X").tobytes()


@pytest.mark.parametrize("n_before", [0, 7])
def test_pickled_algorithm_resumes_to_the_same_result_as_an_uninterrupted_run(n_before):
    problem = create_random_knapsack_problem(30)
    uninterrupted = minimize(problem, small_ga(migration=Migration(interval=5)), ("n_gen", 16), seed=3)

    algorithm = small_ga(migration=Migration(interval=5))
    algorithm.setup(problem, termination=("n_gen", 16), seed=3)
    for _ in range(n_before):
        algorithm.next()
    resumed = pickle.loads(pickle.dumps(algorithm))
    res = minimize(problem, resumed, copy_algorithm=False)
    assert run_state(res) == run_state(uninterrupted)


def test_ask_and_tell_gives_the_same_run_as_minimize():
    problem = OneMax(25)
    reference = minimize(problem, small_ga(), ("n_gen", 10), seed=5)

    algorithm = small_ga()
    algorithm.setup(problem, termination=("n_gen", 10), seed=5)
    while algorithm.has_next():
        pop = algorithm.ask()
        algorithm.evaluator.eval(problem, pop)
        algorithm.tell(infills=pop)
    res = algorithm.result()
    res.algorithm = algorithm
    assert run_state(res) == run_state(reference)


def test_tell_rejects_individuals_that_ask_did_not_return():
    from pymoo.core.population import Population

    problem = OneMax(10)
    algorithm = small_ga()
    algorithm.setup(problem, termination=("n_gen", 3), seed=0)
    pop = Population.new(X=np.ones((80, 10), dtype=bool))
    algorithm.evaluator.eval(problem, pop)
    with pytest.raises(ValueError, match="subpopulation"):
        algorithm.tell(infills=pop)


# --- multi-objective problems and the archive -------------------------------------------------


def test_two_objective_problem_gives_a_mutually_non_dominated_archive():
    problem = GrayCodedProblem(get_problem("zdt1", n_var=5), n_bits=10)
    res = minimize(problem, small_ga(), ("n_gen", 30), seed=1)
    F = res.archive.get("F")
    assert F.shape[1] == 2 and len(F) > 5
    for f in F:
        assert not any(Dominator.get_relation(g, f) == 1 for g in F)


def test_opt_is_the_archived_solution_with_the_lowest_weighted_sum():
    problem = GrayCodedProblem(get_problem("zdt1", n_var=5), n_bits=10)
    res = minimize(problem, small_ga(), ("n_gen", 20), seed=1)
    assert res.F.shape == (1, 2)
    assert res.F.sum() == pytest.approx(res.archive.get("F").sum(axis=1).min())


def test_objval_is_the_weighted_sum_of_the_objectives_with_unit_weights_by_default():
    problem = GrayCodedProblem(get_problem("zdt1", n_var=5), n_bits=10)
    for weights, expected in ((None, [1.0, 1.0]), ([2.0, 0.5], [2.0, 0.5])):
        res = minimize(problem, small_ga(weights=weights), ("n_gen", 2), seed=1)
        F, objval = res.algorithm.pop.get("F", "objval")
        np.testing.assert_allclose(objval.astype(float), F @ expected)


def test_weights_that_do_not_match_the_objectives_are_refused():
    problem = GrayCodedProblem(get_problem("zdt1", n_var=5), n_bits=10)
    with pytest.raises(ValueError, match="n_obj = 2"):
        minimize(problem, small_ga(weights=[1.0, 1.0, 1.0]), ("n_gen", 2), seed=0)


def test_archive_false_keeps_no_archive():
    res = minimize(OneMax(10), small_ga(archive=False), ("n_gen", 3), seed=0)
    assert res.archive is None


# --- Gray coding ------------------------------------------------------------------------------


@settings(max_examples=40, deadline=None)
@given(
    n_bits=st.integers(1, 20),
    seed=st.integers(0, 2**32 - 1),
)
def test_gray_coded_problem_decodes_to_within_one_quantum(n_bits, seed):
    rng = np.random.default_rng(seed)
    inner = get_problem("zdt1", n_var=4)
    inner.xl, inner.xu = rng.uniform(-5, 0, 4), rng.uniform(0.1, 5, 4)
    problem = GrayCodedProblem(inner, n_bits)
    values = rng.uniform(inner.xl, inner.xu, size=(6, 4))
    bits = problem.encode(values)
    assert bits.shape == (6, 4 * n_bits) and bits.dtype == bool
    assert np.all(np.abs(problem.decode(bits) - values) <= problem.quantum * (1 + 1e-9))


def test_gray_coded_problem_evaluates_the_wrapped_problem_at_the_decoded_point():
    inner = create_random_knapsack_problem(6)
    inner.xl, inner.xu = np.zeros(6), np.full(6, 3.0)
    problem = GrayCodedProblem(inner, n_bits=4)
    bits = np.random.default_rng(0).random((5, problem.n_var)) < 0.5
    F, G = problem.evaluate(bits, return_values_of=["F", "G"])
    F0, G0 = inner.evaluate(problem.decode(bits), return_values_of=["F", "G"])
    np.testing.assert_array_equal(F, F0)
    np.testing.assert_array_equal(G, G0)
    assert (problem.n_var, problem.vtype, problem.n_ieq_constr) == (24, bool, 1)


# --- settings and progress --------------------------------------------------------------------


def test_binary_defaults_reject_a_real_valued_problem_and_point_to_gray_coding():
    with pytest.raises(ValueError, match="GrayCodedProblem"):
        minimize(get_problem("zdt1"), small_ga(), ("n_gen", 2), seed=0)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"n_subpopulations": 0}, "n_subpopulations"),
        ({"subpopulation_size": 1}, "subpopulation_size"),
        ({"generation_gap": 0.0}, "generation_gap"),
        ({"weights": [1.0, np.nan]}, "weights"),
    ],
)
def test_invalid_settings_raise_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MultiPopulationGA(**kwargs)


def test_verbose_prints_generation_evaluations_objval_and_archive_size(capsys):
    minimize(create_random_knapsack_problem(30), small_ga(), ("n_gen", 3), seed=0, verbose=True)
    lines = capsys.readouterr().out.splitlines()
    header = lines[1].split("|")
    assert [h.strip() for h in header] == ["n_gen", "n_eval", "cv_min", "objval_avg", "objval_min", "n_archive"]
    assert lines[-1].split("|")[1].strip() == str(80 + 2 * 4 * 18)
