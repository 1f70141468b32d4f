"""A few bad samples: the test error of identifications of faulty logs, with robust weights ("reject", the
default, and "tukey") and without them (identification.robust = "off"), in the same run, against the clean log
(with "reject") and the true model's floor.

    python benchmarks/bench_bad_samples.py [--evals 10000] [--seed 7]

Cases (simulated, so the answer is known; robots drawn at random, seeds never used in development):
- a SCARA (random_scara:SEED, problems/scara_backbone.toml), 20,000 noisy samples: the clean log, the log
  with a start transient (no warm-up, the PID starts at rest at the path's start), and with 0.1 % torque spikes
  of 10 times the joint's RMS torque (simulate --spikes 0.001);
- the UR5 (problems/ur5.toml), 20,000 samples: clean and with 0.1 % spikes.
Test: a random test path of 10,000 noise-free samples. The floor: the base parameters of the true robot fitted
to the clean log by least squares. Each run's time is printed (robust weights cost their Huber fit).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def identify_case(problem_file: str, data, test, robust: str, evals: int):
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.search.identify import identify
    from gfid_moo.search.settings import SearchSettings

    definition = replace(ProblemDefinition.from_toml(ROOT / "problems" / problem_file), robust=robust)
    start = time.perf_counter()
    built = build_problem(definition, data, test)
    result = identify(built, SearchSettings(n_evals=evals))
    left_out = built.data.meta.get("robust", {}).get("samples_left_out", 0)
    return np.array(result.model_test_errors), time.perf_counter() - start, left_out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--evals", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=7, help="the drawn SCARA's and the logs' seed")
    args = parser.parse_args()
    from threadpoolctl import threadpool_limits

    from gfid_moo.data.faults import with_spikes
    from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
    from gfid_moo.regression.base_parameters import fit_base_parameters
    from gfid_moo.problems.greybox_fuzzy import joint_errors
    from gfid_moo.robots import load_robot

    cases = (("SCARA", f"random_scara:{args.seed}", "scara_backbone.toml", ("clean", "start transient", "spikes")),
             ("UR5", "ur5", "ur5.toml", ("clean", "spikes")))
    print(f"{'robot':6s} {'log':16s} {'robust':7s} {'seconds':>8s} {'left out':>8s}  test error per joint [%]"
          "   / clean log's (robust)   / floor")
    with threadpool_limits(1):
        for label, name, problem_file, logs in cases:
            robot = load_robot(name)
            clean = simulate_pid(robot, n_samples=20_000, seed=args.seed, noise=NoiseModel())
            test = random_test_path(robot, n_samples=10_000, seed=args.seed + 1)
            floor = joint_errors(fit_base_parameters(name, clean).predict(test), test)
            reference = None
            for log in logs:
                data = {"clean": clean, "spikes": with_spikes(clean, 0.001, args.seed),
                        "start transient": None}[log]
                if data is None:
                    data = simulate_pid(robot, n_samples=20_000, seed=args.seed, noise=NoiseModel(),
                                        start_transient=True)
                for robust in ("off", "tukey", "reject"):
                    errors, seconds, left_out = identify_case(problem_file, data, test, robust, args.evals)
                    if log == "clean" and robust == "reject":
                        reference = errors
                    to_clean = " ".join(f"{v:.2f}" for v in errors / reference) if reference is not None else "-"
                    print(f"{label:6s} {log:16s} {robust:7s} {seconds:8.1f} {left_out:8d}  "
                          f"{' '.join(f'{v:.3g}' for v in errors)}   / {to_clean}   / "
                          f"{' '.join(f'{v:.2f}' for v in errors / floor)}", flush=True)
            print(f"{label:6s} floor: {' '.join(f'{v:.3g}' for v in floor)}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
