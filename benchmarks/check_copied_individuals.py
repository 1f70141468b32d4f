"""Do two copies of one decision vector in a population get bit-identical objectives? On the default SCARA
(problems/scara.toml): 100 grid individuals (GridSampling) with 2 % of their genes perturbed, rows 0, 5, 10 and 20
copied to rows 60, 90, 30 and 99 (other evaluation chunks), one evaluation of the population.

    PYTHONPATH=. python benchmarks/check_copied_individuals.py

Prints each pair's objectives and whether they are equal (exact ties matter to pymoo's non-dominated sorting
and crowding, and to the archive's one member per objective vector).
"""
from __future__ import annotations

import numpy as np

from gfid_moo.operators.sampling import GridSampling
from gfid_moo.problems.pipeline import load_problem

PAIRS = [(0, 60), (5, 90), (10, 30), (20, 99)]


def main() -> None:
    problem = load_problem("problems/scara.toml").problem
    rng = np.random.default_rng(0)
    X = np.asarray(GridSampling()._do(problem, 100, random_state=rng), float)
    perturbed = (rng.random(X.shape) < 0.02) * rng.standard_normal(X.shape) * 0.3 * (problem.xu - problem.xl)
    X = np.clip(X + perturbed, problem.xl, problem.xu)
    for a, b in PAIRS:
        X[b] = X[a]
    F = problem.evaluate(X, return_values_of=["F"])
    for a, b in PAIRS:
        same = np.array_equal(F[a], F[b])
        print(f"rows {a:3d} and {b:3d}: error objective {F[a, 0]:.12g} and {F[b, 0]:.12g}: "
              + ("equal" if same else f"differ by {abs(F[a, 0] - F[b, 0]):.3g}"))


if __name__ == "__main__":
    main()
