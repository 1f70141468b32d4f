"""The `gfid-moo` command line."""
from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from gfid_moo.data.joint_data import DataError
from gfid_moo.data.preparation import RESAMPLE_METHODS, LogOptions
from gfid_moo.greybox.structure import DEFAULT_STRUCTURE
from gfid_moo.regression.reduction import DEFAULT_SN, DEFAULT_TOL
from gfid_moo.paper import PAPER_TABLE_1
from gfid_moo.robots.robot import DEFAULT_FRICTION_EPS, DEFAULT_STRIBECK_VELOCITY
from gfid_moo.search.settings import SearchSettings
from gfid_moo.errors import GfidMooError, UsageError
from gfid_moo.data.budget import peak_memory_mib
from gfid_moo.progress import Progress

def _structure_for(args, n_joints: int):
    from gfid_moo.greybox.structure import load_structure

    return load_structure(args.structure, n_joints, args.urdf, _friction_terms(args.friction))


def _friction_terms(text: str | None) -> tuple[str, ...] | None:
    """--friction viscous,coulomb,offset as a tuple (None: the structure's own)."""
    from gfid_moo.greybox.structure import FRICTION_TERMS

    if text is None:
        return None
    terms = tuple(t.strip() for t in text.split(",") if t.strip())
    unknown = [t for t in terms if t not in FRICTION_TERMS]
    if unknown or not terms:
        raise UsageError(f"--friction must list terms of {FRICTION_TERMS} separated by commas, got {text!r}")
    return terms


