"""Planned excitation against random paths: the test error against robot time.

    python studies/excitation.py [--out results/excitation] [--evals 12000] [--seeds 10] [--workers 2] [--fresh]
                                 [--only ur5_simulate ur5_coulomb_stribeck panda_simulate panda_coulomb_stribeck]

Two arms of example-robot-data (UR5, Panda), each in two settings: `simulate`'s (the URDF's viscous friction,
its sensor noise) and with Coulomb and Stribeck friction drawn as
studies/real_robots.py draws them (`arm_with_friction`, the same seeds). Per arm and setting, one plan
(`gfid-moo excite --duration 20 --seed 0 --friction TERMS`, TERMS those of the classical fits the setting tests,
the arm's own friction in its torque limits); its 10 s period once,
twice and four times is the plan for 10, 20 and 40 s (`excite` with the same seed plans the same period for
every whole number of periods: tests/test_excitation.py). The plan is tracked by the PID of `simulate` through
its trajectory file (as `simulate --path`), against `simulate`'s random paths of 20, 60 and 180 s, each for
noise (and random path) seeds 0..S-1, logged every 5 ms with the sensor noise. The classical fit
(`baseline --friction viscous`: least squares of the URDF's base parameters and viscous friction; with Coulomb
and Stribeck friction also with Coulomb and offset columns, baseline's default) is tested on the random test
path of seed 9 (10,000 samples at 5 ms, noise-free, the arm's friction included). With Coulomb and Stribeck
friction, the backbone + FLS model of problems/real_arm.toml (NSGA-II, 10,000 evaluations, seed 0) is identified
from 20 s of the plan and 60 s of the random path (noise seed 0).
"""
from __future__ import annotations

import json
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "studies"))

ARMS = {"ur5": 11, "panda": 12}  # the friction seeds of studies/real_robots.py
SETTINGS = ("simulate", "coulomb_stribeck")
PLANNED_S = (10.0, 20.0, 40.0)
RANDOM_S = (20.0, 60.0, 180.0)
PLAN_S = 20.0
DT_S = 0.005
TEST_SEED, TEST_SAMPLES = 9, 10_000
FITS = {"viscous": ("viscous",), "viscous, Coulomb, offset": ("viscous", "coulomb", "offset")}
FLS_FIT, FLS_PATHS, FLS_EVALS = "backbone + FLS (real_arm.toml)", (("planned", 20.0), ("random", 60.0)), 10_000


def arm(name: str, setting: str):
    from gfid_moo.robots import load_robot

    if setting == "simulate":
        return load_robot(name)
    from real_robots import arm_with_friction

    return arm_with_friction(name, ARMS[name])


def setting_fits(setting: str) -> dict[str, tuple[str, ...]]:
    """The classical fits a setting tests (label: friction terms): viscous alone as `simulate` makes the data."""
    return {label: terms for label, terms in FITS.items() if setting != "simulate" or label == "viscous"}


def plan_friction(setting: str) -> tuple[str, ...]:
    """The friction columns the setting's plan is informative for: every term of the fits it tests."""
    return tuple(dict.fromkeys(t for terms in setting_fits(setting).values() for t in terms))


def arm_settings(args) -> dict[str, tuple[str, str]]:
    return {f"{name}_{setting}": (name, setting) for name in ARMS for setting in SETTINGS}


def case_settings(case: tuple[str, str], args) -> dict:
    """What a case's run depends on: the study's constants, the arm's friction draw and the code."""
    from real_robots import FRICTION_EPS, FRICTION_RANGES

    from gfid_moo.study.kept import run_settings

    name, setting = case
    return run_settings([ROOT / "problems" / "real_arm.toml"], arm=name, setting=setting, evals=args.evals,
                        seeds=args.seeds, friction_seed=ARMS[name],
                        friction_ranges=FRICTION_RANGES if setting != "simulate" else None,
                        friction_eps=FRICTION_EPS if setting != "simulate" else None, planned_s=PLANNED_S,
                        random_s=RANDOM_S, plan_s=PLAN_S, plan_friction=plan_friction(setting), dt_s=DT_S,
                        test=[TEST_SEED, TEST_SAMPLES], fits=FITS,
                        fls=[FLS_PATHS, FLS_EVALS] if setting != "simulate" else None)


