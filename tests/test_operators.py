"""GA operators of the paper's GEATbx lineage: SUS, linear ranking, ordering, reinsertion, migration, archive."""
import pickle

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from pymoo.core.population import Population
from pymoo.util.dominator import Dominator

from gfid_moo.operators import (
    FitnessReinsertion,
    LinearRanking,
    Migration,
    NonDominatedArchive,
    StochasticUniversalSampling,
    feasibility_order,
    linear_ranking,
    stochastic_universal_sampling,
)

FAST = settings(max_examples=60, deadline=None)


def population(objval, cv=None, F=None, X=None, tag=None):
    """Individuals with the given ObjVal, constraint violation and optional F, X and a "tag"."""
    objval = np.asarray(objval, dtype=float)
    n = len(objval)
    pop = Population.new(
        X=np.arange(n, dtype=float)[:, None] if X is None else np.asarray(X),
        F=objval[:, None] if F is None else np.asarray(F, dtype=float),
        objval=objval,
    )
    pop.set("CV", np.zeros((n, 1)) if cv is None else np.asarray(cv, dtype=float).reshape(n, 1))
    if tag is not None:
        pop.set("tag", tag)
    return pop


# --- stochastic universal sampling ------------------------------------------------------------


@FAST
@given(
    fitness=st.lists(st.floats(0.0, 100.0), min_size=1, max_size=40).filter(lambda f: sum(f) > 1e-6),
    n_select=st.integers(1, 200),
    seed=st.integers(0, 2**32 - 1),
)
def test_sus_picks_each_individual_its_expected_number_of_times_within_one(fitness, n_select, seed):
    fitness = np.array(fitness)
    picks = stochastic_universal_sampling(fitness, n_select, np.random.default_rng(seed))
    counts = np.bincount(picks, minlength=fitness.size)
    expected = n_select * fitness / fitness.sum()
    assert counts.sum() == n_select
    assert np.all(counts >= np.floor(expected - 1e-9))
    assert np.all(counts <= np.ceil(expected + 1e-9))


def test_sus_never_picks_an_individual_of_zero_fitness():
    fitness = np.array([0.0, 1.0, 0.0, 2.0, 0.0])
    picks = stochastic_universal_sampling(fitness, 1000, np.random.default_rng(0))
    assert set(np.unique(picks)) <= {1, 3}


def test_sus_selection_returns_a_shuffled_parent_matrix_of_the_requested_shape():
    pop = population(np.arange(10.0))
    fitness = LinearRanking().do(pop)
    parents = StochasticUniversalSampling().do(
        None, pop, 6, n_parents=2, fitness=fitness, to_pop=False, random_state=np.random.default_rng(1)
    )
    assert parents.shape == (6, 2)
    assert not np.all(np.diff(parents.ravel()) >= 0)


def test_sus_selection_without_fitness_raises_naming_it():
    with pytest.raises(ValueError, match="fitness"):
        StochasticUniversalSampling().do(None, population([1.0, 2.0]), 1, n_parents=2, random_state=np.random.default_rng())


# --- linear ranking ---------------------------------------------------------------------------


@FAST
@given(n=st.integers(2, 200), selective_pressure=st.floats(1.0, 2.0))
def test_linear_ranking_best_over_mean_fitness_is_the_selective_pressure(n, selective_pressure):
    fitness = linear_ranking(n, selective_pressure)
    assert fitness.max() / fitness.mean() == pytest.approx(selective_pressure, rel=1e-12)
    assert fitness.min() == pytest.approx(2.0 - selective_pressure, abs=1e-12)


def test_linear_ranking_gives_the_lowest_objval_the_highest_fitness():
    pop = population([3.0, -1.0, 7.0, 0.5])
    fitness = LinearRanking(selective_pressure=1.7).do(pop)
    assert np.argsort(-fitness).tolist() == [1, 3, 0, 2]
    assert fitness.max() == pytest.approx(1.7)


def test_linear_ranking_rejects_a_selective_pressure_outside_1_to_2():
    with pytest.raises(ValueError, match="selective_pressure"):
        LinearRanking(selective_pressure=2.5)


