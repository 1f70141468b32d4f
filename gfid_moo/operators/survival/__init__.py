from .rank_and_crowding import RankAndCrowdingSurvival

__all__ = ["RankAndCrowdingSurvival"]