def run_case(case: tuple[str, str], args) -> dict:
    with tempfile.TemporaryDirectory() as folder:
        return arm_run(*case, args.evals, args.seeds, folder)


def arm_run(name: str, setting: str, evals: int, seeds: int, folder: str) -> dict:
    from threadpoolctl import threadpool_limits

    from gfid_moo.data.files import read_joint_data
    from gfid_moo.data.path_file import path_from_data
    from gfid_moo.data.simulation import random_test_path, simulate_pid
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.regression.least_squares import fit_constants
    from gfid_moo.problems.excitation import ExcitationSettings
    from gfid_moo.problems.greybox_fuzzy import joint_errors
    from gfid_moo.search.excite import excitation_problem, plan_excitation, plan_files, summary, write_plan

    with threadpool_limits(1):
        robot = arm(name, setting)
        start = time.perf_counter()
        problem, notes = excitation_problem(name, ExcitationSettings(PLAN_S, friction=plan_friction(setting)),
                                             robot=robot)
        plan = plan_excitation(problem, n_evals=evals, seed=0, notes=notes)
        planning_s = time.perf_counter() - start
        out = Path(folder) / f"{name}_{setting}.parquet"
        write_plan(plan, out)
        planned = path_from_data(read_joint_data(out, require_torque=False), robot)
        test = random_test_path(robot, n_samples=TEST_SAMPLES, seed=TEST_SEED)
        fits = {label: load_structure("rigid_body", robot.n_joints, name, terms)
                for label, terms in setting_fits(setting).items()}
        rows = []
        for kind, durations in (("planned", PLANNED_S), ("random", RANDOM_S)):
            for duration in durations:
                path = planned.repeated(duration) if kind == "planned" else None
                for seed in range(seeds):
                    data = simulate_pid(robot, n_samples=int(round(duration / DT_S)), seed=seed, path=path)
                    for label, structure in fits.items():
                        errors = joint_errors(fit_constants(structure, data).predict(test), test)
                        rows.append({"arm": name, "setting": setting, "fit": label, "path": kind,
                                     "seconds": duration, "seed": seed, "mean": float(np.mean(errors)),
                                     **{f"j{j + 1}": float(e) for j, e in enumerate(errors)}})
        if setting != "simulate":
            rows += fls_rows(name, setting, robot, planned, test)
        floor = joint_errors(robot.true_torque(test.q, test.dq, test.ddq), test)
        record = summary(plan)
        record.pop("trajectory")
        front = pd.read_csv(plan_files(out)["front"])
        return {"arm": name, "setting": setting, "planning_s": round(planning_s, 1),
                "total_s": round(time.perf_counter() - start, 1), "plan": record, "rows": rows,
                "true_model_floor": floor.tolist(),
                "front": front.drop(columns=[c for c in front.columns if c.startswith("x")]).to_dict(orient="list")}


def fls_rows(name: str, setting: str, robot, planned, test) -> list[dict]:
    """The backbone + FLS model (problems/real_arm.toml, NSGA-II, FLS_EVALS evaluations, seed 0) of FLS_PATHS."""
    from dataclasses import replace

    from gfid_moo.data.simulation import simulate_pid
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.problems.greybox_fuzzy import joint_errors
    from gfid_moo.search.identify import Heartbeat, identify
    from gfid_moo.search.settings import SearchSettings

    definition = replace(ProblemDefinition.from_toml(ROOT / "problems" / "real_arm.toml"), structure_robot=name,
                         label=f"{name}_{setting}")
    rows = []
    for kind, duration in FLS_PATHS:
        path = planned.repeated(duration) if kind == "planned" else None
        data = simulate_pid(robot, n_samples=int(round(duration / DT_S)), seed=0, path=path)
        built = build_problem(definition, data)
        model = identify(built, SearchSettings(n_evals=FLS_EVALS), callback=Heartbeat(
            f"{name}, {setting}, {kind} {duration:g} s", FLS_EVALS)).model
        errors = joint_errors(model.predict(test), test)
        rows.append({"arm": name, "setting": setting, "fit": FLS_FIT, "path": kind, "seconds": duration, "seed": 0,
                     "mean": float(np.mean(errors)), "fls": model.fls_names,
                     **{f"j{j + 1}": float(e) for j, e in enumerate(errors)}})
    return rows