# --- constraint handling: the total order -----------------------------------------------------


@FAST
@given(
    objval=st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=30),
    data=st.data(),
)
def test_feasible_individuals_are_always_ordered_before_infeasible_ones(objval, data):
    cv = data.draw(st.lists(st.sampled_from([0.0, 0.0, 0.1, 5.0, 1e3]), min_size=len(objval), max_size=len(objval)))
    order = feasibility_order(objval, cv)
    cv_in_order = np.array(cv)[order]
    feasible_in_order = cv_in_order <= 0
    # all feasible first, then infeasible by increasing violation
    assert np.all(feasible_in_order[:-1] >= feasible_in_order[1:])
    assert np.all(np.diff(cv_in_order[~feasible_in_order]) >= 0)


def test_feasible_individuals_are_ordered_by_objval_and_ties_in_cv_by_objval():
    order = feasibility_order(objval=[5.0, 1.0, 0.0, 2.0, -3.0], cv=[0.0, 0.0, 2.0, 2.0, 9.0])
    assert order.tolist() == [1, 0, 2, 3, 4]


# --- reinsertion ------------------------------------------------------------------------------


def test_reinsertion_keeps_the_elite_even_when_every_offspring_is_inserted():
    parents = population(np.arange(10.0), tag="parent")
    offspring = population(np.full(10, 100.0), tag="child")
    new = FitnessReinsertion(rate=1.0, n_elite=1).do(parents, offspring)
    assert len(new) == 10
    assert 0.0 in new.get("objval")
    assert list(new.get("tag")).count("child") == 9


def test_reinsertion_without_elite_replaces_every_parent():
    parents = population(np.arange(10.0), tag="parent")
    offspring = population(np.full(10, 100.0), tag="child")
    new = FitnessReinsertion(rate=1.0, n_elite=0).do(parents, offspring)
    assert set(new.get("tag")) == {"child"}


def test_reinsertion_puts_the_best_offspring_in_place_of_the_worst_parents():
    parents = population(np.arange(10.0), tag="parent")
    offspring = population(np.array([50.0, -1.0, 20.0, 30.0, 10.0, 40.0]), tag="child")
    new = FitnessReinsertion(rate=0.5).do(parents, offspring)
    assert sorted(new.get("objval")) == [-1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 10.0, 20.0]


# --- migration --------------------------------------------------------------------------------


def subpopulations(n_sub, size):
    """Subpopulation k holds ObjVal 100 k + 0 .. size - 1, each individual tagged k."""
    return [population(100.0 * k + np.arange(size), tag=k) for k in range(n_sub)]


@pytest.mark.parametrize("topology", ["ring", "complete"])
def test_migration_keeps_subpopulation_sizes(topology):
    subpops = subpopulations(4, 25)
    new = Migration(rate=0.2, topology=topology).do(subpops, random_state=np.random.default_rng(0))
    assert [len(sub) for sub in new] == [25] * 4


@pytest.mark.parametrize("topology", ["ring", "complete"])
def test_migration_moves_exactly_the_stated_number_of_individuals_into_each_subpopulation(topology):
    subpops = subpopulations(4, 25)
    new = Migration(rate=0.2, topology=topology).do(subpops, random_state=np.random.default_rng(0))
    for k, sub in enumerate(new):
        tags = np.array(sub.get("tag"))
        assert np.sum(tags != k) == 5
        # the receiver's best 20 stay, its worst 5 are replaced
        np.testing.assert_array_equal(np.sort(sub[tags == k].get("objval")), 100.0 * k + np.arange(20))


def test_ring_migration_sends_the_best_of_each_subpopulation_to_the_next():
    new = Migration(rate=0.2, topology="ring").do(subpopulations(4, 25))
    for k, sub in enumerate(new):
        immigrants = sub[np.array(sub.get("tag")) != k]
        sender = (k - 1) % 4
        assert set(immigrants.get("tag")) == {sender}
        np.testing.assert_array_equal(np.sort(immigrants.get("objval")), 100.0 * sender + np.arange(5))


