"""Run an algorithm on a GreyBoxFuzzyProblem and choose the model (section 5)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from pymoo.core.callback import Callback
from pymoo.optimize import minimize
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from gfid_moo.algorithms.factory import make_algorithm
from gfid_moo.coding.gray_problem import GrayCodedProblem
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxModel
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem, relative_rms_percent


def choose_solution(F: np.ndarray, rel_tol: float = 0.05, feasible: np.ndarray | None = None) -> int:
    """The simplest solution (fewest MFs + rules) whose error is within rel_tol of the most precise
    feasible one; ties go to the lower error (the paper: under the required precision, prefer structure)."""
    F = np.asarray(F, dtype=float)
    ok = np.ones(len(F), bool) if feasible is None else np.asarray(feasible, bool)
    if not ok.any():
        raise ValueError("no feasible solution to choose from")
    best = F[ok, 0].min()
    within = ok & (F[:, 0] <= best * (1 + rel_tol) + 1e-12)
    candidates = np.flatnonzero(within)
    order = np.lexsort((F[candidates, 0], F[candidates, 1:].sum(axis=1)))
    return int(candidates[order[0]])


class ArchiveCallback(Callback):
    """Keeps every non-dominated feasible (X, F) evaluated so far, and (n_eval, F of the front) per generation."""

    def __init__(self):
        super().__init__()
        self.X, self.F, self.history = None, None, []

    def notify(self, algorithm):
        pop = algorithm.pop if algorithm.off is None else algorithm.off
        X, F, cv = pop.get("X", "F", "CV")
        feasible = cv[:, 0] <= 0
        X, F = X[feasible], F[feasible]
        if self.F is not None:
            X, F = np.concatenate([self.X, X]), np.concatenate([self.F, F])
        if len(F):
            _, unique = np.unique(F, axis=0, return_index=True)
            X, F = X[unique], F[unique]
            front = NonDominatedSorting().do(F, only_non_dominated_front=True)
            self.X, self.F = X[front], F[front]
        self.history.append((algorithm.evaluator.n_eval, None if self.F is None else self.F.copy()))


@dataclass(frozen=True, eq=False)
class Identification:
    problem: GreyBoxFuzzyProblem
    algorithm: str
    seed: int
    X: np.ndarray  # non-dominated decision vectors (of `problem`)
    F: np.ndarray
    chosen: int
    model: FuzzyGreyBoxModel
    history: list
    n_eval: int
    seconds: float

    def pareto_table(self, test=None) -> pd.DataFrame:
        frame = pd.DataFrame(self.F, columns=["error", "mfs_ratio", "rules_ratio"])
        frame["chosen"] = np.arange(len(frame)) == self.chosen
        if test is not None:
            for i, x in enumerate(self.X):
                err = relative_rms_percent(self.problem.model(x).predict(test), test.tau)
                for j, e in enumerate(err):
                    frame.loc[i, f"test_rel_rms_tau{j + 1}_percent"] = e
        return frame.sort_values("error").reset_index(drop=True)


def identify(problem: GreyBoxFuzzyProblem, algorithm: str = "nsga2", seed: int = 0, n_evals: int = 10_000,
             pop_size: int = 100, rel_tol: float = 0.05, verbose: bool = False, callback=None) -> Identification:
    """Minimise the problem's objectives with `algorithm` for n_evals evaluations and choose the model."""
    run_problem = problem
    if algorithm == "mpga" and problem.vtype is not bool:
        run_problem = GrayCodedProblem(problem, n_bits=problem_bits(problem))
    archive = ArchiveCallback()
    callbacks = [archive] + ([callback] if callback is not None else [])
    start = time.perf_counter()
    result = minimize(run_problem, make_algorithm(algorithm, run_problem, pop_size), ("n_evals", n_evals),
                      seed=seed, verbose=verbose, callback=_Chain(callbacks), copy_algorithm=False)
    seconds = time.perf_counter() - start
    X, F = archive.X, archive.F
    if X is None:
        raise RuntimeError(f"{algorithm} found no feasible solution in {n_evals} evaluations")
    if run_problem is not problem:
        X = run_problem.decode(X)
    chosen = choose_solution(F, rel_tol)
    return Identification(problem, algorithm, seed, X, F, chosen, problem.model(X[chosen]), archive.history,
                          result.algorithm.evaluator.n_eval, seconds)


def problem_bits(problem) -> int:
    return getattr(problem, "n_bits", None) or 12


class _Chain(Callback):
    def __init__(self, callbacks):
        super().__init__()
        self.callbacks = callbacks

    def notify(self, algorithm):
        for callback in self.callbacks:
            callback.notify(algorithm)
