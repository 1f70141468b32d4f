"""Optimisation algorithms (pymoo Algorithm subclasses)."""
from .multi_population_ga import MultiPopulationGA, MultiPopulationGAOutput

__all__ = ["MultiPopulationGA", "MultiPopulationGAOutput"]