def _per_joint(text: str | None, option: str):
    """--coulomb 0.5 or --coulomb 0.5,0.3,1,0.1 as a float or a list (None: not given)."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"{option} must be a number or comma-separated numbers (one per joint), got {text!r}") from None
    return values[0] if len(values) == 1 else values


def _with_friction(robot, args):
    """The robot with the nonlinear friction of --coulomb, --stribeck, --stribeck-velocity, --friction-eps."""
    changes = {name: value for name, option in (("coulomb", "--coulomb"), ("stribeck", "--stribeck"),
                                                 ("stribeck_velocity", "--stribeck-velocity"),
                                                 ("friction_eps", "--friction-eps"))
               if (value := _per_joint(getattr(args, name), option)) is not None}
    return dataclasses.replace(robot, **changes) if changes else robot


def cmd_simulate(args) -> int:
    from gfid_moo.data.files import write_joint_data
    from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_log, simulate_pid
    from gfid_moo.atomic import check_output_file
    from gfid_moo.data.files import check_data_suffix
    from gfid_moo.robots import load_robot

    check_data_suffix(check_output_file(args.out, inputs=[args.robot]))
    robot = _with_friction(load_robot(args.robot), args)
    raw = args.raw or args.jitter_ms != 0 or args.stale_fraction != 0
    rate = {}
    if args.log_rate_hz is not None:
        if not (np.isfinite(args.log_rate_hz) and args.log_rate_hz > 0):
            raise UsageError(f"--log-rate-hz must be > 0, got {args.log_rate_hz}")
        rate = {"dt_s": 1.0 / args.log_rate_hz}
    path, samples = None, args.samples if args.samples is not None else 55_000
    if args.path is not None:
        from gfid_moo.data.path_file import read_path_file

        if args.test_path:
            raise UsageError("--test-path is a random path of its own: give --path or --test-path, not both")
        path, samples = read_path_file(args.path, robot, args.samples, rate.get("dt_s", 0.005))
    start = time.perf_counter()
    if args.test_path:
        if args.spikes or args.start_transient:
            raise UsageError("--test-path is exact (noise-free, true torques): --spikes and --start-transient do not "
                             "apply")
        if raw:
            raise UsageError("--test-path is exact (noise-free, analytic ddq, true torques): --raw, --jitter-ms and "
                             "--stale-fraction do not apply; simulate a raw test log with another --seed")
        data = random_test_path(robot, n_samples=samples, seed=args.seed, **rate)
    elif raw:
        noise = NoiseModel() if not args.no_noise else NoiseModel.none()
        data = simulate_log(robot, n_samples=samples, seed=args.seed, noise=noise,
                            jitter_s=args.jitter_ms / 1000, stale_fraction=args.stale_fraction,
                            progress=Progress(f"simulate {robot.name}"), start_transient=args.start_transient,
                            path=path, **rate)
    else:
        noise = NoiseModel() if not args.no_noise else NoiseModel.none()
        data = simulate_pid(robot, n_samples=samples, seed=args.seed, noise=noise,
                            progress=Progress(f"simulate {robot.name}"), start_transient=args.start_transient,
                            path=path, **rate)
    if args.spikes:
        from gfid_moo.data.faults import with_spikes

        data = with_spikes(data, args.spikes, args.seed, args.spike_size)
    write_joint_data(data, args.out)
    seconds = time.perf_counter() - start
    kind = (f" (raw log: jitter {args.jitter_ms:g} ms, {data.meta['log']['stale_rows']} stale rows)" if raw else "")
    print(f"{args.out}: {data.n_samples} samples of {robot.name} ({data.n_joints} joints){kind}, {seconds:.1f} s")
    return 0


def _json(value, indent: int | None = None) -> str:
    from gfid_moo.atomic import json_text

    return json_text(value, indent)


def add_data_arguments(command, problem_file: bool = False) -> None:
    """The data-preparation settings of a problem file's [data] table (gfid_moo.data.preparation) as options;
    not given: the problem file's value (identify) or the setting's default."""
    defaults = {f.name: f.default for f in dataclasses.fields(LogOptions)}

    def default(name: str) -> str:
        value = defaults[name]
        shown = {None: "none", False: "off"}.get(value, value) if not isinstance(value, float) else f"{value:g}"
        return f"default: the problem file's data.{name}, else {shown}" if problem_file else f"default: {shown}"

    group = command.add_argument_group("data preparation (the [data] settings of a problem file)")
    group.add_argument("--drop-stale", action=argparse.BooleanOptionalAction, default=None,
                       help=f"drop rows repeating the previous row exactly ({default('drop_stale')})")
    group.add_argument("--resample", choices=RESAMPLE_METHODS, default=None,
                       help=f"interpolate onto t = k dt, split at gaps ({default('resample')})")
    group.add_argument("--resample-s", type=float, default=None,
                       help=f"grid step dt [s] (0: the median step; {default('resample_s')})")
    group.add_argument("--max-gap-steps", type=float, default=None,
                       help=f"a step longer than this many median steps is a gap ({default('max_gap_steps')})")
    group.add_argument("--lowpass-hz", type=float, default=None,
                       help=f"zero-phase Butterworth on q, dq, tau, ddq by central differences "
                            f"(0: Savitzky-Golay; {default('lowpass_hz')})")
    group.add_argument("--lowpass-order", type=int, default=None, help=f"Butterworth order ({default('lowpass_order')})")
    group.add_argument("--trim-edges", action=argparse.BooleanOptionalAction, default=None,
                       help=f"leave out the samples at segment ends the filter cannot estimate ({default('trim_edges')})")
    group.add_argument("--period-s", type=float, default=None,
                       help=f"decimate to this period after filtering [s] ({default('period_s')})")
    group.add_argument("--test-window", type=float, nargs=2, default=None, metavar=("START", "STOP"),
                       help=f"test part: START <= t < STOP [s] of each file, training the rest ({default('test_window')})")
    group.add_argument("--test-fraction", type=float, nargs=2, default=None, metavar=("START", "STOP"),
                       help=f"test part as fractions of each file's duration ({default('test_fraction')})")
    add_column_arguments(group, problem_file)


def add_column_arguments(group, problem_file: bool = False) -> None:
    """--columns and --time-scale: how the files name their columns and what unit their t is in."""
    where = "the problem file's data.columns, else " if problem_file else ""
    group.add_argument("--columns", default=None, metavar="MAP",
                       help="the files' column names, e.g. 't=Time,q=Position{i},dq=Velocity{i},tau=Torque{i}' "
                            f"({{i}}: the joint number; other columns are ignored; default: {where}t, q1.., dq1.., "
                            "[ddq1..], tau1..)")
    group.add_argument("--time-scale", type=float, default=None,
                       help=f"seconds per unit of the files' t, e.g. 0.001 for milliseconds (default: {where}1)")


def data_arguments(args) -> dict:
    """The data-preparation settings given on the command line (LogOptions field -> value)."""
    given = {f.name: getattr(args, f.name, None) for f in dataclasses.fields(LogOptions)}
    return {name: tuple(v) if isinstance(v, list) else v for name, v in given.items() if v is not None}


def read_data_arguments(args):
    """(data, test part or None) of args.data (one or more files), prepared as the command's options say."""
    from gfid_moo.data.files import read_experiments

    data, test = read_experiments(args.data, LogOptions(**data_arguments(args)))
    print_data_notes(data, test)
    return data, test


def print_data_notes(data, test=None) -> None:
    """What the preparation did (stale rows, resampling, gaps, filters), on stderr."""
    for note in data.meta.get("notes", []):
        print(note, file=sys.stderr)
    if test is not None:
        print(f"test part {test.meta.get('test', '')}: {test.n_samples} samples, kept apart", file=sys.stderr)


def cmd_lsq(args) -> int:
    from gfid_moo.atomic import check_output_file
    from gfid_moo.greybox.model_file import constant_model, save_model
    from gfid_moo.regression.least_squares import fit_constants

    _check_urdf_applies(args.structure, args.urdf)
    if args.out:
        check_output_file(args.out, inputs=[*args.data, args.structure, args.urdf])
        if Path(args.out).suffix.lower() != ".json":
            raise UsageError(f"{args.out}: --out writes the constant model as JSON: give a name ending in .json")
    data, _ = read_data_arguments(args)
    structure = _structure_for(args, data.n_joints)
    model = fit_constants(structure, data)
    table = model.table()
    if args.out:
        save_model(constant_model(structure, model.x_, data.q.min(axis=0), data.q.max(axis=0)), args.out,
                   meta={"command": "lsq", "data": ", ".join(args.data), "n_samples": data.n_samples,
                         "cond": model.cond_})
    if args.json:
        print(_json({
            "structure": structure.label, "n_samples": data.n_samples, "cond": model.cond_,
            "cond_unscaled": model.cond_unscaled_, "rank": model.rank_,
            "constants": {name: float(v) for name, v in zip(structure.names, model.x_)},
            "std": {name: float(v) for name, v in zip(structure.names, model.std_)},
            "residual_rms": model.residual_rms_.tolist(),
        }))
        return 0
    if set(structure.names) <= set(PAPER_TABLE_1):
        table["paper"] = [PAPER_TABLE_1[n] for n in structure.names]
    print(table.to_string(float_format=lambda v: f"{v:.6g}"))
    print(f"cond (scaled columns) = {model.cond_:.4g}, cond (raw, eq. 8) = {model.cond_unscaled_:.4g}, "
          f"{data.n_samples} samples")
    return 0


