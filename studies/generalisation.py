"""Generalisation benchmark: identification on robots no setting was tuned on.

    python studies/generalisation.py [--out results/generalisation] [--evals 10000] [--only NAME ...]

The family is fixed before any robot is drawn: 10 SCARAs (`random_scara:SEED`, every length, mass,
com, inertia, armature and friction within +-30 % of the paper's robot) identified with
problems/scara.toml (data only) and again with problems/scara_backbone.toml (the nominal SCARA's
rigid-body backbone), 5 vertical 2-link arms (`random_vertical_arm:SEED`) with problems/vertical_arm.toml
(the nominal arm's backbone),
example-robot-data's double pendulum, UR5 and Panda (7 joints, fingers locked) with their problem files,
and the paper's SCARA with problems/scara.toml and the paper-faithful problems/scara_paper.toml. Every
robot gets its own excitation seed; its test path is another random path (noise-free, true torques)
that shares no sample with the training record. Each case runs in its own process (its peak memory is
its own), NSGA-II, population 100, seed 0, and is kept in OUT/runs/NAME.json; cases whose settings,
problem file and package code did not change are not run again. Per case: test error per joint of the
chosen model, of the constants and of the base-parameter floor (the rigid_body structure with viscous friction, fitted on the same training and validation samples),
the sample counts, time and peak memory; then a table and one figure.
"""
from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
# Seeds never used while the problem files were written (development used SCARAs 1-5, 101-110 and arm 201).
SCARA_SEEDS = range(1001, 1011)
ARM_SEEDS = range(2001, 2006)
FLOOR = "rigid_body structure with viscous friction, constants by least squares"  # the base-parameter fit
TARGETS = {"scara": 0.5, "scara_backbone": 0.5, "vertical_arm": 1.0, "double_pendulum": 1.0}  # max per joint [%]


def cases() -> dict[str, dict]:
    """name -> {problem file, robot, excitation seed, family}."""
    family = {"scara": {"problem": "scara.toml", "robot": "scara", "seed": 0, "family": "scara"},
              "scara_paper": {"problem": "scara_paper.toml", "robot": "scara", "seed": 0, "family": "paper"}}
    for s in SCARA_SEEDS:
        family[f"random_scara_{s}"] = {"problem": "scara.toml", "robot": f"random_scara:{s}", "seed": s,
                                       "family": "scara"}
    for s in SCARA_SEEDS:
        family[f"random_scara_{s}_backbone"] = {"problem": "scara_backbone.toml", "robot": f"random_scara:{s}",
                                                "seed": s, "family": "scara_backbone"}
    for s in ARM_SEEDS:
        family[f"random_vertical_arm_{s}"] = {"problem": "vertical_arm.toml", "robot": f"random_vertical_arm:{s}",
                                              "seed": s, "family": "vertical_arm"}
    for name in ("double_pendulum", "ur5", "panda"):
        family[name] = {"problem": f"{name}.toml", "robot": name, "seed": 0, "family": name}
    return family


def settings(named_case: tuple[str, dict], args) -> dict:
    from gfid_moo.study.kept import RESULTS_VERSION, file_digest

    case = named_case[1]
    return {**case, "evals": args.evals, "problem_digest": file_digest(ROOT / "problems" / case["problem"]),
            "floor": FLOOR, "results_version": RESULTS_VERSION}


