"""Throughput of vectorised TSK evaluation against a loop over individuals (same run).

Run from the repo root: PYTHONPATH=. .venv/bin/python benchmarks/bench_tsk.py
"""
from __future__ import annotations

import time

import numpy as np

from gfid_moo.fuzzy import consequent_basis, decode, evaluate, TSKLayout


def best_of(fun, repeat=5, number=3):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fun()
        times.append((time.perf_counter() - t0) / number)
    return min(times)


def case(n_mfs, n_individuals, n_samples, seed=0):
    rng = np.random.default_rng(seed)
    n = len(n_mfs)
    layout = TSKLayout(n_mfs, -np.ones(n), np.ones(n))
    pop = decode(layout, rng.uniform(*layout.gene_bounds(), (n_individuals, layout.n_genes)))
    return pop, rng.uniform(-1, 1, (n_samples, n))


def main():
    print(f"{'layout':>12} {'N':>4} {'K':>6} {'call':>17} {'vector [ms]':>12} {'loop [ms]':>10} "
          f"{'ratio':>6} {'Mevals/s':>9}")
    for n_mfs, n_ind, n_smp in [((3, 3), 100, 60), ((3, 3, 3), 100, 60), ((3, 3, 3, 1), 100, 60),
                                ((3, 3, 3), 1, 20000)]:
        pop, x = case(n_mfs, n_ind, n_smp)
        singles = [pop[i] for i in range(n_ind)]
        for name, fun in [("evaluate", lambda p: evaluate(p, x, gradient=False)),
                          ("evaluate+grad", lambda p: evaluate(p, x)),
                          ("basis+grad", lambda p: consequent_basis(p, x))]:
            t_vec = best_of(lambda: fun(pop))
            t_loop = best_of(lambda: [fun(s) for s in singles], repeat=3, number=1)
            print(f"{str(n_mfs):>12} {n_ind:>4} {n_smp:>6} {name:>17} {1e3 * t_vec:12.3f} "
                  f"{1e3 * t_loop:10.3f} {t_loop / t_vec:6.1f} {n_ind * n_smp / t_vec / 1e6:9.2f}")


if __name__ == "__main__":
    main()
