"""Problem definitions (TOML files in problems/): data, split, structure, reduction, fit set, FLS limits,
encoding, mode. Every setting is one field of `ProblemDefinition`: its TOML key, type, allowed values and
default are written there once, and the reader, the checks and the pipeline (gfid_moo.problems.pipeline) take them
from it."""
from __future__ import annotations

import inspect
import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.data.preparation import RESAMPLE_METHODS, LogOptions
from gfid_moo.fuzzy.layout import MAX_MFS
from gfid_moo.greybox.structure import DEFAULT_STRUCTURE, FRICTION_TERMS, RESIDUALS
from gfid_moo.regression.backbone import DEFAULT_FOLDS, DEFAULT_GUARD, DEFAULT_TORQUE_FLOOR
from gfid_moo.regression.reduction import DEFAULT_SN, DEFAULT_TOL
from gfid_moo.regression.robust import ROBUST_LOSSES
from gfid_moo.problems.greybox_fuzzy import (
    CONSEQUENT_MODES, ENCODINGS, ERROR_ESTIMATES, ERROR_MEASURES, JOINT_WEIGHTS, MUTATIONS, GreyBoxFuzzyProblem,
)
from gfid_moo.toml_file import check_type, read_toml
from gfid_moo.errors import GfidMooError

FIT_SETS = ("sized", "reduced", "all")
VALIDATION_METHODS = ("cv", "split")
BACKBONE_FITS = ("consistent", "least_squares")
LOG_DEFAULTS = {f.name: f.default for f in fields(LogOptions)}  # the [data] preparation settings, as LogOptions
PROBLEM_DEFAULTS = {name: p.default for name, p in inspect.signature(GreyBoxFuzzyProblem).parameters.items()}


class ProblemFileError(GfidMooError, ValueError):
    """A problem definition that cannot be used, naming the file and the key."""


def setting(key: str, default, types, choices=None, doc: str = ""):
    """A field of ProblemDefinition read from TOML key `key` ("table.name"), of `types`, one of `choices`."""
    types = types if isinstance(types, tuple) else (types,)
    return field(default=default, metadata={"key": key, "types": types, "choices": choices, "doc": doc})