def _check_urdf_applies(structure: str | None, urdf: str | None) -> None:
    """--urdf names the backbone of structure rigid_body; refused for a structure without one."""
    from gfid_moo.greybox.structure import RIGID_BODY

    if urdf is not None and (structure or DEFAULT_STRUCTURE) != RIGID_BODY:
        raise UsageError(f"--urdf applies to structure {RIGID_BODY!r} only: structure "
                         f"{structure or DEFAULT_STRUCTURE!r} has no rigid-body backbone")


def cmd_baseline(args) -> int:
    """The URDF model, the classical fit (base parameters and friction by least squares) and the physically
    consistent fit (every body's parameters, regularised toward the URDF), side by side."""
    from gfid_moo.atomic import check_output_dir, write_text_atomic
    from gfid_moo.data.files import read_joint_data
    from gfid_moo.greybox.model_file import constant_model, save_model
    from gfid_moo.greybox.regressor import torques
    from gfid_moo.greybox.structure import load_structure
    from gfid_moo.regression.backbone import fit_backbone, mark_unmeasured, urdf_torque
    from gfid_moo.regression.least_squares import fit_constants, fit_constants_weighted
    from gfid_moo.problems.greybox_fuzzy import joint_errors

    out = check_output_dir(args.out, inputs=[*args.data, args.test, args.urdf],
                           files=("model.json", "baseline.json")) if args.out else None
    data, test = read_data_arguments(args)
    if args.test is not None:
        if test is not None:
            raise UsageError("give --test or a test window (--test-window, --test-fraction), not both")
        options = LogOptions(**{**data_arguments(args), "test_window": None, "test_fraction": None})
        test = read_joint_data(args.test, n_joints=data.n_joints, options=options, measured_torque=True)
    structure = load_structure("rigid_body", data.n_joints, args.urdf, _friction_terms(args.friction))
    before = len(data.meta.get("notes", []))
    data = mark_unmeasured(structure, data)
    for note in data.meta.get("notes", [])[before:]:
        print(note, file=sys.stderr)
    test = None if test is None else test.with_measured(data.measured)
    weighted = args.weights == "residual"
    classical = (fit_constants_weighted(structure, data, min_norm=True) if weighted else
                 fit_constants(structure, data, joint_weights=data.measured.astype(float), min_norm=True))
    consistent = fit_backbone(structure, data, joint_weights=args.weights)
    parts = {"training": data, "test": test}
    fits = {"urdf": lambda d: urdf_torque(structure, d),
            "classical": lambda d: torques(structure, d, classical.x_),
            "consistent": lambda d: torques(structure, d, consistent.x_)}
    rows = {name: {f"{part}_rel_rms_percent": joint_errors(predict(d), d).tolist()
                   for part, d in parts.items() if d is not None} for name, predict in fits.items()}
    n_constants = len(structure.constant_indices)
    summary = {"robot": args.urdf, "friction": args.friction, "weights": args.weights,
               "n_base_parameters": len(structure.rigid_body.columns), "n_unknowns": structure.n_unknowns,
               "cond": classical.cond_, "rank": classical.rank_,
               "unmeasured_torques": data.meta.get("unmeasured_torques", []),
               "samples": {"training": data.n_samples, "test": 0 if test is None else test.n_samples},
               "models": rows, "consistent": consistent.report(),
               **rows["consistent"]}  # the errors of model.json
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        ranges = (data.q.min(axis=0), data.q.max(axis=0))
        meta = {"command": "baseline", "data": ", ".join(args.data), "robot": args.urdf}
        save_model(constant_model(structure, consistent.x_, *ranges), out / "model.json",
                   meta={**meta, "fit": "consistent", "physical_parameters": consistent.physical_parameters()})
        save_model(constant_model(structure, classical.x_, *ranges), out / "classical_model.json",
                   meta={**meta, "fit": "classical"})
        write_text_atomic(out / "baseline.json", _json(summary) + "\n")
    if args.json:
        print(_json(summary))
        return 0
    rank = "" if classical.rank_ == n_constants else \
        f", rank {classical.rank_} < {n_constants}: the minimum-norm solution"
    print(f"{args.urdf}: {summary['n_base_parameters']} base parameters + friction ({args.friction}), "
          f"{structure.n_unknowns} unknowns, cond {classical.cond_:.4g}{rank}; "
          f"{'plain least squares' if args.weights == 'none' else 'joints weighted by 1 / RMS residual'}")
    report = consistent.report()
    labels = {"urdf": "URDF model, no fit", "classical": "classical fit (least squares)",
              "consistent": f"consistent fit (gamma {report['gamma']:.3g}, held-out error "
                            f"{100 * report['cv_error']:.3g} +- {100 * report['cv_spread']:.2g} % over "
                            f"{report['folds']} folds)"}
    for name, row in rows.items():
        print(f"  {labels[name]}")
        for key, values in row.items():
            shown = " ".join("no measurement" if not np.isfinite(v) else f"{v:.3g}" for v in values)
            print(f"    {key.split('_')[0]:8s} relative RMS error per joint [%]: {shown}")
    undetermined = report["undetermined"]
    if undetermined:
        first = ", ".join(f"{w:+.2f} {n}" for n, w in undetermined[0]["combination"].items())
        print(f"  the data leave {len(undetermined)} combinations of the constants to the URDF's values "
              f"(the least determined: {first}; all in baseline.json)")
    return 0