def test_complete_migration_draws_immigrants_only_from_the_best_of_other_subpopulations():
    new = Migration(rate=0.2, topology="complete").do(subpopulations(4, 25), random_state=np.random.default_rng(3))
    for k, sub in enumerate(new):
        immigrants = sub[np.array(sub.get("tag")) != k]
        assert np.all(immigrants.get("objval") % 100 < 5)


def test_migrants_are_copies_so_senders_keep_their_best():
    subpops = subpopulations(2, 10)
    new = Migration(rate=0.2, topology="ring").do(subpops)
    assert {id(ind) for ind in new[0]}.isdisjoint({id(ind) for ind in new[1]})
    assert 0.0 in new[0].get("objval") and 100.0 in new[1].get("objval")


def test_migration_is_due_every_interval_generations():
    migration = Migration(interval=20)
    assert [g for g in range(0, 65) if migration.is_due(g)] == [20, 40, 60]


@pytest.mark.parametrize(
    "kwargs, name",
    [({"interval": 0}, "interval"), ({"rate": 1.5}, "rate"), ({"topology": "star"}, "topology")],
)
def test_migration_rejects_invalid_settings_naming_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Migration(**kwargs)


# --- archive ----------------------------------------------------------------------------------


@FAST
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 60), n_obj=st.integers(1, 3))
def test_archive_keeps_exactly_the_mutually_non_dominated_solutions(seed, n, n_obj):
    rng = np.random.default_rng(seed)
    F = rng.integers(0, 6, size=(n, n_obj)).astype(float)
    pop = population(np.zeros(n), F=F, X=rng.random((n, 2)))
    archive = NonDominatedArchive()
    for part in np.array_split(np.arange(n), 3):
        archive = archive.add(pop[part])
    kept = archive.get("F")
    dominated = [any(Dominator.get_relation(g, f) == 1 for g in F) for f in F]
    assert len(archive) == n - sum(dominated)
    for f in kept:
        assert not any(Dominator.get_relation(g, f) == 1 for g in kept)


def test_archive_drops_infeasible_solutions_once_a_feasible_one_is_found():
    infeasible = population([0.0, 1.0], F=[[0.0], [1.0]], cv=[1.0, 2.0], X=[[0.0], [1.0]])
    feasible = population([9.0], F=[[9.0]], X=[[2.0]])
    archive = NonDominatedArchive().add(infeasible)
    assert archive.get("CV")[:, 0].tolist() == [1.0]
    archive = archive.add(feasible)
    assert archive.get("F")[:, 0].tolist() == [9.0]


def test_the_archive_keeps_every_non_dominated_solution_however_many():
    n = 450  # pymoo's MultiObjectiveArchive truncates to 100 beyond 200
    archive = NonDominatedArchive().add(population(np.zeros(n), F=np.column_stack([np.arange(n), n - np.arange(n)])))
    assert len(archive) == n


def test_a_pickled_archive_keeps_its_settings_and_takes_more_solutions():
    pop = population(np.zeros(3), F=[[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]])
    archive = pickle.loads(pickle.dumps(NonDominatedArchive().add(pop[:1])))
    assert archive.max_size is None and len(archive.add(pop[1:])) == 2


def test_adding_the_same_solutions_twice_leaves_the_archive_unchanged():
    pop = population(np.zeros(3), F=[[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]])
    archive = NonDominatedArchive().add(pop)
    again = archive.add(pop)
    assert len(again) == 2 and {id(i) for i in again} == {id(i) for i in archive}


