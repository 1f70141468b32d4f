"""From a problem file's settings to its problem: data, split, torque checks, reduction, fit set, constants, layout."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.data.split import contiguous_split, evenly_spaced
from gfid_moo.fuzzy import TSKLayout
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout
from gfid_moo.greybox.regressor import regressor_blocks
from gfid_moo.greybox.rigid_body import backbone_robot
from gfid_moo.greybox.structure import GreyBoxStructure, StructureError, load_structure
from gfid_moo.regression.backbone import BackboneFit, Folds, blocked_folds, fit_backbone, mark_unmeasured
from gfid_moo.regression.least_squares import ConstantModel, fit_constants
from gfid_moo.regression.reduction import ReductionResult, reduce_training_set
from gfid_moo.regression.robust import with_robust_weights
from gfid_moo.problems.definition import ProblemDefinition, ProblemFileError
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem
from gfid_moo.problems.member_fit import MemberFit


def build_problem(definition: ProblemDefinition, data: JointData | None = None,
                  test: JointData | None = None) -> "BuiltProblem":
    """The problem file's pipeline: data, split, torque checks and robust weights, the section-4 reduction,
    the fit set, the constants (or the consistent backbone), the FLS layout and the problem. Data given here
    replace the file's."""
    if data is None:
        data, default_test = definition.load_data()
        test = test if test is not None else default_test
    structure = problem_structure(definition, data.n_joints)
    split = split_parts(definition, data)
    if definition.fit_set != "reduced":  # the fit set's size is known before the reduction
        wanted = min(len(split.training), wanted_fit_samples(definition, structure))
        column_limit(definition, structure, wanted, data.n_joints)
    data = mark_unmeasured(structure, data, definition.torque_floor)
    if definition.robust != "off":
        data = with_robust_weights(structure, data, definition.robust)
    test = None if test is None else test.with_measured(data.measured)
    training, validation = data.subset(split.training), data.subset(split.validation)
    training_blocks = regressor_blocks(structure, training)
    reduction = None
    reduced = np.arange(0)
    if definition.reduce:
        constant = structure.constant_indices
        blocks = training_blocks[:, :, constant] * training.measured[None, :, None]
        reduction = reduce_training_set(blocks, sn=definition.sn, tol=definition.tol,
                                        column_names=[structure.names[u] for u in constant])
        reduced = np.sort(reduction.selected_)
    fit = training.subset(fit_set_rows(definition, structure, training.n_samples, reduced))
    refit = fit if definition.fit_set == "reduced" else training
    labelled = data.subset(np.union1d(split.training, split.validation))
    final = fit if definition.fit_set == "reduced" else labelled
    consistent = structure.rigid_body is not None and definition.backbone == "consistent"
    folds = backbone = None
    if consistent or (definition.validation_method == "cv" and definition.consequents == "lsq"):
        folds = labelled_folds(definition, labelled)
    if consistent:
        backbone = fit_backbone(structure, labelled, joint_weights=definition.joint_weights, folds=folds)
        constants = backbone.constant_model()
    else:
        weights = None if data.measured.all() else data.measured.astype(float)
        constants = fit_constants(structure, refit, blocks=training_blocks if refit is training else None,
                                  joint_weights=weights)
    layout = fuzzy_layout(definition, structure, data, training, constants, training_blocks)
    max_columns = column_limit(definition, structure, fit.n_samples, fit.n_joints)
    fixed = [u for u, unknown in enumerate(structure.unknowns) if unknown.kind == "rigid_body"] if consistent \
        else None
    problem = GreyBoxFuzzyProblem(
        layout, fit, constants.x_, consequents=definition.consequents, encoding=definition.encoding,
        n_bits=definition.bits, mutation=definition.mutation, fls_switch=definition.fls_switch,
        error_measure=definition.error,
        max_columns=max_columns, ridge=definition.ridge, error_estimate=definition.error_estimate,
        joint_weights=definition.joint_weights, label=definition.label, fixed=fixed,
    )
    members = None
    if definition.consequents == "lsq" and (definition.validation_method == "cv" or consistent):
        members = MemberFit(problem, labelled, folds, backbone, cross_validate=definition.validation_method == "cv")
    return BuiltProblem(definition, problem, data, training, validation, labelled, refit, final, test, constants,
                        reduction, folds, backbone, members)