def cmd_reduce(args) -> int:
    from gfid_moo.data.files import write_joint_data
    from gfid_moo.greybox.regressor import regressor_blocks
    from gfid_moo.atomic import check_output_file
    from gfid_moo.data.files import check_data_suffix
    from gfid_moo.greybox.regressor import check_enough_rows
    from gfid_moo.regression.reduction import reduce_training_set, warm_up

    _check_urdf_applies(args.structure, args.urdf)
    if args.out:
        check_data_suffix(check_output_file(args.out, inputs=[*args.data, args.structure, args.urdf]))
    data, _ = read_data_arguments(args)
    structure = _structure_for(args, data.n_joints)
    check_enough_rows(structure, data)
    blocks = regressor_blocks(structure, data)
    warm_up_seconds = warm_up()
    result = reduce_training_set(blocks, sn=args.sn, tol=args.tol, column_names=structure.names)
    if args.out:
        write_joint_data(data.subset(np.sort(result.selected_)), args.out)
    summary = {
        "n_samples_in": data.n_samples, "n_selected": len(result.selected_), "cond": result.cond_,
        "cond_unscaled": result.cond_unscaled_, "stop_reason": result.stop_reason_,
        "seconds": result.seconds_, "warm_up_seconds": warm_up_seconds, "structure": structure.label,
        "selected": [int(i) for i in result.selected_],
    }
    if args.json:
        print(_json(summary))
    else:
        print(f"{data.n_samples} -> {summary['n_selected']} samples, cond {result.cond_:.4g} "
              f"(stopped: {result.stop_reason_}), {result.seconds_:.2f} s" + (f", written to {args.out}" if args.out else ""))
    return 0


