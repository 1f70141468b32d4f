"""Real robots: raw logs with a known answer, the classical fit, and the backbone with FLS terms.

    python studies/real_robots.py [--out results/real_robots] [--evals 10000] [--only ur5 panda panda_periodic] [--fresh]

Each arm of example-robot-data (UR5, 6 joints; Panda, 7 joints, fingers locked) gets nonlinear friction
drawn once from stated ranges (FRICTION_RANGES: Coulomb a share of the joint's RMS torque, a Stribeck bump
a share of that, the Stribeck velocity) and is logged as a real logger writes it: PID at 1 kHz along a
Fourier path that never repeats within the 60 s record, noisy, unfiltered, timestamps jittered by
+-0.4 ms, 5 % stale rows. The log is prepared as problems/real_arm.toml says (stale rows dropped,
linear resampling onto 1 ms, 15 Hz zero-phase low-pass, 5 ms); the test part is the stretch
TEST_WINDOW of the log, motion that occurs nowhere else in it; training is the rest (one log with a gap).
A third case is shaped like a real 7-joint log: the Panda logged for 21 s along a Fourier path
that repeats every 13.3 s, 5.4 % stale rows, the test part t in [7.2, 13.8) s (the stretch that occurs once).
Per joint, the relative RMS test error of: the classical fit (URDF base parameters with viscous, Coulomb
and offset friction by plain least squares, the same by weighted least squares (each joint's equations
divided by its RMS residual under the plain fit), and with viscous friction only), the paper's structure (generic_lagrangian: its
constants, and its identification with the project's defaults), the backbone with FLS terms
(problems/real_arm.toml), and the true model (the arm with its drawn friction: the noise floor).
No real log could be obtained from the package registries (figaroh 1.0.2 ships no data,
nonlinear-benchmarks downloads from the web, robot-descriptions holds URDFs only).
"""
from __future__ import annotations

import json
import platform
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
CASES = {  # name -> arm, seed of its friction, excitation and noise, log seconds, path period (None: the log's), test window
    "ur5": ("ur5", 11, 60.0, None, (24.0, 36.0)),
    "panda": ("panda", 12, 60.0, None, (24.0, 36.0)),
    "panda_periodic": ("panda", 12, 21.0, 13.3, (7.2, 13.8)),
}
FRICTION_RANGES = {"coulomb_share": (0.1, 0.2), "stribeck_share": (0.5, 1.0), "stribeck_velocity": (0.2, 0.5)}
FRICTION_EPS = 0.05  # rad/s, the smoothing of sign(dq)
LOG_RATE_HZ, JITTER_S = 1000.0, 0.8e-3
STALE_FRACTION = {"ur5": 0.05, "panda": 0.05, "panda_periodic": 0.054}


def arm_with_friction(name: str, seed: int):
    """The arm with Coulomb and Stribeck friction drawn from FRICTION_RANGES (shares of its RMS torques)."""
    from gfid_moo.data.simulation import random_test_path
    from gfid_moo.robots import load_robot

    robot = load_robot(name)
    rms = np.sqrt(np.mean(random_test_path(robot, n_samples=2000, seed=seed).tau ** 2, axis=0))
    rng = np.random.default_rng(seed)
    draw = {k: rng.uniform(*bounds, size=robot.n_joints) for k, bounds in FRICTION_RANGES.items()}
    coulomb = draw["coulomb_share"] * rms
    return replace(robot, coulomb=coulomb, stribeck=draw["stribeck_share"] * coulomb,
                   stribeck_velocity=draw["stribeck_velocity"], friction_eps=FRICTION_EPS)


def case_settings(case: str, args) -> dict:
    """What a case's run depends on: its arm, log and friction draw, the problem file and the code."""
    from gfid_moo.study.kept import run_settings

    return run_settings([ROOT / "problems" / "real_arm.toml"], case=case, arm_log=list(CASES[case]),
                        evals=args.evals, friction_ranges=FRICTION_RANGES, friction_eps=FRICTION_EPS, log_rate_hz=LOG_RATE_HZ,
                        jitter_s=JITTER_S, stale_fraction=STALE_FRACTION[case])


