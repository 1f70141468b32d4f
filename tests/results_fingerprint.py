"""The package's numbers on small cases of every kind of study run: PID data, least squares, the reduction, the
fuzzy objectives (least-squares and evolved consequents), the paper's GA, a real-arm identification with its
robust weights and consistent backbone, an excitation plan and a tracking run.

Kept study runs are keyed on gfid_moo.study.kept.RESULTS_VERSION, not on the code; tests/test_results_version.py
compares these numbers with the ones recorded for that version, so that a change of the numbers cannot keep
runs of older code. After a change that moves them on purpose: bump RESULTS_VERSION, then
    python tests/results_fingerprint.py --write
and rerun the studies (./run.sh --fresh).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RECORD = HERE / "data" / "results_fingerprint.json"
REL_TOL = 1e-9


def _column_moments(values) -> list[float]:
    values = np.asarray(values, dtype=float)
    return [*values.mean(axis=0), *values.std(axis=0)]


def _population(problem, n: int, seed: int) -> np.ndarray:
    """n individuals drawn uniformly within the problem's bounds."""
    rng = np.random.default_rng(seed)
    return problem.xl + rng.random((n, problem.n_var)) * (problem.xu - problem.xl)


def simulated_scara(folder: Path) -> dict:
    """PID data, its constant model and the reduction, then the objectives of a drawn population."""
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem

    definition = replace(ProblemDefinition.from_toml(ROOT / "problems" / "scara.toml"), samples=3000,
                         test_samples=500)
    data, test = definition.load_data()
    built = build_problem(definition, data, test)
    problem = built.problem
    F = problem.evaluate(_population(problem, 6, 0), return_as_dictionary=True)["F"]
    return {"pid_data": _column_moments(np.hstack([data.q, data.dq, data.ddq, data.tau])),
            "test_torque": _column_moments(test.tau),
            "fit_rows": [float(problem.fit_set.n_samples)],
            "objectives": F.ravel().tolist()}


def paper_structure(folder: Path) -> dict:
    """The paper's evolved consequents and the paper's GA on the tiny problem."""
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.search.identify import identify
    from gfid_moo.search.settings import SearchSettings

    sys.path.insert(0, str(HERE))
    from conftest import tiny_problem

    path = tiny_problem(folder)
    path.write_text(path.read_text().replace('consequents = "lsq"', 'consequents = "evolve"'))
    evolved = build_problem(ProblemDefinition.from_toml(path)).problem
    F = evolved.evaluate(_population(evolved, 6, 1), return_as_dictionary=True)["F"]
    path.write_text(path.read_text().replace('consequents = "evolve"', 'consequents = "lsq"'))
    built = build_problem(ProblemDefinition.from_toml(path))
    result = identify(built, SearchSettings("mpga", 2, 200, 20))
    return {"evolved_objectives": F.ravel().tolist(), "mpga_front": np.sort(result.F, axis=0).ravel().tolist(),
            "mpga_chosen_test_error": list(result.chosen_errors()["test"])}


def real_arm(folder: Path) -> dict:
    """`gfid-moo identify` on an arm's log with the rigid-body backbone: robust weights, consistency, choice."""
    from gfid_moo.cli import main
    from gfid_moo.data.files import write_joint_data
    from gfid_moo.data.simulation import random_test_path
    from gfid_moo.robots import load_robot

    data = random_test_path(load_robot("vertical_arm"), n_samples=1200, seed=0)
    data.tau[:] += np.random.default_rng(1).normal(scale=0.02 * data.tau.std(axis=0), size=data.tau.shape)
    data.tau[::97] += 5.0  # a few bad samples for the robust weights
    write_joint_data(data, folder / "train.csv")
    (folder / "p.toml").write_text('[data]\nfile = "train.csv"\n[structure]\nname = "rigid_body"\n'
                                   'robot = "vertical_arm"\n[reduction]\nenabled = false\n'
                                   '[fuzzy]\ncandidates = "all"\ninputs = "own"\nmfs_per_input = [1, 3]\n')
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        code = main(["identify", "--problem", str(folder / "p.toml"), "--evals", "40", "--pop-size", "10", "--quiet",
                     "--out", str(folder / "out")])
    assert code == 0, "gfid-moo identify failed"
    chosen = json.loads((folder / "out" / "summary.json").read_text())["chosen"]
    return {"chosen_objectives": chosen["F"], "chosen_training_error": chosen["training_rel_rms_percent"],
            "cv_error": [chosen["cv_error_percent"]]}