def cmd_identify(args) -> int:
    from gfid_moo.atomic import check_output_dir, write_text_atomic
    from gfid_moo.data.files import write_table
    from gfid_moo.greybox.model_file import save_model
    from gfid_moo.search.identify import identify, member_errors
    from gfid_moo.problems.definition import ProblemDefinition
    from gfid_moo.problems.pipeline import build_problem

    start = time.perf_counter()
    definition = ProblemDefinition.from_toml(args.problem)
    if args.urdf is not None:
        definition = dataclasses.replace(definition, structure_robot=args.urdf)
    definition = _with_data_arguments(definition, args)
    _check_urdf_applies(definition.structure, args.urdf)
    out = check_output_dir(args.out, inputs=[args.problem, args.test, *_definition_files(definition)],
                           files=("pareto.csv", "model.json", "summary.json", "checkpoint/settings.json",
                                  "checkpoint/state.pkl", "checkpoint/front.csv"))
    search = SearchSettings.from_arguments(args)
    checkpoint = _identify_checkpoint(args, definition, out)
    data, test = definition.read_data(args.data, args.test) if args.data else (None, None)
    if args.test and not args.data:
        test = definition.read_test(args.test)
    built = build_problem(definition, data, test)
    print_data_notes(built.data, built.test if definition.log_options().has_test_part else None)
    problem = built.problem
    n_reduced = 0 if built.reduction is None else len(built.reduction.selected_)
    print(f"{built.data.n_samples} samples: training part {built.training.n_samples}, validation "
          f"{built.validation.n_samples}, reduced set {n_reduced}, GA fit set {built.fit_set.n_samples} "
          f"(at most {problem.max_columns} columns), refit on {built.refit.n_samples}; "
          f"{problem.consequents} consequents, {problem.encoding} encoding, {problem.n_var} variables",
          file=sys.stderr)
    result = identify(built, search, verbose=not args.quiet, checkpoint=checkpoint)
    out.mkdir(parents=True, exist_ok=True)
    write_table(result.pareto_table(), out / "pareto.csv")
    fitted_on = built.members.data if built.members is not None and built.members.chooses else built.refit
    constants_only = member_errors([problem.constant_model()], {
        "training": fitted_on, "validation": built.validation, "test": built.test}).iloc[0]
    if result.chosen_on == "cross-validation":
        fitted = (f"training, test: every member fitted on the training and validation parts ({fitted_on.n_samples} "
                  f"samples); validation: its errors on {built.folds.n_held} folds, each held out of the fit once")
    else:
        fitted = ("training, validation: refitted on the training part; test: the model file, refitted "
                  f"on {built.final.n_samples} samples (training and validation parts)")
    chosen = {"F": result.F[result.chosen].tolist(), "fls": result.model.fls_names,
              "rule": f"fewest MFs + rules within {search.rel_tol:.0%} of the best {result.chosen_on} error, "
                      "with a positive definite mass matrix",
              "errors": fitted, "mass_matrix": None if result.mass_matrix is None else result.mass_matrix.as_dict()}
    if result.fallback:
        chosen["fallback"] = result.fallback
    row = result.errors.iloc[result.chosen]
    if "cv_error_percent" in row:
        chosen.update(cv_error_percent=float(row["cv_error_percent"]), cv_spread_percent=float(row["cv_spread_percent"]))
    errors = result.chosen_errors()
    chosen.update({f"{part}_rel_rms_percent": values for part, values in errors.items()})
    summary = {
        "problem": definition.label, "algorithm": search.algorithm, "seed": search.seed, "n_eval": result.n_eval,
        "samples": {"data": built.data.n_samples, "training": built.training.n_samples,
                    "validation": built.validation.n_samples, "reduced": n_reduced, "fit": built.fit_set.n_samples,
                    "refit": built.refit.n_samples, "final": built.final.n_samples,
                    "test": 0 if built.test is None else built.test.n_samples},
        "unmeasured_torques": built.data.meta.get("unmeasured_torques", []),
        "robust": built.data.meta.get("robust", {"loss": "off"}),
        "max_columns": problem.max_columns,
        "chosen": chosen,
        "constants_only": {f"{part}_rel_rms_percent": [float(constants_only[c]) for c in constants_only.index
                                                       if c.startswith(f"{part}_")] for part in errors},
    }
    if built.backbone is not None:
        summary["backbone"] = built.backbone.report()
        if built.members is not None and result.fallback is None:
            summary["chosen"]["physical_parameters"] = built.members.physical_parameters(result.X[result.chosen])
    if definition.data_file is None and definition.data_files is None:  # simulated: a model of this robot
        summary["robot"] = definition.robot
    save_model(result.model, out / "model.json", meta=dict(summary))
    summary["seconds"] = {"search": round(result.seconds, 2), "total": round(time.perf_counter() - start, 2)}
    summary["peak_memory_mib"] = round(peak_memory_mib(), 1)
    write_text_atomic(out / "summary.json", _json(summary, indent=2) + "\n")
    checkpoint.remove()  # the outputs are written
    print(_json(summary, indent=2))
    return 0


def _with_data_arguments(definition, args):
    """The problem definition with the command line's data files and data-preparation options in place of its own."""
    changes = data_arguments(args)
    if args.data:
        changes.update(data_file=None, data_files=tuple(args.data))
    if args.test and (definition.log_options().has_test_part or "test_window" in changes or "test_fraction" in changes):
        raise UsageError("give --test or a test window (--test-window, --test-fraction, data.test_*), not both")
    if "test_window" in changes or "test_fraction" in changes:
        changes.update(test_file=None, test_window=changes.get("test_window"), test_fraction=changes.get("test_fraction"))
    if not changes:
        return definition
    definition = dataclasses.replace(definition, **changes)
    definition.validate()
    return definition


def _definition_files(definition) -> list:
    """The files a problem definition reads (data, test, structure file, the backbone's URDF), or names."""
    return [definition.data_file, definition.test_file, *(definition.data_files or ()), definition.structure_path,
            definition.structure_robot]


def _identify_checkpoint(args, definition, out: Path):
    """The checkpoint OUT/checkpoint of this run: the settings a resumed run must share (the problem
    file, every data file, the structure file and the backbone's URDF by content, the backbone's robot,
    algorithm, seed, budget, population size, library versions).
    One of other settings is refused (CheckpointError), or removed with --restart."""
    import pymoo

    import gfid_moo
    from gfid_moo.greybox.structure import RIGID_BODY
    from gfid_moo.robots import robot_identity
    from gfid_moo.search.checkpoint import Checkpoint, file_digest, search_key

    files = {"problem": args.problem, "data": args.data[0] if args.data else None, "test": args.test,
             "problem data.file": definition.data_file, "problem data.test_file": definition.test_file}
    files.update({f"data.files {i}": path for i, path in enumerate(definition.data_files or (), 1)
                  if path not in files.values()})
    files["structure file"] = definition.structure_path
    settings = {f"{name} sha256": file_digest(path) for name, path in files.items() if path and Path(path).is_file()}
    if definition.structure == RIGID_BODY:  # --urdf or the problem file's: built robots by name, URDFs by content
        settings["structure.robot"] = list(robot_identity(definition.structure_robot) or [definition.structure_robot])
    if definition.log_options().changed():
        settings["data preparation"] = repr(definition.log_options())
    settings.update(search_key(args.algorithm, args.seed, args.n_evals, args.pop_size),
                    versions=f"gfid_moo {gfid_moo.__version__}, pymoo {pymoo.__version__}")
    checkpoint = Checkpoint(out / "checkpoint", settings)
    if args.restart:
        checkpoint.remove()
    checkpoint.check()
    if checkpoint.exists():
        print(f"resuming from the checkpoint in {checkpoint.folder}", file=sys.stderr)
    return checkpoint


