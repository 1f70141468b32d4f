"""Fitness assignment (higher is better) from a population's order."""
from .ranking import LinearRanking, linear_ranking

__all__ = ["LinearRanking", "linear_ranking"]