def excitation(folder: Path) -> dict:
    """A small excitation plan of the UR5."""
    from gfid_moo.problems.excitation import ExcitationSettings
    from gfid_moo.search.excite import excitation_problem, plan_excitation

    problem, _ = excitation_problem("ur5", ExcitationSettings(duration_s=4.0, n_harmonics=3, base_hz=0.5))
    plan = plan_excitation(problem, n_evals=60, pop_size=20, seed=5)
    return {"plan": [float(np.sum(plan.x)), float(np.sum(plan.x ** 2))],
            "objectives": problem.evaluate(plan.x[None], return_as_dictionary=True)["F"].ravel().tolist()}


def tracking(folder: Path) -> dict:
    """A double pendulum's PID and true-model tracking with the control study's noise."""
    from gfid_moo.control import TrackingTask, tracking_path, true_feedforward
    from gfid_moo.data.simulation import NoiseModel
    from gfid_moo.robots import load_robot

    robot = load_robot("double_pendulum")
    task = TrackingTask(robot, tracking_path(robot, "test", 2.0, 3), 2.0, 1000.0, NoiseModel.none())
    return {"pid": task.run("pid").rms_error.tolist(),
            "true": task.run("true", true_feedforward(robot)).rms_error.tolist()}


PROBES = {"simulated_scara": simulated_scara, "paper_structure": paper_structure, "real_arm": real_arm,
          "excitation": excitation, "tracking": tracking}


def fingerprint() -> dict[str, dict[str, list[float]]]:
    """{probe: {quantity: numbers}} of every probe, each in its own temporary folder."""
    from threadpoolctl import threadpool_limits

    numbers = {}
    with threadpool_limits(1):
        for name, probe in PROBES.items():
            with tempfile.TemporaryDirectory() as folder:
                numbers[name] = probe(Path(folder))
    return numbers


def differences(recorded: dict, measured: dict, rel_tol: float = REL_TOL) -> list[str]:
    """What differs between two fingerprints, one line per quantity."""
    lines = []
    for probe in sorted(set(recorded) | set(measured)):
        mine, theirs = recorded.get(probe, {}), measured.get(probe, {})
        for quantity in sorted(set(mine) | set(theirs)):
            a, b = mine.get(quantity), theirs.get(quantity)
            if a is None or b is None or len(a) != len(b) or not np.allclose(a, b, rtol=rel_tol, atol=0):
                lines.append(f"{probe}.{quantity}: recorded {a}, measured {b}")
    return lines


def main(argv=None) -> int:
    from gfid_moo.study.kept import RESULTS_VERSION

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true",
                        help=f"record this code's numbers in {RECORD.relative_to(ROOT)} for RESULTS_VERSION")
    args = parser.parse_args(argv)
    measured = fingerprint()
    recorded = json.loads(RECORD.read_text()) if RECORD.exists() else None
    changed = recorded is None or differences(recorded["numbers"], measured)
    if not args.write:
        print("\n".join(changed) if recorded is not None and changed else f"no record: {RECORD}" if changed
              else f"the numbers recorded for RESULTS_VERSION {recorded['results_version']}")
        return 1 if changed else 0
    if recorded is not None and changed and recorded["results_version"] == RESULTS_VERSION:
        print(f"the numbers changed but RESULTS_VERSION is still {RESULTS_VERSION}: bump it in "
              "gfid_moo/study/kept.py first", file=sys.stderr)
        return 1
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.write_text(json.dumps({"results_version": RESULTS_VERSION, "numbers": measured}, indent=1) + "\n")
    print(f"wrote {RECORD}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
