"""Benchmark of the training-data reduction (section 4 Steps 1-4, section 6): fast vs exact scan.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_reduction.py [--data FILE.npy] [--k 55000] [--k-exact 3000]

Without --data, SCARA-like synthetic blocks (K, 4, 15) are generated from random smooth joint trajectories.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from gfid_moo.identification.design import greedy_d_optimal, log_det_information, random_subset
from gfid_moo.identification.reduction import reduce_training_set


def synthetic_scara_blocks(k=55_000, seed=0, dt_s=0.005, noise=0.02):
    """SCARA-like (RRPR) regressor blocks (k, 4, 15) along random smooth trajectories.

    Columns: qdd terms of D11, D12, D22, D14, D24, D33, D44, the cos/sin q2 coupling term, two products of
    velocities (D112, D214), gravity on joint 3, viscous friction qd_i. Joint 3 velocity is in mm/s and the
    D14 column is scaled by 1e-2, so column RMS values span more than three decades.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(k) * dt_s
    p = 4
    ranges = np.array([2.5, 2.2, 0.1, 3.0])                   # [rad, rad, m, rad]
    q, qd, qdd = (np.zeros((k, p)) for _ in range(3))
    for i in range(p):
        w = 2 * np.pi * rng.uniform(0.02, 0.6, 6)             # [rad/s]
        a = rng.normal(size=6)
        a *= ranges[i] / np.abs(a).sum()
        arg = np.outer(t, w) + rng.uniform(0, 2 * np.pi, 6)
        q[:, i] = np.sin(arg) @ a
        qd[:, i] = (np.cos(arg) * w) @ a
        qdd[:, i] = -(np.sin(arg) * w**2) @ a
    qdd += noise * rng.normal(size=qdd.shape) * qdd.std(axis=0)
    c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
    a = np.zeros((k, p, 15))
    a[:, 0, 0] = qdd[:, 0]
    a[:, 0, 1], a[:, 1, 1] = qdd[:, 1], qdd[:, 0]
    a[:, 1, 2] = qdd[:, 1]
    a[:, 0, 3], a[:, 3, 3] = 1e-2 * qdd[:, 3], 1e-2 * qdd[:, 0]
    a[:, 1, 4], a[:, 3, 4] = qdd[:, 3], qdd[:, 1]
    a[:, 2, 5] = qdd[:, 2]
    a[:, 3, 6] = qdd[:, 3]
    a[:, 0, 7] = 2 * c2 * qdd[:, 0] + c2 * qdd[:, 1] - s2 * (2 * qd[:, 0] * qd[:, 1] + qd[:, 1] ** 2)
    a[:, 1, 7] = c2 * qdd[:, 0] + s2 * qd[:, 0] ** 2
    a[:, 0, 8] = qd[:, 0] * qd[:, 1]
    a[:, 1, 9] = qd[:, 0] * qd[:, 3]
    a[:, 2, 10] = 1.0
    for i in range(p):
        a[:, i, 11 + i] = qd[:, i] * (1e3 if i == 2 else 1.0)
    return a


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", help=".npy file of blocks (K, p, n)")
    ap.add_argument("--k", type=int, default=55_000, help="synthetic blocks for the fast run")
    ap.add_argument("--k-exact", type=int, default=3_000, help="subset size for fast vs exact")
    ap.add_argument("--sn", type=float, default=4.0)
    ap.add_argument("--tol", type=float, default=5e-4)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)

    blocks = np.load(args.data) if args.data else synthetic_scara_blocks(args.k)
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
