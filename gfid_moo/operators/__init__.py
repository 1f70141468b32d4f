"""GA operators of the paper's GEATbx lineage, one concept per module."""
from .archive import NonDominatedArchive, non_dominated
from .fitness import LinearRanking, linear_ranking
from .migration import Migration
from .ordering import feasibility_order, population_order
from .reinsertion import FitnessReinsertion
from .scalarisation import WeightedSum
from .selection import StochasticUniversalSampling, stochastic_universal_sampling

__all__ = [
    "FitnessReinsertion",
    "LinearRanking",
    "Migration",
    "NonDominatedArchive",
    "StochasticUniversalSampling",
    "WeightedSum",
    "feasibility_order",
    "linear_ranking",
    "non_dominated",
    "population_order",
    "stochastic_universal_sampling",
]