def percent(predicted, measured) -> list[float]:
    from gfid_moo.problems.greybox_fuzzy import relative_rms_percent

    return relative_rms_percent(predicted, measured).tolist()


def run_arm(case: str, args) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        return arm_run(case, args.evals, Path(folder))


def arm_run(case: str, evals: int, folder: Path) -> dict:
    from threadpoolctl import threadpool_limits

    from gfid_moo.data.budget import peak_memory_mib
    from gfid_moo.data.files import write_joint_data
    from gfid_moo.data.excitation import excitation_path
    from gfid_moo.data.simulation import NoiseModel, simulate_log
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.regression.least_squares import fit_constants, fit_constants_weighted
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.errors import SearchError
    from gfid_moo.search.identify import Heartbeat, identify
    from gfid_moo.search.settings import SearchSettings

    start = time.perf_counter()
    name, seed, log_seconds, period_s, test_window = CASES[case]

    def heartbeat(label: str) -> Heartbeat:
        return Heartbeat(f"{case}, {label}", evals)

    robot = arm_with_friction(name, seed)
    path = None if period_s is None else excitation_path(robot, period_s, np.random.default_rng(seed))
    log = simulate_log(robot, n_samples=int(log_seconds * LOG_RATE_HZ), seed=seed, dt_s=1 / LOG_RATE_HZ,
                       noise=NoiseModel(), jitter_s=JITTER_S, stale_fraction=STALE_FRACTION[case], path=path)
    log_file = write_joint_data(log, folder / f"{case}_log.parquet")
    definition = replace(ProblemDefinition.from_toml(ROOT / "problems" / "real_arm.toml"), structure_robot=name,
                         test_window=test_window, label=case)
    data, test = definition.read_data([log_file])
    models, fronts, seconds = {}, {}, {"simulation and preparation": time.perf_counter() - start}
    notes = {}
    paper = replace(definition, structure="generic_lagrangian", inputs="all", mfs_per_input=2, reduce=True)
    with threadpool_limits(1):
        for label, problem_definition in (("paper structure (generic_lagrangian)", paper),
                                          ("backbone + FLS terms (real_arm.toml)", definition)):
            tick = time.perf_counter()
            try:
                built = build_problem(problem_definition, data, test)
            except ValueError as err:  # a short log's cond already exceeds S_n: no section-4 set
                if "no selection can reach" not in str(err):
                    raise
                print(f"{case}, {label}: {err}; the evenly spaced fit set instead", file=sys.stderr)
                notes = {"section-4 reduction": str(err)}
                built = build_problem(replace(problem_definition, reduce=False), data, test)
            constants_label = "paper structure: constants" if label.startswith("paper") else \
                "classical: viscous, Coulomb, offset"
            models[constants_label] = percent(fit_constants(built.problem.layout.structure, built.labelled)
                                              .predict(test), test.tau)
            try:
                result = identify(built, SearchSettings(n_evals=evals), callback=heartbeat(label), test=test)
            except SearchError as err:  # no member of a data-only structure is a physical robot: say so, show it
                print(f"{case}, {label}: {err}; chosen again without the check", file=sys.stderr)
                notes = {**notes, label: f"{err}: chosen without the mass-matrix check"}
                result = identify(built, SearchSettings(n_evals=evals), callback=heartbeat(label), test=test,
                                  positive_definite=False)
                models[f"{label}, no positive definite model"] = result.chosen_errors()["test"]
            else:
                models[label] = result.chosen_errors()["test"]
            fronts[label] = {"fls": result.model.fls_names, "front": result.pareto_table().to_dict(orient="list")}
            seconds[label] = time.perf_counter() - tick
        backbone = built.problem.layout.structure
        weighted = fit_constants_weighted(backbone, built.labelled)
        models["classical, weighted least squares"] = percent(weighted.predict(test), test.tau)
        viscous = load_structure("rigid_body", robot.n_joints, name, ("viscous",))
        models["classical: viscous"] = percent(fit_constants(viscous, built.labelled).predict(test), test.tau)
    models["true model (noise floor)"] = percent(robot.true_torque(test.q, test.dq, test.ddq), test.tau)
    return {"case": case, "arm": name, "seed": seed, "n_joints": robot.n_joints, "evals": evals,
            "log_seconds": log_seconds, "path_period_s": period_s or log_seconds, "test_window": list(test_window),
            "friction": {"coulomb": robot.coulomb.tolist(), "stribeck": robot.stribeck.tolist(),
                         "stribeck_velocity": robot.stribeck_velocity.tolist(), "eps": FRICTION_EPS},
            "log": {"rows": int(len(log.t_s)), "stale_rows_dropped": data.meta.get("stale_rows_dropped"),
                    "training_samples": data.n_samples, "test_samples": test.n_samples},
            "models": models, "notes": notes, "fronts": fronts, "seconds": {k: round(v, 1) for k, v in seconds.items()},
            "peak_memory_mib": round(peak_memory_mib(), 1)}


