"""Benchmark of the training-data reduction (section 4 Steps 1-4, section 6): fast vs exact scan.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_reduction.py [--data FILE.npy] [--k 55000] [--k-exact 3000]

Without --data, the blocks of the paper's SCARA structure on K default PID samples are used.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from gfid_moo.data.simulation import simulate_pid
from gfid_moo.greybox.regressor import regressor_blocks
from gfid_moo.greybox.structure import load_structure
from gfid_moo.regression.design import greedy_d_optimal, log_det_information, random_subset
from gfid_moo.regression.reduction import DEFAULT_SN, DEFAULT_TOL, reduce_training_set
from gfid_moo.robots import load_robot


def scara_blocks(k, seed=0):
    """Blocks (k, 4, 15) of the paper's SCARA structure on the default PID data."""
    data = simulate_pid(load_robot("scara"), n_samples=k, seed=seed)
    return regressor_blocks(load_structure("scara_paper", 4), data)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help=".npy file of blocks (K, p, n)")
    ap.add_argument("--k", type=int, default=55_000, help="SCARA samples to simulate without --data")
    ap.add_argument("--k-exact", type=int, default=3_000, help="subset size for fast vs exact")
    ap.add_argument("--sn", type=float, default=DEFAULT_SN)
    ap.add_argument("--tol", type=float, default=DEFAULT_TOL)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    blocks = np.load(args.data) if args.data else scara_blocks(args.k)
    k, p, n = blocks.shape
    rms = np.sqrt(np.mean(blocks**2, axis=(0, 1)))
    print(f"blocks: K={k}, p={p}, n={n}; column RMS max/min = {rms.max() / rms.min():.3g}")

    t = time.perf_counter()
    reduce_training_set(blocks[:500], max_blocks=20)
    print(f"first call in this process (loads or compiles the numba kernels): {time.perf_counter() - t:.2f} s")
    for threads in (1, None):
        times, cpu, res = [], [], None
        for _ in range(args.repeat):
            c0 = time.process_time()
            res = reduce_training_set(blocks, sn=args.sn, tol=args.tol, n_threads=threads)
            cpu.append(time.process_time() - c0)
            times.append(res.seconds_)
        label = "1 thread" if threads == 1 else "default threads"
        print(f"fast, K={k}, {label}: {min(times):.2f} s wall, {min(cpu):.2f} s CPU (best of {args.repeat}; "
              f"wall {', '.join(f'{t:.2f}' for t in times)}; load average {os.getloadavg()[0]:.1f})")
    print(f"  blocks selected {res.n_blocks_}, stop {res.stop_reason_!r}, cond scaled {res.cond_:.4f}, "
          f"unscaled {res.cond_unscaled_:.4g}, exact evaluations {res.n_exact_evaluations_} "
          f"({res.n_exact_evaluations_ / max(res.n_blocks_ - 1, 1):.0f} per step)")
    h = res.history_
    first = int(np.argmax((h["rank"] == n) & (h["cond"] < args.sn)))
    print(f"  cond < sn first at {h['n_blocks'][first]} blocks; cond at 10/20 blocks: "
          f"{h['cond'][min(9, len(h) - 1)]:.3f} / {h['cond'][min(19, len(h) - 1)]:.3f}")

    m = min(args.k_exact, k)
    sub = blocks[np.linspace(0, k - 1, m).astype(int)]
    fast = reduce_training_set(sub, sn=args.sn, tol=args.tol, method="fast")
    t = time.perf_counter()
    exact = reduce_training_set(sub, sn=args.sn, tol=args.tol, method="exact")
    t_exact = time.perf_counter() - t
    same = np.array_equal(fast.selected_, exact.selected_)
    print(f"subset K={m}: exact {t_exact:.2f} s, fast {fast.seconds_:.3f} s, ratio {t_exact / fast.seconds_:.0f}x, "
          f"identical selections: {same} ({exact.n_blocks_} blocks, cond {exact.cond_:.4f})")

    size = res.n_blocks_
    t = time.perf_counter()
    dopt = greedy_d_optimal(blocks, size)
    t_d = time.perf_counter() - t
    rng = np.random.default_rng(1)
    rand = [log_det_information(blocks, random_subset(k, size, rng)) for _ in range(20)]
    print(f"baselines with {size} blocks: log det reduction {log_det_information(blocks, res.selected_):.2f}, "
          f"D-optimal {log_det_information(blocks, dopt):.2f} ({t_d:.2f} s), random mean {np.mean(rand):.2f}")


if __name__ == "__main__":
    main()
