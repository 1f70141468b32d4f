"""The experiment planner's figures: `gfid-moo excite` time, and 20 s of plan against 20 s and 60 s of random path.

    python benchmarks/bench_excitation.py [--robots ur5 panda] [--seeds 10] [--evals 12000]

Per robot: `gfid-moo excite --urdf ROBOT --duration 20 --seed 0 --friction viscous` (timed, in this process: the
plan is informative for the fit it is tested with), then for seeds
0..S-1 the PID of `simulate` tracks the plan (as `simulate --path`, 4,000 samples at 5 ms) and `simulate`'s own
random paths of 20 s and 60 s (seed S: path and noise), each fitted as `baseline --friction viscous` and tested
on `simulate --test-path --seed 9` (10,000 samples). Prints the mean test error over joints (mean, median and
sd over the seeds) and per joint.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--evals", type=int, default=None)
    args = parser.parse_args(argv)
    from threadpoolctl import threadpool_limits

    from gfid_moo.cli import main as gfid_moo
    from gfid_moo.data.files import read_joint_data
    from gfid_moo.data.path_file import path_from_data
    from gfid_moo.data.simulation import random_test_path, simulate_pid
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.regression.least_squares import fit_constants
    from gfid_moo.problems.greybox_fuzzy import joint_errors
    from gfid_moo.robots import load_robot

    with tempfile.TemporaryDirectory() as folder, threadpool_limits(1):
        for name in args.robots:
            out = Path(folder) / f"{name}.csv"
            budget = [] if args.evals is None else ["--evals", str(args.evals)]
            start = time.perf_counter()
            gfid_moo(["excite", "--urdf", name, "--duration", "20", "--seed", "0", "--friction", "viscous",
                      "--quiet", "--out", str(out), *budget])
            print(f"{name}: excite --duration 20 --seed 0 --friction viscous took "
                  f"{time.perf_counter() - start:.1f} s", flush=True)
            robot = load_robot(name)
            planned = path_from_data(read_joint_data(out, require_torque=False), robot)
            test = random_test_path(robot, n_samples=10_000, seed=9)
            structure = load_structure("rigid_body", robot.n_joints, name, ("viscous",))
            for label, path, n in (("planned 20 s", planned, 4000), ("random 20 s", None, 4000),
                                   ("random 60 s", None, 12000)):
                errors = np.array([joint_errors(fit_constants(structure, simulate_pid(
                    robot, n_samples=n, seed=seed, path=path)).predict(test), test) for seed in range(args.seeds)])
                means = errors.mean(axis=1)
                print(f"{name}, {label}: mean test error {means.mean():.4f} % (median {np.median(means):.4f}, sd "
                      f"{means.std():.4f} over seeds 0-{args.seeds - 1}); per joint "
                      f"{' / '.join(f'{e:.3g}' for e in errors.mean(axis=0))} %", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
