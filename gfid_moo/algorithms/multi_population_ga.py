"""The paper's GA (section 3, 5): a GEATbx-style regional (multi-population) binary GA."""
from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.initialization import Initialization
from pymoo.core.population import Population
from pymoo.decomposition.weighted_sum import WeightedSum
from pymoo.operators.crossover.pntx import TwoPointCrossover
from pymoo.operators.mutation.bitflip import BitflipMutation
from pymoo.operators.sampling.rnd import BinaryRandomSampling
from pymoo.util.display.column import Column
from pymoo.util.display.output import Output

from gfid_moo.operators.archive import NonDominatedArchive
from gfid_moo.operators.fitness.ranking import LinearRanking
from gfid_moo.operators.migration import Migration
from gfid_moo.operators.ordering import population_order, round_half_up
from gfid_moo.operators.reinsertion import FitnessReinsertion
from gfid_moo.operators.selection.sus import StochasticUniversalSampling
from gfid_moo.errors import UsageError


DEFAULT_SUBPOPULATIONS = 4  # GEATbx default

class MultiPopulationGAOutput(Output):
    """Columns n_gen, n_eval, [cv_min], objval_avg, objval_min, [n_archive]."""

    def __init__(self):
        super().__init__()
        self.cv_min = Column("cv_min")
        self.objval_avg = Column("objval_avg")
        self.objval_min = Column("objval_min")
        self.n_archive = Column("n_archive", width=9)

    def initialize(self, algorithm):
        if algorithm.problem.has_constraints():
            self.columns.append(self.cv_min)
        self.columns += [self.objval_avg, self.objval_min]
        if algorithm.archive is not None:
            self.columns.append(self.n_archive)

    def update(self, algorithm):
        super().update(algorithm)
        objval, cv, feasible = algorithm.pop.get("objval", "CV", "FEAS")
        feasible = feasible[:, 0]
        self.cv_min.set(cv.min())
        self.objval_avg.set(objval[feasible].astype(float).mean() if feasible.any() else None)
        best = algorithm.opt[0]
        self.objval_min.set(best.get("objval") if best.feas else None)
        if algorithm.archive is not None:
            self.n_archive.set(len(algorithm.archive))


