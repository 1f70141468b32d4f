"""Algorithms by name, with operators that fit the problem's encoding."""
from __future__ import annotations

from pymoo.operators.crossover.pntx import TwoPointCrossover
from pymoo.operators.mutation.bitflip import BitflipMutation
from pymoo.operators.sampling.rnd import BinaryRandomSampling

from gfid_moo.algorithms.multi_population_ga import DEFAULT_SUBPOPULATIONS, MultiPopulationGA
from gfid_moo.coding.gray_problem import unwrapped
from gfid_moo.operators.crossover import SBX
from gfid_moo.operators.duplicates import EqualXElimination
from gfid_moo.operators.mutation import ExpressedBitflipMutation
from gfid_moo.operators.sampling import GridSampling
from gfid_moo.operators.survival import RankAndCrowdingSurvival
from gfid_moo.errors import UsageError

ALGORITHMS = ("mpga", "nsga2", "smsemoa", "agemoea2")


def _pymoo_moea(name: str):
    """Imported on use: AGE-MOEA2 pulls in numba (a few seconds of start-up)."""
    if name == "nsga2":
        from pymoo.algorithms.moo.nsga2 import NSGA2
        return NSGA2
    if name == "smsemoa":
        from pymoo.algorithms.moo.sms import SMSEMOA
        return SMSEMOA
    from pymoo.algorithms.moo.age2 import AGEMOEA2
    return AGEMOEA2


def is_binary(problem) -> bool:
    return problem.vtype is bool


def bit_mutation(problem):
    """The bit flips of a binary problem: the grey-box problem's `mutation` setting ("expressed": only bits that
    change the model, `ExpressedBitflipMutation`), else every bit at 1 / n_var (the paper)."""
    if getattr(unwrapped(problem), "mutation", "bitflip") == "expressed":
        return ExpressedBitflipMutation()
    return BitflipMutation(prob=1.0, prob_var=None)


def make_algorithm(name: str, problem, pop_size: int = 100, n_subpopulations: int = DEFAULT_SUBPOPULATIONS):
    """pymoo's MOEAs get binary operators on Gray-coded problems (two-point crossover 0.8, `bit_mutation`, the
    paper's choice) and their own real-valued defaults otherwise (SBX as `gfid_moo.operators.crossover.SBX`);
    every algorithm starts grey-box problems from `GridSampling` (FLSs starting at their constants: section 5
    evolves FLSs and constants together); mpga is the paper's GA (binary only: wrap real problems with GrayCodedProblem)."""
    if name not in ALGORITHMS:
        raise UsageError(f"algorithm must be one of {ALGORITHMS}, got {name!r}")
    grey_box = hasattr(unwrapped(problem), "layout")
    if name == "mpga":
        if not is_binary(problem):
            raise UsageError("mpga evolves bit strings: use a binary encoding or wrap the problem in GrayCodedProblem")
        if pop_size % n_subpopulations:
            raise UsageError(f"pop_size {pop_size} must be a multiple of n_subpopulations {n_subpopulations}")
        sampling = GridSampling() if grey_box else BinaryRandomSampling()
        return MultiPopulationGA(n_subpopulations=n_subpopulations, subpopulation_size=pop_size // n_subpopulations,
                                 sampling=sampling, mutation=bit_mutation(problem))
    operators = dict(crossover=SBX(eta=15, prob=0.9))  # the three MOEAs' default SBX, faster, same offspring
    if grey_box and not is_binary(problem):
        operators["sampling"] = GridSampling()
    if is_binary(problem):
        operators = dict(sampling=GridSampling() if grey_box else BinaryRandomSampling(),
                         crossover=TwoPointCrossover(prob=0.8), mutation=bit_mutation(problem))
    if name == "nsga2":
        operators["survival"] = RankAndCrowdingSurvival()  # pymoo's default, the same survivors, faster
    return _pymoo_moea(name)(pop_size=pop_size, eliminate_duplicates=EqualXElimination(), **operators)
