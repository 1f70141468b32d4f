"""Control study: is the identified model good for control?

    python studies/control.py [--out results/control] [--evals 10000]

Cases: the paper's SCARA twice, with problems/scara.toml (the Lagrangian structure with FLSs) and with
problems/scara_backbone.toml (the rigid-body backbone of the nominal SCARA plus FLS terms), and
example-robot-data's double pendulum and UR5 (6 joints) with their problem files; training data as the
problem files make it (PID run, 55,000 samples, seed 0, sensor noise; both SCARA cases the same data).
Each is identified in its own process as studies/generalisation.py does (NSGA-II, population 100, seed 0)
and kept in OUT/runs/CASE/ (model.json: the chosen model; constants.json: the problem's constants-only
model; case.json); a case whose settings and package code did not change is not run again. "The chosen
SCARA model" is the better identified of the two SCARA cases, by the worst joint's identification test error (the random test
path of seed 1; the tracked path is another); the SCARA targets apply to it, and both are reported.
Then `gfid-moo control` tracks a 20 s random test path (the test stream of seed PATH_SEED, which no
identification uses) at 1 kHz with the PID alone, with each model's feedforward and with the true
model's: with the data generation's sensor noise (OUT/CASE/, the targets) and noise-free
(OUT/CASE_noise_free/); each report is kept in its folder's kept.json. Targets (worst joint's RMS tracking
error): the chosen model at least TARGETS[robot] times below the PID alone and within WITHIN_TRUE[robot] times
of the true model.
"""
from __future__ import annotations

import contextlib
import json
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
CASES = {"scara": ("scara", "scara.toml"), "scara_backbone": ("scara", "scara_backbone.toml"),
         "double_pendulum": ("double_pendulum", "double_pendulum.toml"), "ur5": ("ur5", "ur5.toml")}  # robot, problem
TARGETS = {"scara": 10.0, "double_pendulum": 5.0}  # per robot: the PID alone's RMS error over the model's, at least
WITHIN_TRUE = {"scara": 2.0}  # per robot: the model's RMS error over the true model's, at most (the double
# pendulum's ratio is reported without one: its model error is the estimation variance the torque noise leaves)
PATH_SEED = 100
DURATION_S = 20.0


def settings(name: str, args) -> dict:
    from gfid_moo.study.kept import RESULTS_VERSION, file_digest

    robot, problem = CASES[name]
    return {"problem": problem, "robot": robot, "evals": args.evals, "algorithm": "nsga2", "seed": 0,
            "problem_digest": file_digest(ROOT / "problems" / problem), "results_version": RESULTS_VERSION}


def chosen_cases(cases: dict) -> dict[str, str]:
    """Per robot, the case whose chosen model has the lowest worst-joint identification test error."""
    best = {}
    for name, case in cases.items():
        robot = case["settings"]["robot"]
        if robot not in best or max(case["chosen_test_percent"]) < max(cases[best[robot]]["chosen_test_percent"]):
            best[robot] = name
    return best


def identify_case(name: str, args) -> dict:
    """Build, identify, write the chosen and the constants-only model beside the case's run file."""
    from threadpoolctl import threadpool_limits

    from gfid_moo.greybox.model_file import save_model
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem
    from gfid_moo.search.identify import Heartbeat, identify, member_errors
    from gfid_moo.search.settings import SearchSettings

    start, evals, folder = time.perf_counter(), args.evals, case_file(args.out, name).parent
    definition = replace(ProblemDefinition.from_toml(ROOT / "problems" / CASES[name][1]), label=name)
    with threadpool_limits(1):
        built = build_problem(definition)
        problem = built.problem
        result = identify(built, SearchSettings(n_evals=evals), callback=Heartbeat(name, evals))
        constants = problem.constant_model()
        constants_test = member_errors([constants], {"test": built.test}).iloc[0].tolist()
    case = {"fls": result.model.fls_names, "chosen_test_percent": result.chosen_errors()["test"],
            "constants_test_percent": constants_test, "seconds": round(time.perf_counter() - start, 1)}
    meta = {"study": "control", **settings(name, args)}
    save_model(result.model, folder / "model.json", meta=meta)
    save_model(constants, folder / "constants.json", meta={"study": "control", "constants_only": True, **meta})
    return case  # kept in case.json, written last: the case is complete


def case_file(out: Path, name: str) -> Path:
    return out / "runs" / name / "case.json"


def control(name: str, runs: Path, out: Path, noise_free: bool, fresh: bool) -> dict:
    """The tracking report of the case's models (as `gfid-moo control` makes it), kept in out/kept.json with the
    settings it depends on (the case's identification, the models' bytes, the control options)."""
    from gfid_moo.control.comparison import OUTPUTS, compare_model_files
    from gfid_moo.progress import Progress
    from gfid_moo.study.kept import file_digest, keep_run, kept_run

    options = ["--robot", CASES[name][0], "--path", "test", "--seed", str(PATH_SEED), "--duration", str(DURATION_S)]
    options += ["--no-noise"] if noise_free else []
    settings = {"case": json.loads((runs / "case.json").read_text())["settings"], "options": options,
                "models": {f: file_digest(runs / f) for f in ("model.json", "constants.json")}}
    record = kept_run(out / "kept.json", settings, fresh)
    if record is not None and all((out / f).exists() for f in OUTPUTS):
        return record["report"]
    files = {f: str(repository_path(runs / f"{f}.json")) for f in ("model", "constants")}
    with contextlib.chdir(ROOT):  # the report names the model files relative to the repository
        comparison = compare_model_files(CASES[name][0], files, out, "test", PATH_SEED, DURATION_S,
                                         noise=not noise_free, progress=Progress(f"control {name}"))
    return keep_run(out / "kept.json", settings, {"report": comparison.report})["report"]


