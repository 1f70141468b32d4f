"""First-order TSK fuzzy logic systems with Gaussian MFs, MF switches and rule weights (section 3)."""
from .active_rules import ActiveRules, evaluate_active
from .layout import GeneSlices, TSKLayout
from .population import StructureCounts, TSKPopulation, decode, decode_premise, encode, structure_counts
from .tsk import ConsequentBasis, Strengths, TSKOutput, consequent_basis, evaluate, memberships, normalised_strengths

__all__ = [
    "ActiveRules",
    "ConsequentBasis",
    "GeneSlices",
    "Strengths",
    "StructureCounts",
    "TSKLayout",
    "TSKOutput",
    "TSKPopulation",
    "consequent_basis",
    "decode",
    "decode_premise",
    "encode",
    "evaluate",
    "evaluate_active",
    "memberships",
    "normalised_strengths",
    "structure_counts",
]
