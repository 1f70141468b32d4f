"""GA operators of the paper's GEATbx lineage, one concept per module."""
from .archive import NonDominatedArchive
from .fitness import LinearRanking, linear_ranking
from .migration import Migration
from .ordering import feasibility_order, population_order
from .reinsertion import FitnessReinsertion
from .selection import StochasticUniversalSampling, stochastic_universal_sampling

__all__ = [
    "FitnessReinsertion",
    "LinearRanking",
    "Migration",
    "NonDominatedArchive",
    "StochasticUniversalSampling",
    "feasibility_order",
    "linear_ranking",
    "population_order",
    "stochastic_universal_sampling",
]
