"""gfid_moo: grey-box identification of robot dynamics with fuzzy logic systems and pymoo.

Nemes & Lantos, GA-based optimisation of fuzzy logic systems for dynamic modelling of robots.
"""
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem
from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.pipeline import BuiltProblem, build_problem, load_problem

__all__ = ["BuiltProblem", "GreyBoxFuzzyProblem", "ProblemDefinition", "build_problem", "load_problem"]
__version__ = "0.1.0"
