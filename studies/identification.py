"""Section 5 on the SCARA and a gravity-loaded arm: the chosen models beside the constants and the floor.

For each problem file: reduce, identify with NSGA-II (10,000 evaluations, population 100, seed 0),
choose the simplest model within 5% of the best training error, and report its relative RMS
torque error on the random test path beside the constants-only model and the base-parameter
least-squares floor (Pinocchio's regressor on the full data). Writes results/identification/.
"""
from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits

from gfid_moo.atomic import write_text_atomic
from gfid_moo.greybox.model_file import save_model
from gfid_moo.identification.base_parameters import fit_base_parameters
from gfid_moo.identification.fuzzy_identification import identify
from gfid_moo.problems.definition import ProblemDefinition
from gfid_moo.problems.greybox_fuzzy import relative_rms_percent
from gfid_moo.robots import load_robot
from gfid_moo.study.analysis import write_frame

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ("scara.toml", "scara_paper.toml", "double_pendulum.toml")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--evals", type=int, default=10_000)
    parser.add_argument("--pop-size", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "identification")
    args = parser.parse_args(argv)
    rows, summary = [], {"machine": f"{platform.machine()}, python {platform.python_version()}",
                         "evals": args.evals, "pop_size": args.pop_size, "seed": args.seed, "problems": {}}
    floors = {}
    with threadpool_limits(1):
        for name in PROBLEMS:
            definition = ProblemDefinition.from_toml(ROOT / "problems" / name)
            print(f"[{time.strftime('%H:%M:%S')}] {definition.label}: simulate, reduce, identify", file=sys.stderr)
            start = time.perf_counter()
            built = definition.build()
            problem, test = built.problem, built.test
            result = identify(problem, "nsga2", args.seed, args.evals, args.pop_size)
            label = f"{definition.label} ({definition.structure}, {problem.consequents})"

            def add(model_name, tau, extra=""):
                errors = relative_rms_percent(tau, test.tau)
                rows.append({"problem": definition.label, "model": model_name, "fls": extra,
                             **{f"tau{j + 1}_percent": e for j, e in enumerate(errors)}, "max_percent": errors.max()})

            add(f"{label}: chosen fuzzy model", result.model.predict(test), ", ".join(result.model.fls_names))
            add(f"{label}: constants only", problem.constant_model().predict(test))
            if definition.robot not in floors:
                robot = load_robot(definition.robot)
                floors[definition.robot] = fit_base_parameters(robot, built.data).predict(test)
                add(f"{definition.robot}: base-parameter LSQ, full data (floor)", floors[definition.robot])
            save_model(result.model, args.out / f"{definition.label}_model.json")
            summary["problems"][definition.label] = {
                "training_samples": built.training.n_samples, "data_samples": built.data.n_samples,
                "n_eval": result.n_eval, "identify_seconds": round(result.seconds, 1),
                "total_seconds": round(time.perf_counter() - start, 1), "chosen_F": result.F[result.chosen].tolist(),
                "fls": result.model.fls_names,
            }
    table = pd.DataFrame(rows).set_index(["problem", "model"])
    write_frame(table, args.out / "test_errors", index=True,
                title="Relative RMS torque error on the random test path [%] (NSGA-II, seed "
                      f"{args.seed}, {args.evals} evaluations)")
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    print(json.dumps(summary, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