def run_case(named_case: tuple[str, dict], args) -> dict:
    """Build, identify and score one case (in this process)."""
    from threadpoolctl import threadpool_limits

    from gfid_moo.data.budget import peak_memory_mib
    from gfid_moo.regression.base_parameters import fit_base_parameters
    from gfid_moo.search.identify import Heartbeat, identify, member_errors
    from gfid_moo.search.settings import SearchSettings
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.problems.greybox_fuzzy import relative_rms_percent

    (name, case), evals = named_case, args.evals
    start = time.perf_counter()
    definition = ProblemDefinition.from_toml(ROOT / "problems" / case["problem"])
    definition = replace(definition, robot=case["robot"], seed=case["seed"], label=name)
    with threadpool_limits(1):
        built = build_problem(definition)
        problem, test = built.problem, built.test
        result = identify(built, SearchSettings(n_evals=evals), callback=Heartbeat(name, evals))
        constants = member_errors([problem.constant_model()], {"test": test}).iloc[0].tolist()
        floor = fit_base_parameters(case["robot"], built.labelled).predict(test)
    return {
        "name": name, "n_joints": built.data.n_joints,
        "fls": result.model.fls_names, "chosen_test_percent": result.chosen_errors()["test"],
        "constants_test_percent": constants,
        "floor_test_percent": relative_rms_percent(floor, test.tau).tolist(),
        "validation_percent": result.chosen_errors().get("validation"),
        "samples": {"data": built.data.n_samples, "reduced": 0 if built.reduction is None else
                    len(built.reduction.selected_), "fit": built.fit_set.n_samples, "final": built.final.n_samples,
                    "test": test.n_samples},
        "max_columns": problem.max_columns, "seconds": round(time.perf_counter() - start, 1),
        "peak_memory_mib": round(peak_memory_mib(), 1),
    }


def table(runs: list[dict]) -> pd.DataFrame:
    rows = []
    for run in runs:
        chosen, constants, floor = (np.array(run[k]) for k in
                                    ("chosen_test_percent", "constants_test_percent", "floor_test_percent"))
        family = run["settings"]["family"]
        rows.append({
            "robot": run["name"], "problem": run["settings"]["problem"], "joints": run["n_joints"],
            "chosen_fls": ", ".join(run["fls"]) or "-",
            "chosen_test_percent": " / ".join(f"{e:.3g}" for e in chosen),
            "chosen_max": chosen.max(), "constants_max": constants.max(), "floor_max": floor.max(),
            "target_max": TARGETS.get(family, np.nan), "fit_samples": run["samples"]["fit"],
            "final_samples": run["samples"]["final"], "seconds": run["seconds"], "peak_mib": run["peak_memory_mib"],
        })
    return pd.DataFrame(rows)


def figure(frame: pd.DataFrame, path: Path) -> None:
    from gfid_moo.study.figures import save_figure, subplots

    x = np.arange(len(frame))
    fig, ax = subplots(figsize=(max(8, 0.55 * len(frame)), 4.5))
    for offset, column, label in ((-0.27, "constants_max", "constants only"), (0.0, "chosen_max", "chosen model"),
                                  (0.27, "floor_max", "base-parameter floor")):
        ax.bar(x + offset, frame[column], width=0.27, label=label)
    for target in sorted(set(frame["target_max"].dropna())):
        ax.axhline(target, color="k", lw=0.8, ls="--")
        ax.text(len(frame) - 0.5, target, f" target {target:g} %", va="bottom", ha="right", fontsize=8)
    ax.set_yscale("log")
    ax.set_xticks(x, frame["robot"], rotation=60, ha="right", fontsize=8)
    ax.set_ylabel("worst joint's relative RMS test error [%]")
    ax.set_title("Test error on a random path the training never saw (NSGA-II, 10,000 evaluations)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)


def report(runs: dict[str, dict], args) -> None:
    from gfid_moo.atomic import write_text_atomic
    from gfid_moo.study.analysis import write_frame

    family = cases()
    frame = table(list(runs.values()))
    write_frame(frame.set_index("robot"), args.out / "robots", index=True,
                title=f"Worst joint's relative RMS test error [%] ({platform.machine()}, "
                      f"python {platform.python_version()})")
    figure(frame, args.out / "test_errors.png")
    met = {fam: bool(all(frame.loc[frame["robot"].isin([n for n, c in family.items() if c["family"] == fam]),
                                   "chosen_max"] < target)) for fam, target in TARGETS.items()}
    write_text_atomic(args.out / "summary.json", json.dumps({"targets_met": met, "evals": args.evals}, indent=2) + "\n")
    print(frame.drop(columns=["problem"]).to_string(float_format=lambda v: f"{v:.3g}"))


def named_cases(args) -> dict[str, tuple[str, dict]]:
    return {name: (name, case) for name, case in cases().items()}


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("generalisation", __doc__, ROOT / "results" / "generalisation", cases=named_cases,
                     settings=settings, run=run_case, report=report, isolation="process", script=__file__)


if __name__ == "__main__":
    sys.exit(study().main())