def errors_table(rows: list[dict]) -> pd.DataFrame:
    frame = pd.DataFrame(rows)
    joints = [c for c in frame.columns if c.startswith("j")]
    grouped = frame.groupby(["arm", "setting", "fit", "path", "seconds"], sort=False)
    table = grouped["mean"].agg(["mean", "std", "count"]).rename(columns={"mean": "mean_error_percent",
                                                                           "std": "sd_over_seeds", "count": "seeds"})
    return table.join(grouped[joints].mean()).reset_index()


def figure(table: pd.DataFrame, path: Path) -> None:
    from gfid_moo.study.figures import save_figure, subplots

    arms = list(dict.fromkeys(table["arm"]))
    fig, axes = subplots(1, len(arms), figsize=(5.8 * len(arms), 5.6), squeeze=False)
    for ax, name in zip(axes[0], arms):
        part = table[table["arm"] == name]
        for i, ((setting, fit), group) in enumerate(part.groupby(["setting", "fit"], sort=False)):
            color = f"C{i}"
            for kind, style in (("planned", "o-"), ("random", "s--")):
                line = group[group["path"] == kind]
                ax.errorbar(line["seconds"], line["mean_error_percent"], yerr=line["sd_over_seeds"], fmt=style,
                            color=color, capsize=3, label=f"{kind}, {setting}, fit: {fit}")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([10, 20, 40, 60, 180])
        ax.set_xticklabels(["10", "20", "40", "60", "180"])
        ax.set_xlabel("robot time [s]")
        ax.set_ylabel("mean relative RMS test error over joints [%]")
        ax.set_title(f"{name}: test error on the random test path of seed {TEST_SEED}", fontsize=9)
        ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    fig.tight_layout()
    save_figure(fig, path)


def report(kept: dict[str, dict], args) -> None:
    from gfid_moo.atomic import write_text_atomic
    from gfid_moo.study.analysis import write_frame

    start = time.perf_counter()
    runs = list(kept.values())
    table = errors_table([row for run in runs for row in run["rows"]])
    machine = f"{platform.machine()}, python {platform.python_version()}"
    write_frame(table, args.out / "errors", title=f"classical fit, mean relative RMS test error over joints [%] "
                                                    f"(mean and sd over {args.seeds} seeds; {machine})")
    plans = pd.DataFrame([{"arm": r["arm"], "setting": r["setting"], "planning_s": r["planning_s"],
                           **{k: v for k, v in r["plan"]["chosen"].items()},
                           **{k: v for k, v in r["plan"]["check"].items() if k != "rate_hz"}} for r in runs])
    write_frame(plans, args.out / "plans", title=f"plans: gfid-moo excite --duration 20 --seed 0 --friction (the "
                                                   f"setting's fit terms), {args.evals} evaluations, checked at 1 kHz "
                                                   f"({machine})")
    targets = {}
    for name in dict.fromkeys(r["arm"] for r in runs):
        part = table[(table["arm"] == name) & (table["setting"] == "simulate") & (table["fit"] == "viscous")]
        planned = float(part[(part["path"] == "planned") & (part["seconds"] == 20)]["mean_error_percent"].iloc[0])
        random = float(part[(part["path"] == "random") & (part["seconds"] == 60)]["mean_error_percent"].iloc[0])
        targets[name] = {"planned_20_s": planned, "random_60_s": random, "met": planned <= random}
    figure(table, args.out / "errors.png")
    summary = {"targets": targets, "seeds": args.seeds,
               "evals": args.evals, "workers": args.workers, "machine": machine,
               "cases": {f"{r['arm']}_{r['setting']}": {"planning_s": r["planning_s"], "total_s": r["total_s"]}
                         for r in runs}}
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(table.to_string(float_format=lambda v: f"{v:.4g}"))
    print(json.dumps(targets, indent=1))
    print(f"{time.perf_counter() - start:.1f} s")


def options(parser) -> None:
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)


def simulate_last(name: str) -> bool:
    return name.endswith("_simulate")


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("excitation", __doc__, ROOT / "results" / "excitation", cases=arm_settings,
                     settings=case_settings, run=run_case, report=report, evals=12_000, options=options,
                     isolation="pool", order=simulate_last)


if __name__ == "__main__":
    sys.exit(study().main())