def cmd_predict(args) -> int:
    import pandas as pd

    from gfid_moo.data.files import read_joint_data, write_table
    from gfid_moo.greybox.model_file import load_model

    from gfid_moo.atomic import check_output_file
    from gfid_moo.data.files import MAX_ABS, check_data_suffix
    from gfid_moo.problems.greybox_fuzzy import relative_rms_percent

    check_data_suffix(check_output_file(args.out, inputs=[args.model, args.data]))
    model = load_model(args.model)
    data = read_joint_data(args.data, n_joints=model.layout.structure.n_joints, require_torque=False)
    try:
        with np.errstate(over="ignore", invalid="ignore"):  # refused below
            tau = model.predict(data)
    except (ValueError, IndexError, TypeError) as err:  # a model file whose parts do not fit together
        raise DataError(f"{args.model}: cannot predict with this model on {args.data}: {err}") from err
    bad = ~(np.abs(tau) <= MAX_ABS)  # beyond it, the error's squares overflow
    if bad.any():
        row, joint = np.argwhere(bad)[0]
        raise DataError(f"{args.data}: row {row}: the model {args.model} predicts a non-finite tau{joint + 1} "
                        f"or one beyond {MAX_ABS:.0e} ({tau[row, joint]:.6g})")
    frame = pd.DataFrame({"t": data.t_s, **{f"tau{j + 1}": tau[:, j] for j in range(tau.shape[1])}})
    write_table(frame, args.out)
    line = f"{args.out}: predicted torques for {data.n_samples} samples"
    if data.meta.get("torque") not in ("absent", "constant"):  # compare only where tau is measured
        errors = relative_rms_percent(tau, data.tau)
        line += "; relative RMS error against the file's tau: " + ", ".join(
            f"tau{j + 1} {e:.3g}%" for j, e in enumerate(errors))
    print(line)
    return 0