def labelled_folds(definition: ProblemDefinition, labelled: JointData) -> Folds:
    try:
        return blocked_folds(labelled, definition.validation_folds, definition.validation_guard)
    except DataError as err:
        raise DataError(f"{err} (settings validation.folds, validation.guard of {definition.source})") from err

def split_parts(definition: ProblemDefinition, data: JointData):
    try:
        return contiguous_split(data.n_samples, definition.validation_fraction, definition.validation_segments,
                                definition.validation_guard)
    except DataError as err:
        raise DataError(f"{data.source}: {err} (settings validation.* of {definition.source})") from err

def wanted_fit_samples(definition: ProblemDefinition, structure: GreyBoxStructure) -> int:
    """Fit-set samples for the largest model allowed (or every training sample)."""
    if definition.fit_set == "all":
        return np.iinfo(np.int64).max
    return math.ceil(definition.equations_per_column * definition.max_columns / structure.n_joints)

def fit_set_rows(definition: ProblemDefinition, structure: GreyBoxStructure, n_training: int,
                 reduced: np.ndarray) -> np.ndarray:
    """Rows of the training part the GA fits on (eq. 9 per individual)."""
    if definition.fit_set == "reduced":
        return reduced
    if definition.fit_set == "all":
        return np.arange(n_training)
    spread = evenly_spaced(np.arange(n_training), max(wanted_fit_samples(definition, structure) - len(reduced), 0))
    return np.union1d(reduced, spread)

def column_limit(definition: ProblemDefinition, structure: GreyBoxStructure, n_fit: int, n_joints: int) -> int:
    """Columns a model may fit on n_fit samples; refuses a structure that does not fit at all."""
    limit = min(definition.max_columns, int(n_fit * n_joints / definition.equations_per_column))
    if len(structure.constant_indices) > limit:
        raise ProblemFileError(
            f"{definition.source}: the fit set of {n_fit} samples x {n_joints} joints allows {limit} columns at "
            f"training.equations_per_column = {definition.equations_per_column:g}, fewer than the "
            f"{len(structure.constant_indices)} constants of {structure.label!r}: give more data, a larger "
            "training.max_columns or a smaller structure")
    return limit


def problem_structure(definition: ProblemDefinition, n_joints: int) -> GreyBoxStructure:
    try:
        return load_structure(definition.structure_path, n_joints, definition.structure_robot, definition.friction,
                              definition.residuals)
    except StructureError as err:
        raise ProblemFileError(f"{definition.source}: [structure]: {err}") from err


def _named(definition: ProblemDefinition, value, allowed: list[str], key: str) -> list[str]:
    if value == "all":
        return allowed
    unknown = [v for v in value if v not in allowed]
    if unknown or isinstance(value, str):
        raise ProblemFileError(f"{definition.source}: {key} names {unknown or value!r}, allowed: {allowed} or 'all'")
    return list(value)


