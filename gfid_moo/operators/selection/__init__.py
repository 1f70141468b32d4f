"""Parent selection."""
from .sus import StochasticUniversalSampling, stochastic_universal_sampling

__all__ = ["StochasticUniversalSampling", "stochastic_universal_sampling"]
