"""A real-valued pymoo problem seen as a binary one through Gray coding (section 3)."""
from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem

from gfid_moo.coding.gray import GrayCodec
from gfid_moo.errors import UsageError


def unwrapped(problem: Problem) -> Problem:
    """The real-valued problem behind a GrayCodedProblem; any other problem itself."""
    return problem.problem if isinstance(problem, GrayCodedProblem) else problem


class GrayCodedProblem(Problem):
    """`problem` with every variable in [xl, xu] coded on `n_bits` Gray-coded bits (vtype=bool).

    X of this problem are bit strings; `decode(X)` gives the real variables of `problem`,
    which sit on a grid of quantum (xu - xl) / (2**n_bits - 1).
    """

    def __init__(self, problem: Problem, n_bits: int):
        if not isinstance(problem, Problem):
            raise TypeError(f"problem must be a pymoo Problem, got {type(problem).__name__}")
        if not problem.has_bounds() or isinstance(problem.xl, dict):
            raise UsageError("problem must have array bounds xl and xu to be Gray coded")
        self.problem = problem
        self.codec = GrayCodec(problem.xl, problem.xu, n_bits)
        super().__init__(
            n_var=self.codec.n_var,
            n_obj=problem.n_obj,
            n_ieq_constr=problem.n_ieq_constr,
            n_eq_constr=problem.n_eq_constr,
            xl=0,
            xu=1,
            vtype=bool,
            requires_kwargs=problem.requires_kwargs,
        )

    @property
    def n_bits(self) -> int:
        return self.codec.n_bits

    @property
    def quantum(self) -> np.ndarray:
        """Grid spacing of each real variable."""
        return (self.codec.upper - self.codec.lower) / self.codec.levels

    def decode(self, X) -> np.ndarray:
        """Bits (..., n_var) -> real variables (..., problem.n_var)."""
        return self.codec.decode(X)

    def encode(self, values) -> np.ndarray:
        """Real variables -> bits of the nearest grid point."""
        return self.codec.encode(values)

    def _evaluate(self, x, out, *args, **kwargs):
        values = self.problem.evaluate(
            self.decode(x), *args, return_values_of=list(out), return_as_dictionary=True, **kwargs
        )
        out.update(values)

    def _calc_pareto_front(self, *args, **kwargs):
        return self.problem.pareto_front(*args, **kwargs)

    def _calc_pareto_set(self, *args, **kwargs):
        ps = self.problem.pareto_set(*args, **kwargs)
        return None if ps is None else self.encode(ps)

    def name(self):
        return f"GrayCoded({self.problem.name()}, n_bits={self.n_bits})"
