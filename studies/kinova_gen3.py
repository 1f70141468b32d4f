"""Real logs of a Kinova Gen3: the URDF model, the classical fit, the consistent fit and the chosen model.

    python studies/kinova_gen3.py [--out results/real_robots] [--evals 10000] [--fresh]

The files of studies/data/kinova_gen3/ as published (README there), read with a column map and t in ms,
prepared as problems/real_arm.toml says; training on six files, test on two trajectories that occur in no
training file. Per joint with a torque sensor (joint 7 has none), the relative RMS error on both test
trajectories of: the URDF's model (no fit), the classical fit (base parameters + viscous friction + offsets by
plain least squares on all training samples, as `gfid-moo baseline` fits it, and with Coulomb friction too; each
also with the robust weights identify's fits use), the consistent fit (every body's parameters, regularised
toward the URDF, gamma by leave-one-file-out) and the model `identify` chooses with real_arm.toml (NSGA-II).
Each model's mass matrix is checked at 300 random states within the URDF's limits. Three in-sample rows per test
file say whether one model explains that file at all: the classical and the consistent fit on the file alone,
and the consistent fit on the training files with that file. Writes kinova_gen3.md,
.csv, .json and kinova_gen3_torques.png (measured against predicted torque on the test trajectories).
"""
from __future__ import annotations

import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "studies" / "data" / "kinova_gen3"
TRAINING = ("RecordTrajectory_quadratic", "opti_traj_testing1", "joint_2_trapez", "joint_4_trapez",
            "joint_5_trapez", "joint_6_trapez")
TESTS = ("opti_traj_testing2", "RunTrajectory1")
COLUMNS = {"t": "Time", "q": "Position{i}", "dq": "Velocity{i}", "tau": "Torque{i}"}
TIME_SCALE = 0.001  # the files' t is the sample index at 1 kHz
SHOWN = ("classical: viscous, offset", "consistent fit (backbone, no FLS)", "chosen model (identify, real_arm.toml)")


def definition():
    from gfid_moo.problems.definition import ProblemDefinition

    return replace(ProblemDefinition.from_toml(ROOT / "problems" / "real_arm.toml"), label="kinova_gen3",
                   structure_robot=str(DATA / "gen3.urdf"), columns=COLUMNS, time_scale=TIME_SCALE)


def run(evals: int) -> dict:
    from gfid_moo.data.budget import peak_memory_mib
    from gfid_moo.greybox.mass_matrix import check_mass_matrix
    from gfid_moo.greybox.model_file import constant_model
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.regression.backbone import urdf_torque
    from gfid_moo.regression.least_squares import fit_constants
    from gfid_moo.problems.greybox_fuzzy import joint_errors
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.search.identify import Heartbeat, identify
    from gfid_moo.search.settings import SearchSettings

    start = time.perf_counter()
    problem_definition = definition()
    data, _ = problem_definition.read_data([DATA / f"{name}.csv.gz" for name in TRAINING])
    built = build_problem(problem_definition, data)
    seconds = {"preparation and consistent backbone": time.perf_counter() - start}
    tests = {name: problem_definition.read_test(DATA / f"{name}.csv.gz", data.n_joints).with_measured(
        built.data.measured) for name in TESTS}
    tick = time.perf_counter()
    result = identify(built, SearchSettings(n_evals=evals), callback=Heartbeat("kinova_gen3", evals))
    seconds["search and choice"] = time.perf_counter() - tick
    structure = built.problem.layout.structure
    measured = built.data.measured.astype(float)
    ranges = built.joint_range
    models = {"URDF model (no fit)": None}
    for label, friction in (("classical: viscous, offset", ("viscous", "offset")),
                            ("classical: viscous, Coulomb, offset", ("viscous", "coulomb", "offset"))):
        classical = load_structure("rigid_body", data.n_joints, str(DATA / "gen3.urdf"), friction)
        for weights, suffix in ((None, ""), (built.data.weight, " (robust weights of identify)")):  # None: as baseline
            fit = fit_constants(classical, built.data.with_weight(weights), joint_weights=measured, min_norm=True)
            models[label + suffix] = constant_model(classical, fit.x_, *ranges)
    models["consistent fit (backbone, no FLS)"] = built.problem.constant_model()
    models["chosen model (identify, real_arm.toml)"] = result.model
    errors, checks, predicted = {}, {}, {}
    errors.update(in_sample_bounds(problem_definition, built, tests, classical=load_structure(
        "rigid_body", data.n_joints, str(DATA / "gen3.urdf"), ("viscous", "offset"))))
    for label, model in models.items():
        predict = (lambda d: urdf_torque(structure, d)) if model is None else model.predict
        predicted[label] = {name: predict(test) for name, test in tests.items()}
        errors[label] = {name: joint_errors(predicted[label][name], test).tolist() for name, test in tests.items()}
        if model is not None:
            checks[label] = check_mass_matrix(model, *ranges).as_dict()
    return {"evals": evals, "training": list(TRAINING), "tests": list(TESTS),
            "samples": {"training": built.data.n_samples, **{name: t.n_samples for name, t in tests.items()}},
            "unmeasured_torques": built.data.meta.get("unmeasured_torques", []),
            "chosen": {"fls": result.model.fls_names, "chosen_on": result.chosen_on, "fallback": result.fallback},
            "backbone": built.backbone.report(), "errors": errors, "mass_matrix": checks,
            "seconds": {k: round(v, 1) for k, v in seconds.items()},
            "peak_memory_mib": round(peak_memory_mib(), 1),
            "figure": {"joints": [j for j, m in enumerate(measured) if m],
                       "t_s": {name: (t.t_s - t.t_s[0]).round(4).tolist() for name, t in tests.items()},
                       "measured": {name: t.tau.round(4).tolist() for name, t in tests.items()},
                       "predicted": {label: {name: p.round(4).tolist() for name, p in predicted[label].items()}
                                     for label in SHOWN}}}