def table(run: dict) -> pd.DataFrame:
    frame = pd.DataFrame(run["models"], index=[f"j{j + 1}" for j in range(run["n_joints"])]).T
    frame["mean"] = frame.mean(axis=1)
    frame.index.name = "model"
    return frame


def figure(runs: list[dict], path: Path) -> None:
    """Per arm: mean test error of every front member against its MFs, beside the classical fit."""
    from gfid_moo.study.figures import save_figure, subplots

    fig, axes = subplots(1, len(runs), figsize=(5.5 * len(runs), 4.2), squeeze=False)
    for ax, run in zip(axes[0], runs):
        joints = [f"test_rel_rms_tau{j + 1}_percent" for j in range(run["n_joints"])]
        for label, marker in (("backbone + FLS terms (real_arm.toml)", "o"), ("paper structure (generic_lagrangian)", "s")):
            front = pd.DataFrame(run["fronts"][label]["front"])
            ax.plot(front["mfs_ratio"], front[joints].mean(axis=1), marker, label=label, alpha=0.8)
        for label, style in (("classical: viscous, Coulomb, offset", "--"), ("true model (noise floor)", ":")):
            ax.axhline(np.mean(run["models"][label]), color="k", ls=style, lw=1, label=label)
        ax.set_yscale("log")
        ax.set_xlabel("NofMFs / maxNofMFs of the front member")
        ax.set_ylabel("mean relative RMS test error over joints [%]")
        ax.set_title(f"{run['case']} ({run['n_joints']} joints, {run['log_seconds']:g} s log): front on the test "
                     f"window", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path)


def report(runs: dict[str, dict], args) -> None:
    from gfid_moo.atomic import write_text_atomic
    from gfid_moo.study.analysis import write_frame

    summary = {}
    for run in runs.values():
        frame = table(run)
        write_frame(frame, args.out / f"{run['case']}_test_errors", index=True,
                    title=f"{run['case']}: relative RMS test error per joint [%] ({platform.machine()}, "
                          f"python {platform.python_version()}, NSGA-II, {run['evals']} evaluations)")
        classical = frame.loc["classical: viscous, Coulomb, offset"]
        ours = frame.loc["backbone + FLS terms (real_arm.toml)"]
        weighted = frame.loc["classical, weighted least squares"]
        summary[run["case"]] = {"halves_the_classical_error_on_every_joint": bool((ours < 0.5 * classical).all()),
                                "beats_the_classical_fit_on_every_joint": bool((ours < classical).all()),
                                "beats_the_weighted_classical_fit_on_every_joint": bool((ours < weighted).all()),
                                "seconds": run["seconds"], "peak_memory_mib": run["peak_memory_mib"]}
        print(frame.to_string(float_format=lambda v: f"{v:.3g}"))
    figure(list(runs.values()), args.out / "fronts.png")
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("real_robots", __doc__, ROOT / "results" / "real_robots", cases=list(CASES),
                     settings=case_settings, run=run_arm, report=report)


if __name__ == "__main__":
    sys.exit(study().main())