def repository_path(path: Path) -> Path:
    """path relative to the repository when it lies inside it (absolute otherwise)."""
    path = Path(path).resolve()
    return path.relative_to(ROOT) if path.is_relative_to(ROOT) else path


def rows(name: str, report: dict, noise: str) -> list[dict]:
    out = []
    for controller, figures in report["controllers"].items():
        for j, unit in enumerate(report["units"]["error"]):
            out.append({"case": name, "robot": CASES[name][0], "noise": noise, "controller": controller, "joint": j + 1,
                        "rms_error": figures["rms_error"][j], "max_error": figures["max_error"][j],
                        "unit": unit, "rms_torque": figures["rms_torque"][j],
                        "torque_unit": report["units"]["torque"][j]})
    return out


def report(cases: dict[str, dict], args) -> None:
    from gfid_moo.atomic import write_text_atomic
    from gfid_moo.study.analysis import write_frame

    start = time.perf_counter()
    chosen = chosen_cases(cases)
    table, ratio_rows = [], []
    summary = {"path": {"kind": "test", "seed": PATH_SEED, "duration_s": DURATION_S}, "control_rate_hz": 1000.0,
               "evals": args.evals, "chosen": chosen, "targets": {}, "cases": {}}
    for name, case in cases.items():
        robot = CASES[name][0]
        reports = {noise: control(name, args.out / "runs" / name,
                                  args.out / (name if noise == "sensor" else f"{name}_noise_free"),
                                  noise == "noise-free", args.fresh)
                   for noise in ("sensor", "noise-free")}
        targeted_case = robot in TARGETS and chosen[robot] == name
        for noise, report in reports.items():
            table += rows(name, report, noise)
            for controller, ratio in report["ratios"].items():
                targeted = targeted_case and controller == "model" and noise == "sensor"
                ratio_rows.append({"case": name, "robot": robot, "chosen": chosen[robot] == name, "noise": noise,
                                   "controller": controller, "pid_over_model": ratio["worst_pid_over_model"],
                                   "model_over_true": ratio["worst_model_over_true"],
                                   "target_pid_over_model": TARGETS[robot] if targeted else float("nan"),
                                   "target_model_over_true": WITHIN_TRUE.get(robot, float("nan")) if targeted
                                   else float("nan")})
        ratios = reports["sensor"]["ratios"]
        entry = {"robot": robot, "problem": case["settings"]["problem"], "chosen": chosen[robot] == name,
                 "fls": case["fls"], "identification_seconds": case["seconds"],
                 "chosen_test_percent": case["chosen_test_percent"],
                 "constants_test_percent": case["constants_test_percent"],
                 "ratios": {noise: report["ratios"] for noise, report in reports.items()}}
        if targeted_case:
            lower, near = ratios["model"]["worst_pid_over_model"], ratios["model"]["worst_model_over_true"]
            entry["target"] = {"pid_over_model_at_least": TARGETS[robot],
                               "model_over_true_at_most": WITHIN_TRUE.get(robot)}
            summary["targets"][robot] = {"case": name, "pid_over_model": bool(lower >= TARGETS[robot]),
                                         "within_true": bool(near <= WITHIN_TRUE[robot]) if robot in WITHIN_TRUE
                                         else None}
        summary["cases"][name] = entry
    frame = pd.DataFrame(table)
    write_frame(frame, args.out / "tracking",
                title=f"Tracking a 20 s test path at 1 kHz: per joint RMS and max |q - q_d|, RMS torque "
                      f"({platform.machine()}, python {platform.python_version()})")
    write_frame(pd.DataFrame(ratio_rows), args.out / "ratios",
                title="Worst joint's RMS tracking error: the PID alone's over the model's (at least the target) "
                      "and the model's over the true model's (at most the target)")
    summary["targets_met"] = all(t["pid_over_model"] and t["within_true"] is not False  # None: no such target
                                 for t in summary["targets"].values())
    write_text_atomic(args.out / "summary.json", json.dumps(summary, indent=2) + "\n")
    print(pd.DataFrame(ratio_rows).to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(json.dumps(summary["targets"], indent=1))
    print(f"{time.perf_counter() - start:.1f} s")


def study():
    from gfid_moo.study.cases import CaseStudy

    return CaseStudy("control: identify", __doc__, ROOT / "results" / "control", cases=list(CASES),
                     settings=settings, run=identify_case, report=report, isolation="process", script=__file__,
                     run_file=case_file)


if __name__ == "__main__":
    sys.exit(study().main())