@dataclass(frozen=True)
class ProblemDefinition:
    """What to identify and how; the defaults are the project's recommended settings."""

    label: str = setting("label", "problem", str, doc="names outputs; default: the file's stem")
    robot: str | None = setting("data.robot", "scara", str, doc="simulate this robot (unless data.file)")
    data_file: str | None = setting("data.file", None, str, doc="training data file, relative to the problem file")
    test_file: str | None = setting("data.test_file", None, str, doc="test data file (kept apart)")
    samples: int = setting("data.samples", 55_000, int, doc="simulated training samples")
    test_samples: int = setting("data.test_samples", 10_000, int, doc="samples of the simulated test path")
    seed: int = setting("data.seed", 0, int, doc="simulation seed (the test path uses seed + 1)")
    noise: bool = setting("data.noise", True, bool, doc="measurement noise on the simulated data")
    data_files: tuple[str, ...] | None = setting("data.files", None, list,
                                                 doc="training data files, one experiment each, as one training set")
    drop_stale: bool = setting("data.drop_stale", LOG_DEFAULTS["drop_stale"], bool,
                               doc="drop rows that repeat the previous row exactly (all columns, or all but t)")
    resample: str = setting("data.resample", LOG_DEFAULTS["resample"], str, RESAMPLE_METHODS,
                            doc="interpolate onto a uniform grid, split at gaps; off: the file must be uniform")
    resample_s: float = setting("data.resample_s", LOG_DEFAULTS["resample_s"], float,
                                doc="grid step [s]; 0: the median step rounded to 1 us")
    max_gap_steps: float = setting("data.max_gap_steps", LOG_DEFAULTS["max_gap_steps"], float,
                                   doc="a step longer than this many median steps is a gap")
    lowpass_hz: float = setting("data.lowpass_hz", LOG_DEFAULTS["lowpass_hz"], float,
                                doc="zero-phase Butterworth cutoff on q, dq, tau [Hz]; 0: Savitzky-Golay")
    lowpass_order: int = setting("data.lowpass_order", LOG_DEFAULTS["lowpass_order"], int,
                                 doc="Butterworth order (applied forward and backward)")
    period_s: float = setting("data.period_s", LOG_DEFAULTS["period_s"], float,
                              doc="decimate to this period after filtering [s]; 0: keep the step")
    test_window: tuple[float, float] | None = setting("data.test_window", LOG_DEFAULTS["test_window"], list,
                                                      doc="[start, stop) s of each file's t: the test part")
    test_fraction: tuple[float, float] | None = setting("data.test_fraction", LOG_DEFAULTS["test_fraction"], list,
                                                        doc="[start, stop) of each file's duration: the test part")
    columns: dict | None = setting("data.columns", LOG_DEFAULTS["columns"], dict,
                                   doc="the files' column names, e.g. { t = \"Time\", q = \"Position{i}\", "
                                       "dq = \"Velocity{i}\", tau = \"Torque{i}\" } ({i}: the joint number)")
    trim_edges: bool = setting("data.trim_edges", LOG_DEFAULTS["trim_edges"], bool,
                               doc="leave out the samples at each segment's ends that the low-pass or the derivative "
                                   "cannot estimate (counted in the notes)")
    time_scale: float = setting("data.time_scale", LOG_DEFAULTS["time_scale"], float,
                                doc="seconds per unit of the files' t (e.g. 0.001 for a t in ms)")
    validation_fraction: float = setting("validation.fraction", 0.2, float,
                                         doc="share of the data held out for choosing the model")
    validation_segments: int = setting("validation.segments", 2, int, doc="contiguous stretches it is split into")
    validation_guard: int = setting("validation.guard", DEFAULT_GUARD, int,
                                    doc="samples dropped each side of a stretch (filter support)")
    validation_method: str = setting("validation.method", "cv", str, VALIDATION_METHODS,
                                     doc="cv: choose the model on the mean held-out error of blocked cross-validation "
                                         "(one fold per file with 3 files or more, else validation.folds stretches); "
                                         "split: on the validation part")
    validation_folds: int = setting("validation.folds", DEFAULT_FOLDS, int,
                                    doc="contiguous stretches of a log held out in turn (fewer than 3 files)")
    structure: str = setting("structure.name", DEFAULT_STRUCTURE, str,
                             doc="structure name or file; rigid_body: the backbone of structure.robot")
    structure_robot: str | None = setting("structure.robot", None, str,
                                          doc="robot name or URDF file of the rigid_body backbone; "
                                              "default: data.robot where the file names one")
    residuals: str | None = setting("structure.residuals", None, str, RESIDUALS,
                                    doc="rigid_body only: inertia = the D_ik(q) as FLS-only residual terms")
    friction: tuple[str, ...] | None = setting("structure.friction", None, list,
                                               doc=f"friction terms added per joint, of {FRICTION_TERMS}; "
                                                   "default: the structure's own (rigid_body: all)")
    reduce: bool = setting("reduction.enabled", True, bool, doc="section-4 reduction of the training part")
    sn: float = setting("reduction.sn", DEFAULT_SN, float, doc="S_n, section 4")
    tol: float = setting("reduction.tol", DEFAULT_TOL, float, doc="singular-value tolerance, section 6")
    fit_set: str = setting("training.fit_set", "sized", str, FIT_SETS,
                           doc="sized: reduced set + evenly spaced samples, sized for max_columns; "
                               "reduced: the section-4 set only (the paper); all: every training sample")
    equations_per_column: float = setting("training.equations_per_column", 10.0, float,
                                          doc="fit-set equations (samples x joints) per fitted column")
    max_columns: int = setting("training.max_columns", 200, int, doc="most columns one model may fit")
    candidates: tuple[str, ...] | str = setting("fuzzy.candidates", "all", (list, str))
    inputs: tuple[str, ...] | str = setting("fuzzy.inputs", "all", (list, str),
                                            doc="'all' (q1..qp), names of q_j and dq_j (velocities: offsets D_i "
                                                "only), or 'own': each offset D_i an FLS of q_i and dq_i")
    mfs_per_input: tuple[int, ...] | int = setting("fuzzy.mfs_per_input", 2, (int, list))
    spread: tuple[float, float] = setting("fuzzy.spread", (0.05, 1.0), list)
    consequent_range: float = setting("fuzzy.consequent_range", 0.5, float)
    fls_switch: bool = setting("fuzzy.fls_switch", PROBLEM_DEFAULTS["fls_switch"], bool)
    encoding: str = setting("encoding.type", PROBLEM_DEFAULTS["encoding"], str, ENCODINGS)
    bits: int = setting("encoding.bits", PROBLEM_DEFAULTS["n_bits"], int)
    mutation: str = setting("encoding.mutation", PROBLEM_DEFAULTS["mutation"], str, MUTATIONS,
                            doc="bit flips of Gray-coded searches: expressed = only bits that change the model; "
                                "bitflip = every bit at 1 / n_var (the paper)")
    consequents: str = setting("identification.consequents", PROBLEM_DEFAULTS["consequents"], str,
                               CONSEQUENT_MODES)
    error: str = setting("identification.error", PROBLEM_DEFAULTS["error_measure"], str, ERROR_MEASURES)
    ridge: float = setting("identification.ridge", PROBLEM_DEFAULTS["ridge"], float)
    error_estimate: str = setting("identification.error_estimate", PROBLEM_DEFAULTS["error_estimate"], str,
                                 ERROR_ESTIMATES)
    backbone: str = setting("identification.backbone", "consistent", str, BACKBONE_FITS,
                            doc="rigid_body only: consistent = every body's inertial parameters, armature and "
                                "friction, physically consistent, regularised toward the URDF (strength by "
                                "cross-validation), the search fitting the other unknowns to what it leaves; "
                                "least_squares = the base parameters by least squares in every fit")
    robust: str = setting("identification.robust", "reject", str, ROBUST_LOSSES,
                          doc="reject: every fit leaves out each equation whose residual under a Huber fit of the "
                              "constants is an outlier (a glitch, spike or transient), the others weighed alike; "
                              "tukey: Tukey's biweight of that residual; off: all alike")
    torque_floor: float = setting("data.torque_floor", DEFAULT_TORQUE_FLOOR, float,
                                  doc="on a backbone, a torque column whose standard deviation over the data is "
                                      "below this share of the URDF model's there holds no measurement")
    joint_weights: str = setting("identification.joint_weights", PROBLEM_DEFAULTS["joint_weights"], str, JOINT_WEIGHTS,
                                 doc="least-squares consequents: each joint's equations weighed by 1 / its RMS "
                                     "residual under the constants (residual), as the error weighs the joint "
                                     "(error), or alike (none)")
    source: str = field(default="<defaults>", compare=False)

    @classmethod
    def settings(cls) -> dict[str, "field"]:
        """TOML key -> dataclass field of every setting."""
        return {f.metadata["key"]: f for f in fields(cls) if "key" in f.metadata}

    @classmethod
    def from_toml(cls, path) -> "ProblemDefinition":
        path = Path(path)
        spec = read_toml(path, ProblemFileError, "problem")
        values = {"source": str(path), "label": path.stem}
        known = cls.settings()
        tables = {key.split(".")[0] for key in known if "." in key}
        for key, value in _flatten(spec, tables, str(path)):
            if key not in known:
                raise ProblemFileError(f"{path}: unknown key {key!r} (known: {', '.join(sorted(known))})")
            value = check_type(value, known[key].metadata["types"], f"{path}: {key}", ProblemFileError)
            values[known[key].name] = tuple(value) if isinstance(value, list) else value
        if ("data_file" in values or "data_files" in values) and "robot" not in values:
            values["robot"] = None
        files = values.get("data_files")
        if files is not None:
            if not files or not all(isinstance(f, str) for f in files):
                raise ProblemFileError(f"{path}: data.files must be a non-empty list of file names, got {list(files)!r}")
            values["data_files"] = tuple(_relative(f, path) for f in files)
        for name in ("data_file", "test_file"):
            if values.get(name) is not None:
                values[name] = _relative(values[name], path)
        if values.get("structure_robot") is None and "robot" in spec.get("data", {}):
            values["structure_robot"] = values["robot"]  # the file's robot, never the default one
        robot = values.get("structure_robot")
        if robot is not None and Path(robot).suffix.lower() == ".urdf":
            values["structure_robot"] = _relative(robot, path)
        definition = cls(**values)
        definition.validate()
        return definition

    def validate(self) -> None:
        src = self.source
        for key, f in self.settings().items():
            value, choices = getattr(self, f.name), f.metadata["choices"]
            if choices is not None and value is not None and value not in choices:
                raise ProblemFileError(f"{src}: {key} must be one of {choices}, got {value!r}")
            if isinstance(value, float) and not math.isfinite(value):
                raise ProblemFileError(f"{src}: {key} must be finite, got {value!r}")
        checks = (
            (self.robot is not None or self.data_file is not None or self.data_files is not None,
             "[data] needs robot, file or files"),
            (self.data_file is None or self.data_files is None, "give data.file or data.files, not both"),
            (self.samples >= 10 and self.test_samples >= 10, "data.samples and data.test_samples must be >= 10"),
            (0 <= self.validation_fraction < 0.9, "validation.fraction must be in [0, 0.9)"),
            (self.validation_segments >= 1 and self.validation_guard >= 0,
             "validation.segments must be >= 1 and validation.guard >= 0"),
            (self.validation_folds >= 2, f"validation.folds must be >= 2, got {self.validation_folds}"),
            (0 <= self.torque_floor < 1, f"data.torque_floor must be in [0, 1), got {self.torque_floor}"),
            (self.sn > 1 and self.tol >= 0, "reduction.sn must be > 1 and reduction.tol >= 0"),
            (self.equations_per_column >= 1, "training.equations_per_column must be >= 1"),
            (self.max_columns >= 1, "training.max_columns must be >= 1"),
            (self.fit_set != "reduced" or self.reduce, "training.fit_set = 'reduced' needs reduction.enabled"),
            (len(self.spread) == 2 and all(isinstance(s, (int, float)) for s in self.spread)
             and 0 < self.spread[0] < self.spread[1], f"fuzzy.spread must be [min, max] with 0 < min < max, "
                                                       f"got {list(self.spread)}"),
            (1 <= self.bits <= 32, f"encoding.bits must be in [1, 32], got {self.bits}"),
            (self.ridge >= 0, f"identification.ridge must be >= 0, got {self.ridge}"),
            (self.consequent_range > 0, "fuzzy.consequent_range must be > 0"),
            (self.friction is None or all(t in FRICTION_TERMS for t in self.friction),
             f"structure.friction must list terms of {FRICTION_TERMS}, got {self.friction!r}"),
            (all(isinstance(m, int) and not isinstance(m, bool) and 1 <= m <= MAX_MFS
                 for m in np.atleast_1d(np.array(self.mfs_per_input, dtype=object))),
             f"fuzzy.mfs_per_input must be integers in [1, {MAX_MFS}], got {self.mfs_per_input!r}"),
        )
        for ok, message in checks:
            if not ok:
                raise ProblemFileError(f"{src}: {message}")
        self._validate_log_options()

    def _validate_log_options(self) -> None:
        """The data-preparation settings: their own checks (LogOptions), and where they apply."""
        try:
            options = self.log_options()
        except DataError as err:
            raise ProblemFileError(f"{self.source}: data.{err}") from None
        if options.has_test_part and self.test_file is not None:
            raise ProblemFileError(f"{self.source}: give data.test_file or a test window "
                                   "(data.test_window, data.test_fraction), not both")

    def log_options(self) -> LogOptions:
        """The [data] table's preparation settings (gfid_moo.data.preparation)."""
        return LogOptions(**{name: getattr(self, name) for name in LOG_DEFAULTS})

    def read_data(self, files, test_file=None) -> tuple[JointData, JointData | None]:
        """(training data, test part or None) of data files prepared as the [data] table says: the test
        part is `test_file`, or the test window of the files."""
        from gfid_moo.data.files import read_experiments

        data, test = read_experiments(files, self.log_options())
        if test_file is not None:
            test = self.read_test(test_file, data.n_joints)
        return data, test

    def read_test(self, path, n_joints: int | None = None) -> JointData:
        """A test file prepared as the training files (without a test window)."""
        from gfid_moo.data.files import read_joint_data

        return read_joint_data(path, n_joints=n_joints, measured_torque=True,
                               options=replace(self.log_options(), test_window=None, test_fraction=None))

    def load_data(self) -> tuple[JointData, JointData | None]:
        """(data, test path or None) as the definition says."""
        if self.data_file is not None or self.data_files is not None:
            return self.read_data([self.data_file] if self.data_file is not None else list(self.data_files),
                                  self.test_file)
        from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
        from gfid_moo.robots import load_robot

        changed = self.log_options().changed()
        if changed:  # a problem file for logs given on the command line may set them
            raise ProblemFileError(f"{self.source}: data.{changed[0]} prepares data files (data.file, data.files, "
                                   "or files given to identify), not the simulated robot")
        robot = load_robot(self.robot)
        noise = NoiseModel() if self.noise else NoiseModel.none()
        data = simulate_pid(robot, n_samples=self.samples, seed=self.seed, noise=noise)
        test = random_test_path(robot, n_samples=self.test_samples, seed=self.seed + 1)
        return data, test

    @property
    def structure_path(self) -> str:
        """structure.name; a relative .toml file is taken relative to the problem file."""
        name = self.structure
        if name.endswith(".toml") and not Path(name).is_absolute() and self.source != "<defaults>":
            name = str(Path(self.source).parent / name)
        return name

def _flatten(spec: dict, tables: set[str], source: str):
    for key, value in spec.items():
        if isinstance(value, dict):
            if key not in tables:
                raise ProblemFileError(f"{source}: unknown table [{key}] (known: {', '.join(sorted(tables))})")
            for sub, sub_value in value.items():
                yield f"{key}.{sub}", sub_value
        elif key in tables:
            raise ProblemFileError(f"{source}: [{key}] must be a table")
        else:
            yield key, value


def _relative(value: str, path: Path) -> str:
    candidate = Path(value)
    return str(candidate if candidate.is_absolute() else (path.parent / candidate))