def fuzzy_layout(definition: ProblemDefinition, structure: GreyBoxStructure, data: JointData, training: JointData,
                 constants: ConstantModel, blocks: np.ndarray) -> FuzzyGreyBoxLayout:
    """Candidates, inputs normalised over the whole record's q range, output scales from the training part."""
    allowed = structure.fls_candidates
    named = _named(definition, definition.candidates, allowed, "fuzzy.candidates")
    candidates = tuple(structure.index(n) for n in named)
    if not candidates:
        raise ProblemFileError(f"{definition.source}: fuzzy.candidates is empty")
    p = data.n_joints
    candidate_inputs = None
    if definition.inputs == "own":
        not_offsets = [structure.names[u] for u in candidates if structure.unknowns[u].kind != "offset"]
        if not_offsets:
            raise ProblemFileError(f"{definition.source}: fuzzy.inputs = 'own' gives each offset D_i the inputs q_i, "
                                   f"dq_i; fuzzy.candidates {not_offsets} are not offsets")
        inputs = (0, p)
        candidate_inputs = tuple((structure.unknowns[u].joints[0], p + structure.unknowns[u].joints[0])
                                 for u in candidates)
    else:
        joint_names = [f"q{j + 1}" for j in range(p)]
        signal_names = joint_names + [f"dq{j + 1}" for j in range(p)]
        chosen = joint_names if definition.inputs == "all" else _named(definition, definition.inputs, signal_names,
                                                                         "fuzzy.inputs")
        inputs = tuple(signal_names.index(n) for n in chosen)
        if any(j >= p for j in inputs):
            candidate_inputs = (inputs,) * len(candidates)
    mfs = definition.mfs_per_input
    mfs = tuple(mfs) if isinstance(mfs, tuple) else (mfs,) * len(inputs)
    if len(mfs) != len(inputs):
        raise ProblemFileError(f"{definition.source}: fuzzy.mfs_per_input needs {len(inputs)} values, got {list(mfs)}")
    span = data.q.max(axis=0) - data.q.min(axis=0)
    span = np.where(span > 0, span, 1.0)
    q_lower, q_upper = data.q.min(axis=0) - 0.01 * span, data.q.max(axis=0) + 0.01 * span
    dq_span = np.where(np.ptp(data.dq, axis=0) > 0, np.ptp(data.dq, axis=0), 1.0)
    dq_lower, dq_upper = data.dq.min(axis=0) - 0.01 * dq_span, data.dq.max(axis=0) + 0.01 * dq_span
    tsk = TSKLayout(mfs, -np.ones(len(inputs)), np.ones(len(inputs)), spread_min_frac=definition.spread[0],
                    spread_max_frac=definition.spread[1])
    try:
        return FuzzyGreyBoxLayout(structure, candidates, tuple(j % p for j in inputs), q_lower, q_upper, tsk,
                                  output_scale(definition, structure, training, constants, candidates, blocks),
                                  candidate_inputs, dq_lower, dq_upper)
    except ValueError as err:
        raise ProblemFileError(f"{definition.source}: fuzzy.inputs: {err}") from err


def output_scale(definition: ProblemDefinition, structure, data, constants, candidates, blocks) -> np.ndarray:
    """Evolved consequents span consequent_range x max(|constant|, the value that explains its joint's RMS torque)."""
    scale = []
    for u in candidates:
        row = structure.unknowns[u].equation
        torque_share = np.sqrt(np.mean(data.tau[:, row] ** 2) / max(np.mean(blocks[:, row, u] ** 2), 1e-300))
        scale.append(definition.consequent_range * max(abs(constants.x_[u]), torque_share))
    return np.array(scale)


@dataclass(frozen=True, eq=False)
class BuiltProblem:
    """A problem and the data parts it was built from (none shares a sample with another)."""

    definition: ProblemDefinition
    problem: GreyBoxFuzzyProblem
    data: JointData  # the whole record
    training: JointData  # the training part
    validation: JointData  # the validation part (0 samples when validation.fraction = 0)
    labelled: JointData  # training and validation parts together (the guards left out)
    refit: JointData  # what the front's consequents are fitted on: the training part, or the reduced set
    final: JointData  # what the returned model is fitted on: training and validation parts, or the reduced set
    test: JointData | None
    constants: ConstantModel
    reduction: ReductionResult | None
    folds: Folds | None = None  # of `labelled`, for cross-validation
    backbone: BackboneFit | None = None  # the physically consistent backbone the search starts from
    members: MemberFit | None = None  # cross-validates and fits the front's members

    @property
    def fit_set(self) -> JointData:
        """The fit set the GA evaluates on."""
        return self.problem.fit_set

    @property
    def joint_range(self) -> tuple[np.ndarray, np.ndarray]:
        """(q_lower, q_upper) where models are checked: the backbone robot's ranges, else the data's."""
        rigid_body = self.problem.layout.structure.rigid_body
        if rigid_body is not None:
            robot = backbone_robot(rigid_body.robot)
            return robot.q_lower, robot.q_upper
        return self.labelled.q.min(axis=0), self.labelled.q.max(axis=0)

    def parts(self) -> dict:
        """The keyword arguments of gfid_moo.search.identify for this problem's data parts."""
        return dict(refit=self.refit, validation=self.validation, test=self.test, final=self.final,
                    members=self.members, joint_range=self.joint_range)


def load_problem(path, data: JointData | None = None, test: JointData | None = None) -> BuiltProblem:
    """Read a problem file and build its problem (on `data` when given)."""
    return build_problem(ProblemDefinition.from_toml(path), data, test)
