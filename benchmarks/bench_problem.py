"""Objective evaluations per second of GreyBoxFuzzyProblem, vectorised against a loop, and NSGA-II wall time.

    .venv/bin/python benchmarks/bench_problem.py [--pop 100] [--repeats 5] [--evals 10000]
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
from pymoo.optimize import minimize
from threadpoolctl import threadpool_limits

from gfid_moo.algorithms.factory import make_algorithm
from gfid_moo.search.identify import identify
from gfid_moo.search.settings import SearchSettings
from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.pipeline import build_problem

ROOT = Path(__file__).resolve().parents[1]


def random_population(problem, size: int, rng) -> np.ndarray:
    if problem.vtype is bool:
        return rng.random((size, problem.n_var)) < 0.5
    return rng.uniform(problem.xl, problem.xu, (size, problem.n_var))


def evaluations_per_second(problem, X, repeats: int) -> tuple[float, float, bool]:
    start = time.perf_counter()
    for _ in range(repeats):
        together = problem.evaluate(X, return_as_dictionary=True)["F"]
    vectorised = repeats * len(X) / (time.perf_counter() - start)
    start = time.perf_counter()
    alone = np.vstack([problem.evaluate(X[i:i + 1], return_as_dictionary=True)["F"] for i in range(len(X))])
    looped = len(X) / (time.perf_counter() - start)
    return vectorised, looped, bool(np.allclose(together, alone, rtol=1e-9, atol=1e-12))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--pop", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--evals", type=int, default=10_000)
    args = parser.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, python {platform.python_version()}")
    rng = np.random.default_rng(0)
    with threadpool_limits(1):
        for name in ("scara.toml", "scara_paper.toml"):
            start = time.perf_counter()
            built = build_problem(ProblemDefinition.from_toml(ROOT / "problems" / name))
            problem = built.problem
            print(f"\n{name}: built in {time.perf_counter() - start:.1f} s, {problem.consequents} consequents, "
                  f"{problem.encoding} encoding, {problem.n_var} variables, "
                  f"training on {built.training.n_samples} of {built.data.n_samples} samples")
            evolved = minimize(problem, make_algorithm("nsga2", problem, args.pop), ("n_evals", 3000), seed=1).pop
            for what, X in (("random", random_population(problem, args.pop, rng)),
                            ("evolved (NSGA-II after 3000 evaluations)", evolved.get("X"))):
                vectorised, looped, same = evaluations_per_second(problem, X, args.repeats)
                print(f"  evaluations/s, {what} population of {len(X)}: vectorised {vectorised:,.0f}, "
                      f"per-individual loop {looped:,.0f}, ratio {vectorised / looped:.1f}x, identical: {same}")
            result = identify(problem, SearchSettings(n_evals=args.evals, pop_size=args.pop))
            print(f"  NSGA-II, {result.n_eval} evaluations: {result.seconds:.1f} s wall, "
                  f"front of {len(result.F)}, chosen F = {np.round(result.F[result.chosen], 4).tolist()}")


if __name__ == "__main__":
    main()