def test_equal_x_elimination_finds_the_duplicates_of_pymoos_default_test():
    from pymoo.core.duplicate import DefaultDuplicateElimination
    from pymoo.core.population import Population

    from gfid_moo.operators.duplicates import EqualXElimination

    rng = np.random.default_rng(3)
    X = rng.random((40, 6))
    X[[5, 17, 30]] = X[2]  # copies of an earlier row
    X[33] = X[38]  # a copy of a later row: the first is kept
    X[8, 0], X[9] = 0.0, X[8]
    X[9, 0] = -0.0  # equal X at distance 0
    pop, other = Population.new(X=X[:30]), Population.new(X=np.vstack([X[30:], X[12]]))
    for args in ((pop,), (pop, other)):
        default = DefaultDuplicateElimination().do(*args, return_indices=True)[1]
        hashed = EqualXElimination().do(*args, return_indices=True)[1]
        assert hashed == default and len(default) < len(args[0])


@pytest.mark.parametrize("n_offsprings", [2, 1])
def test_sbx_gives_pymoos_offspring_to_the_bit(n_offsprings):
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX as PymooSBX

    from gfid_moo.operators.crossover import SBX

    xl, xu = np.array([0.0, -1.0, 2.0, 0.0, -5.0, 0.0]), np.array([1.0, 1.0, 2.0, 10.0, 5.0, 1e-9])
    problem = Problem(n_var=6, xl=xl, xu=xu)
    rng = np.random.default_rng(7)
    X = xl + rng.random((2, 300, 6)) * (xu - xl)
    X[1, :40] = X[0, :40]  # identical parents
    X[0, 40:80, 0], X[1, 40:60, 3] = 0.0, 10.0  # parents on a bound
    for eta in (15, 3.0):
        ours = SBX(eta=eta, prob=0.9, n_offsprings=n_offsprings)._do(
            problem, X.copy(), random_state=np.random.default_rng(11))
        theirs = PymooSBX(eta=eta, prob=0.9, n_offsprings=n_offsprings)._do(
            problem, X.copy(), random_state=np.random.default_rng(11))
        assert ours.shape == theirs.shape and ours.tobytes() == theirs.tobytes()


def test_rank_and_crowding_survival_keeps_pymoos_survivors_in_order():
    from pymoo.core.evaluator import Evaluator
    from pymoo.core.problem import Problem
    from pymoo.operators.survival.rank_and_crowding import RankAndCrowding

    from gfid_moo.operators.survival import RankAndCrowdingSurvival

    class Constrained(Problem):
        def __init__(self):
            super().__init__(n_var=3, n_obj=3, n_ieq_constr=1, xl=0.0, xu=1.0)

        def _evaluate(self, X, out, *args, **kwargs):
            out["F"] = np.round(X * 4) / 4  # ties in rank and crowding
            out["G"] = np.round(X[:, :1] - 0.6, 1)  # ties in the violation

    problem = Constrained()
    rng = np.random.default_rng(5)
    for n, n_survive in ((200, 100), (60, 50), (30, 25)):
        pop = Evaluator().eval(problem, Population.new(X=rng.random((n, 3))))
        ours = RankAndCrowdingSurvival().do(problem, pop, n_survive=n_survive, random_state=np.random.default_rng(2))
        theirs = RankAndCrowding().do(problem, pop, n_survive=n_survive, random_state=np.random.default_rng(2))
        assert [id(i) for i in ours] == [id(i) for i in theirs]
        assert sum(not i.feas for i in ours) > 0 or n_survive == 100


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_sbx_gives_pymoos_offspring_to_the_bit_on_a_long_chromosome(seed):
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX as PymooSBX

    from gfid_moo.operators.crossover import SBX

    rng = np.random.default_rng(seed)
    xl = rng.uniform(-2.0, 0.0, 1424)
    xu = xl + rng.uniform(0.0, 3.0, 1424) * (rng.random(1424) < 0.95)  # some fixed variables
    problem = Problem(n_var=1424, xl=xl, xu=xu)
    X = xl + rng.random((2, 50, 1424)) * (xu - xl)
    X[1, :, :300] = X[0, :, :300]  # equal genes
    ours = SBX(eta=15, prob=0.9)._do(problem, X.copy(), random_state=np.random.default_rng(seed + 10))
    theirs = PymooSBX(eta=15, prob=0.9)._do(problem, X.copy(), random_state=np.random.default_rng(seed + 10))
    assert ours.tobytes() == theirs.tobytes()