class MultiPopulationGA(Algorithm):
    """Regional GA: `n_subpopulations` of `subpopulation_size` individuals evolve apart and
    exchange their best through `migration`.

    Per generation and subpopulation: ObjVal = decomposition(F, weights), stored on each individual
    as "objval" (pymoo's WeightedSum; weights=None weighs every objective 1, with the terms of eq. (10)
    as objectives the paper's ObjVal), a total order (feasible by ObjVal, then infeasible by CV, then
    ObjVal), fitness from that order, `selection` of the parents of round(generation_gap * size)
    offspring (for an odd count one surplus child of the last mating is dropped), `crossover`,
    `mutation` (default: each bit flips with probability 1 / n_var), evaluation, `reinsertion`;
    `migration` after every `migration.interval` generations.

    `opt` is the best individual found in that order. `archive` (pymoo's attribute, also
    `Result.archive`) holds every mutually non-dominated solution evaluated, on F; pass
    `archive=False` to keep none. `pop` is all subpopulations concatenated, each individual
    labelled with its "subpopulation"; `subpops` is the list.
    """

    def __init__(
        self,
        n_subpopulations: int = DEFAULT_SUBPOPULATIONS,
        subpopulation_size: int = 25,
        sampling=BinaryRandomSampling(),
        fitness=LinearRanking(selective_pressure=1.7),
        selection=StochasticUniversalSampling(),
        crossover=TwoPointCrossover(prob=0.8),
        mutation=BitflipMutation(prob=1.0, prob_var=None),
        generation_gap: float = 0.9,
        reinsertion=FitnessReinsertion(rate=1.0, n_elite=1),
        migration=Migration(interval=20, rate=0.2, topology="ring"),
        decomposition=WeightedSum(),
        weights=None,
        archive=True,
        output=MultiPopulationGAOutput(),
        **kwargs,
    ):
        _check_count("n_subpopulations", n_subpopulations, 1)
        _check_count("subpopulation_size", subpopulation_size, 2)
        if not (np.isfinite(generation_gap) and generation_gap > 0):
            raise UsageError(f"generation_gap must be a positive number, got {generation_gap}")
        if weights is not None:
            weights = np.asarray(weights, dtype=float)
            if weights.ndim != 1 or weights.size == 0 or not np.all(np.isfinite(weights)):
                raise UsageError(f"weights must be a non-empty 1-D array of finite numbers, got {weights!r}")
        if archive is True:
            archive = NonDominatedArchive()
        elif archive is False:
            archive = None
        elif archive is not None and not hasattr(archive, "add"):
            raise TypeError(f"archive must be True, False, None or an object with .add(pop), got {archive!r}")
        super().__init__(archive=archive, output=output, **kwargs)

        self.n_subpopulations = int(n_subpopulations)
        self.subpopulation_size = int(subpopulation_size)
        self.sampling = sampling
        self.fitness = fitness
        self.selection = selection
        self.crossover = crossover
        self.mutation = mutation
        self.generation_gap = float(generation_gap)
        self.reinsertion = reinsertion
        self.migration = migration
        self.decomposition = decomposition
        self.weights = weights
        self.initialization = Initialization(sampling)
        self.n_offsprings = max(1, round_half_up(self.generation_gap * self.subpopulation_size))
        self.subpops: list[Population] = []

    @property
    def pop_size(self) -> int:
        return self.n_subpopulations * self.subpopulation_size

    def _setup(self, problem, **kwargs):
        if self.weights is not None and self.weights.size != problem.n_obj:
            raise UsageError(f"weights has {self.weights.size} entries, the problem has n_obj = {problem.n_obj}")
        if isinstance(self.sampling, BinaryRandomSampling) and problem.vtype not in (bool, np.bool_):
            raise UsageError(
                f"sampling=BinaryRandomSampling() needs a binary problem (vtype=bool), got vtype={problem.vtype!r}; "
                "wrap a real-valued problem as GrayCodedProblem(problem, n_bits) or pass operators for its variables"
            )

    def _initialize_infill(self):
        pop = self.initialization.do(self.problem, self.pop_size, algorithm=self, random_state=self.random_state)
        if len(pop) != self.pop_size:
            raise UsageError(
                f"sampling gave {len(pop)} individuals, n_subpopulations * subpopulation_size is {self.pop_size}"
            )
        pop.set("subpopulation", np.repeat(np.arange(self.n_subpopulations), self.subpopulation_size))
        return pop

    def _initialize_advance(self, infills=None, **kwargs):
        self._scalarise(infills)
        labels = _labels(infills)
        self.subpops = [infills[labels == k] for k in range(self.n_subpopulations)]
        self._gather(infills)

    def _infill(self):
        n_matings = -(-self.n_offsprings // self.crossover.n_offsprings)
        offspring = []
        for k, sub in enumerate(self.subpops):
            parents = self.selection.do(
                self.problem,
                sub,
                n_matings,
                n_parents=self.crossover.n_parents,
                fitness=self.fitness.do(sub),
                to_pop=False,
                algorithm=self,
                random_state=self.random_state,
            )
            off = self.crossover(self.problem, sub, parents, algorithm=self, random_state=self.random_state)
            off = self.mutation(self.problem, off[: self.n_offsprings], algorithm=self, random_state=self.random_state)
            off.set("subpopulation", k)
            offspring.extend(off)
        return Population(offspring)

    def _advance(self, infills=None, **kwargs):
        self._scalarise(infills)
        labels = _labels(infills)
        for k in range(self.n_subpopulations):
            self.subpops[k] = self.reinsertion.do(self.subpops[k], infills[labels == k])
        if self.migration is not None and self.migration.is_due(self.n_iter - 1):
            self.subpops = self.migration.do(self.subpops, random_state=self.random_state)
        self._gather(infills)

    def _scalarise(self, pop):
        weights = np.ones(self.problem.n_obj) if self.weights is None else self.weights
        # many_to_one: "auto" would read a single infill's F as one point against many weight vectors
        pop.set("objval", self.decomposition.do(pop.get("F"), weights, _type="many_to_one"))

    def _gather(self, infills):
        for k, sub in enumerate(self.subpops):
            sub.set("subpopulation", k)
        self.pop = Population([ind for sub in self.subpops for ind in sub])
        # pymoo 0.6.2 adds infills to the archive only after display, callback and result();
        # add them now (the archive ignores the repeated add that follows)
        if self.archive is not None:
            self.archive = self.archive.add(infills)

    def _set_optimum(self):
        pop = self.pop if self.opt is None else Population(list(self.opt) + list(self.pop))
        self.opt = pop[population_order(pop)[:1]]


def _labels(infills) -> np.ndarray:
    labels = infills.get("subpopulation")
    if any(label is None for label in labels):
        raise UsageError('tell() needs the individuals ask() returned: each carries its "subpopulation"')
    return labels.astype(int)


def _check_count(name, value, minimum):
    if int(value) != value or value < minimum:
        raise UsageError(f"{name} must be an integer >= {minimum}, got {value}")
