"""gfid_moo: grey-box identification of robot dynamics with fuzzy logic systems and pymoo.

Nemes & Lantos, GA-based optimisation of fuzzy logic systems for dynamic modelling of robots.
"""
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem
from gfid_moo.problems.definition import ProblemDefinition, load_problem

__all__ = ["GreyBoxFuzzyProblem", "ProblemDefinition", "load_problem"]
__version__ = "0.1.0"