def in_sample_bounds(problem_definition, built, tests: dict, classical) -> dict:
    """Whether one model of the structure explains a test file at all: the classical and the consistent fit on
    that file alone, and the consistent fit (unweighted) on the training files and that file, scored on that
    file."""
    from gfid_moo.greybox.model_file import constant_model
    from gfid_moo.regression.backbone import fit_backbone
    from gfid_moo.regression.least_squares import fit_constants
    from gfid_moo.problems.greybox_fuzzy import joint_errors

    measured = built.data.measured
    alone, consistent_alone, joined = {}, {}, {}
    for name, test in tests.items():
        fit = fit_constants(classical, test, joint_weights=measured.astype(float), min_norm=True)
        alone[name] = joint_errors(constant_model(classical, fit.x_, *built.joint_range).predict(test), test).tolist()
        backbone = fit_backbone(built.backbone.structure, test, joint_weights=problem_definition.joint_weights)
        consistent_alone[name] = joint_errors(backbone.constant_model().predict(test), test).tolist()
        data, _ = problem_definition.read_data([DATA / f"{n}.csv.gz" for n in TRAINING + (name,)])
        data = data.with_measured(measured).with_weight(None)
        backbone = fit_backbone(built.backbone.structure, data, joint_weights=problem_definition.joint_weights)
        joined[name] = joint_errors(backbone.constant_model().predict(test), test).tolist()
    return {"in-sample: classical (viscous, offset) fitted on this test file alone": alone,
            "in-sample: consistent fit on this test file alone": consistent_alone,
            "in-sample: consistent fit on the training files and this test file": joined}


def table(record: dict) -> pd.DataFrame:
    rows = []
    labels = sorted(record["errors"], key=lambda label: label.startswith("in-sample"))  # the bounds last
    for label, per_test in ((label, record["errors"][label]) for label in labels):
        for name, values in per_test.items():
            row = {"model": label, "test": name}
            row.update({f"j{j + 1}": v for j, v in enumerate(values)})
            row["mean j1-6"] = float(np.nanmean(values[:6]))
            check = record["mass_matrix"].get(label)
            row["mass matrix PD"] = "" if check is None else f"{check['states'] - check['not_positive_definite']}/" \
                                                              f"{check['states']}"
            rows.append(row)
    return pd.DataFrame(rows)


def figure(record: dict, path: Path) -> None:
    """Measured against predicted torque over time on both test trajectories, joints with a sensor."""
    from gfid_moo.study.figures import save_figure, subplots

    shown = record["figure"]
    joints = shown["joints"]
    fig, axes = subplots(len(joints), len(shown["t_s"]), figsize=(6.5 * len(shown["t_s"]), 1.9 * len(joints)),
                         squeeze=False, sharex="col")
    for column, (name, t) in enumerate(shown["t_s"].items()):
        measured = np.asarray(shown["measured"][name])
        for row, j in enumerate(joints):
            ax = axes[row, column]
            ax.plot(t, measured[:, j], "k", lw=1.6, label="measured")
            for label, style in zip(SHOWN, ("--", "-", ":")):
                ax.plot(t, np.asarray(shown["predicted"][label][name])[:, j], style, lw=1.0, label=label)
            ax.set_ylabel(f"tau{j + 1} [N m]", fontsize=8)
            if row == 0:
                ax.set_title(f"{name} (test)", fontsize=9)
        axes[-1, column].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=6, loc="best")
    fig.tight_layout()
    save_figure(fig, path)


def case_settings(case: str, args) -> dict:
    from gfid_moo.study.kept import run_settings

    inputs = [ROOT / "problems" / "real_arm.toml", DATA / "gen3.urdf",
              *(DATA / f"{name}.csv.gz" for name in TRAINING + TESTS)]
    return run_settings(inputs, evals=args.evals, training=list(TRAINING), tests=list(TESTS),
                        columns=COLUMNS, time_scale=TIME_SCALE)


def run_case(case: str, args) -> dict:
    from threadpoolctl import threadpool_limits

    with threadpool_limits(1):
        return run(args.evals)


def report(runs: dict[str, dict], args) -> None:
    from gfid_moo.atomic import json_text, write_text_atomic
    from gfid_moo.study.analysis import write_frame

    record = runs["kinova_gen3"]
    frame = table(record)
    write_frame(frame, args.out / "kinova_gen3", title=(
        f"Kinova Gen3, real logs: relative RMS test error per joint [%] (joint 7: no torque measurement), "
        f"mass matrix positive definite at random states ({platform.machine()}, python {platform.python_version()}, "
        f"NSGA-II, {record['evals']} evaluations)"))
    figure(record, args.out / "kinova_gen3_torques.png")
    write_text_atomic(args.out / "kinova_gen3.json",
                      json_text({k: v for k, v in record.items() if k not in ("figure", "settings")}, indent=1) + "\n")
    print(frame.to_string(index=False, float_format=lambda v: f"{v:.3g}"))


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("kinova_gen3", __doc__, ROOT / "results" / "real_robots",
                     cases=["kinova_gen3"], settings=case_settings, run=run_case,
                     report=report)


if __name__ == "__main__":
    sys.exit(study().main())