def cmd_control(args) -> int:
    """Track a path the model was not trained on: the PID alone, with the model's feedforward, with the true model's."""
    from gfid_moo.control import CONTROL_RATE_HZ
    from gfid_moo.control.comparison import compare_model_files

    files = {"model": args.model, **({"constants": args.constants} if args.constants else {})}
    comparison = compare_model_files(args.robot, files, args.out, args.path, args.seed, args.duration,
                                     noise=not args.no_noise, progress=Progress(f"control {args.robot}"))
    report, table, robot, out = comparison.report, comparison.table, comparison.task.robot, Path(args.out)
    if args.json:
        print(_json(report))
        return 0
    kind = "noise-free" if args.no_noise else "the data generation's sensor noise"
    print(f"{robot.name}: {args.path} path (seed {args.seed}), {args.duration:g} s at {CONTROL_RATE_HZ:g} Hz "
          f"(zero-order hold, explicit midpoint), {kind}; {comparison.seconds:.1f} s")
    print(table.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for name, ratio in report["ratios"].items():
        print(f"{name}: RMS error {ratio['worst_pid_over_model']:.3g}x below the PID alone, "
              f"{ratio['worst_model_over_true']:.3g}x the true model's (worst joint)")
    print(f"written to {out}: tracking.csv, tracking.json, tracking.png")
    return 0


def cmd_excite(args) -> int:
    """Plan the experiment (gfid_moo.search.excite): the most informative trajectory that meets every constraint."""
    from gfid_moo.search.excite import excite_from_arguments

    return excite_from_arguments(args, _per_joint(args.ddq_max, "--ddq-max"), _friction_terms(args.friction))


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gfid-moo", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    simulate = sub.add_parser("simulate", help="generate PID-controlled robot data along an exciting path")
    simulate.add_argument("--robot", default="scara",
                          help="scara | vertical_arm | random_scara:SEED | random_vertical_arm:SEED | ur5 | panda | "
                               "double_pendulum | asr_twodof | PATH.urdf")
    simulate.add_argument("--samples", type=int, default=None,
                          help="samples to log (default 55,000; with --path: the whole file)")
    simulate.add_argument("--path", default=None,
                          help="track this path file (t, q, dq, [ddq]; e.g. written by excite) instead of a random "
                               "path; it must start at rest within the robot's ranges")
    simulate.add_argument("--seed", type=int, default=0)
    simulate.add_argument("--out", required=True, help="FILE.csv or FILE.parquet")
    simulate.add_argument("--no-noise", action="store_true", help="no measurement noise")
    simulate.add_argument("--test-path", action="store_true", help="the random test path: noise-free, true torques")
    simulate.add_argument("--log-rate-hz", type=float, default=None,
                          help="logging rate (default: every 5 ms); the control rate (1 kHz) must be a multiple")
    simulate.add_argument("--raw", action="store_true",
                          help="write the log as a logger does: unfiltered noisy t, q, dq, tau, no ddq")
    simulate.add_argument("--jitter-ms", type=float, default=0.0,
                          help="log sample k at k / rate + U(-J/2, J/2) ms, J < the logging period (a raw log)")
    simulate.add_argument("--stale-fraction", type=float, default=0.0,
                          help="this share of the rows written twice, exactly (a raw log)")
    simulate.add_argument("--coulomb", default=None,
                          help="Coulomb friction tau_c tanh(dq / eps) [N m | N]: a value or one per joint, "
                               "comma-separated (default 0)")
    simulate.add_argument("--stribeck", default=None,
                          help="Stribeck bump (tau_s - tau_c) exp(-(dq / v_s)^2) tanh(dq / eps): tau_s - tau_c "
                               "(default 0)")
    simulate.add_argument("--stribeck-velocity", default=None,
                          help=f"v_s [rad/s | m/s] (default {DEFAULT_STRIBECK_VELOCITY:g})")
    simulate.add_argument("--spikes", type=float, default=0.0, metavar="FRACTION",
                          help="torque spikes at this share of the rows, drawn at random: every joint's torque there "
                               "offset by +-SIZE times its RMS torque (default 0)")
    simulate.add_argument("--spike-size", type=float, default=10.0, metavar="SIZE",
                          help="a spike's size in the joint's RMS torque (default 10)")
    simulate.add_argument("--start-transient", action="store_true",
                          help="no warm-up: the log starts at rest at the path's start and the torque steps at t = 0")
    simulate.add_argument("--friction-eps", default=None,
                          help=f"eps of tanh(dq / eps) [rad/s | m/s] (default {DEFAULT_FRICTION_EPS:g})")
    simulate.set_defaults(run=cmd_simulate)

    for name, run, text in (("lsq", cmd_lsq, "the constant model by SVD least squares (Table 1)"),
                            ("reduce", cmd_reduce, "greedy SVD reduction of the training set (section 4)")):
        command = sub.add_parser(name, help=text)
        command.add_argument("data", nargs="+", help="joint data file(s) (.csv or .parquet), one experiment each")
        add_data_arguments(command)
        command.add_argument("--structure", default=None,
                             help=f"{DEFAULT_STRUCTURE} (default) | generic | scara_paper | scara_lagrangian | "
                                  "scara_coriolis | rigid_body (needs --urdf) | FILE.toml")
        command.add_argument("--urdf", default=None, help="robot name or URDF file of the rigid_body backbone")
        command.add_argument("--friction", default=None,
                             help="friction terms to add, e.g. viscous,coulomb,offset (default: the structure's)")
        command.add_argument("--json", action="store_true", help="print one JSON object")
        command.set_defaults(run=run)
        if name == "lsq":
            command.add_argument("--out", default=None, help="write the constant model (MODEL.json, for predict)")
        if name == "reduce":
            command.add_argument("--sn", type=float, default=DEFAULT_SN, help="condition-number bound S_n")
            command.add_argument("--tol", type=float, default=DEFAULT_TOL, help="singular-value change tolerance")
            command.add_argument("--out", default=None, help="write the selected samples to this data file")
    baseline = sub.add_parser("baseline", help="the classical fit: URDF base parameters + friction by least squares")
    baseline.add_argument("data", nargs="+", help="training data file(s) (.csv or .parquet), one experiment each")
    baseline.add_argument("--urdf", required=True, help="robot name (e.g. panda) or URDF file")
    baseline.add_argument("--friction", default="viscous,coulomb,offset", help="friction terms, comma separated")
    baseline.add_argument("--weights", choices=("none", "residual"), default="none",
                          help="none: plain least squares (default); residual: each joint's equations divided by "
                               "its RMS residual under the plain fit, then fitted again (weighted least squares)")
    baseline.add_argument("--test", default=None, help="test data file (kept apart)")
    baseline.add_argument("--out", default=None, help="output folder: baseline.json and model.json (for predict)")
    baseline.add_argument("--json", action="store_true", help="print one JSON object")
    add_data_arguments(baseline)
    baseline.set_defaults(run=cmd_baseline)

    identify = sub.add_parser("identify", help="evolve the fuzzy grey-box model (section 5)")
    identify.add_argument("data", nargs="*", default=None,
                          help="training data file(s), one experiment each (default: as the problem says)")
    add_data_arguments(identify, problem_file=True)
    identify.add_argument("--problem", required=True, help="problem definition, e.g. problems/scara.toml")
    identify.add_argument("--test", default=None, help="test data file (default: the problem's test path)")
    identify.add_argument("--urdf", default=None,
                          help="robot name or URDF file of a rigid_body structure (default: structure.robot)")
    SearchSettings.add_arguments(identify)
    identify.add_argument("--out", required=True, help="output folder: pareto.csv, model.json, summary.json; "
                                                       "OUT/checkpoint while running (resumed on a restart)")
    identify.add_argument("--restart", action="store_true",
                          help="discard a checkpoint in OUT/checkpoint instead of resuming from it")
    identify.add_argument("--quiet", action="store_true")
    identify.set_defaults(run=cmd_identify)

    predict = sub.add_parser("predict", help="torques of an identified model on a data file")
    predict.add_argument("model", help="model.json written by identify or lsq --out")
    predict.add_argument("data", help="joint data file with the model's joints (tau columns optional)")
    predict.add_argument("--out", required=True, help="PRED.csv or PRED.parquet (t, tau1..taup)")
    predict.set_defaults(run=cmd_predict)

    control = sub.add_parser("control", help="track a path the model was not trained on: PID alone, with the "
                                             "model's feedforward, with the true model's (1 kHz)")
    control.add_argument("model", help="model.json written by identify, lsq --out or baseline --out")
    control.add_argument("--robot", required=True, help="robot name or URDF file (the one the model is of)")
    control.add_argument("--constants", default=None, help="a constants-only model file, compared beside")
    control.add_argument("--path", choices=("test", "fourier"), default="test",
                         help="test: the random test path of --seed (simulate --test-path); fourier: a fresh "
                              "excitation path of --seed (default: test)")
    control.add_argument("--seed", type=int, default=1, help="seed of the path and the sensor noise (default 1)")
    control.add_argument("--duration", type=float, default=20.0, help="path length [s] (default 20)")
    control.add_argument("--no-noise", action="store_true",
                         help="noise-free sensors (default: the data generation's sensor noise on q and dq)")
    control.add_argument("--out", required=True, help="output folder: tracking.csv, tracking.json, tracking.png")
    control.add_argument("--json", action="store_true", help="print one JSON object")
    control.set_defaults(run=cmd_control)

    from gfid_moo.problems import excitation as plan
    from gfid_moo.robots.limits import DEFAULT_DDQ_MAX, PUBLISHED_DDQ_MAX
    from gfid_moo.search.excite import DEFAULT_EVALS, DEFAULT_POP

    excite = sub.add_parser("excite", help="plan the experiment: rest-to-rest Fourier trajectories within the URDF's "
                                           "limits, free of collisions, informative for the classical fit")
    excite.add_argument("--urdf", required=True, help="robot name (ur5, panda) or URDF file")
    excite.add_argument("--duration", type=float, required=True, help="experiment length [s]: whole periods")
    excite.add_argument("--harmonics", type=int, default=None,
                        help=f"harmonics per joint (default {plan.DEFAULT_HARMONICS})")
    excite.add_argument("--base-hz", type=float, default=None,
                        help=f"base frequency [Hz] (default: the fewest whole periods of at most {plan.MAX_PERIOD_S:g} s)")
    excite.add_argument("--margin", type=float, default=None,
                        help=f"share of every limit kept free (default {plan.DEFAULT_MARGIN:g})")
    excite.add_argument("--clearance", type=float, default=None,
                        help=f"least distance between convex hulls of the collision meshes [m] (default "
                             f"{plan.DEFAULT_CLEARANCE_M:g})")
    excite.add_argument("--ddq-max", default=None,
                        help=f"acceleration limit [rad/s^2 | m/s^2]: a value or one per joint (a URDF has none; default: "
                             f"the maker's for {', '.join(PUBLISHED_DDQ_MAX)}, else {DEFAULT_DDQ_MAX['revolute']:g} | "
                             f"{DEFAULT_DDQ_MAX['prismatic']:g})")
    excite.add_argument("--friction", default=None,
                        help="friction columns of the classical fit the experiment is for (default "
                             "viscous,coulomb,offset)")
    excite.add_argument("--algorithm", default="nsga2", help="nsga2 | agemoea2 | smsemoa (the trade-off)")
    excite.add_argument("--choose", choices=("expected_error", "log_det"), default="expected_error",
                        help="most informative: the lowest expected test error of the classical fit (default) or the "
                             "largest log det (D-optimal); the search refines the front's end by it")
    excite.add_argument("--evals", type=int, default=None, help=f"budget of evaluations (default {DEFAULT_EVALS})")
    excite.add_argument("--pop-size", type=int, default=None, help=f"(default {DEFAULT_POP})")
    excite.add_argument("--seed", type=int, default=0)
    excite.add_argument("--out", required=True,
                        help="trajectory file (.csv, .csv.gz, .parquet: t, q, dq, ddq at 1 kHz); beside it "
                             "NAME_front.csv, NAME_front.png and NAME.json")
    excite.add_argument("--quiet", action="store_true", help="no progress lines")
    excite.set_defaults(run=cmd_excite)

    from gfid_moo.study.runner import add_study_arguments, cmd_study

    study = sub.add_parser("study", help="run a study definition (problems x algorithms x seeds) and analyse it")
    add_study_arguments(study)
    study.set_defaults(run=cmd_study)
    return parser


def main(argv=None) -> int:
    import signal
    import threading

    from gfid_moo.atomic import Terminated, raise_terminated

    args = build_parser().parse_args(argv)
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, raise_terminated)  # finally blocks (temporary files) run
    try:
        return args.run(args)
    except (GfidMooError, OSError) as err:  # the user's input or the file system; anything else is a bug
        print(f"gfid-moo {args.command}: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"gfid-moo {args.command}: interrupted (SIGINT)", file=sys.stderr)
        return 128 + signal.SIGINT
    except Terminated:
        print(f"gfid-moo {args.command}: terminated (SIGTERM)", file=sys.stderr)
        return 128 + signal.SIGTERM
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
