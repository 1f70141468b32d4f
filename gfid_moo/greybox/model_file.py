"""Identified models as readable JSON: structure, constants and, per FLS, its inputs, MFs and rules."""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gfid_moo.atomic import json_text, write_text_atomic
from gfid_moo.fuzzy import TSKLayout, TSKPopulation
from gfid_moo.fuzzy.layout import MAX_MFS
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout, FuzzyGreyBoxModel
from gfid_moo.greybox.rigid_body import RigidBody, embedded_spec, urdf_digest
from gfid_moo.greybox.structure import GreyBoxStructure, StructureError
from gfid_moo.errors import GfidMooError, UsageError
from gfid_moo.schema import entry, read, write


FORMAT = "gfid_moo.fuzzy_greybox_model/1"
EQUATION = "D(q) = constant + scale * FLS(x), x = 2 (q - q_lower) / (q_upper - q_lower) - 1"


class ModelFileError(GfidMooError, ValueError):
    """A model file that is corrupt, incomplete or does not fit the data it is used with."""


@dataclass(frozen=True, kw_only=True)
class MembershipEntry:
    input: str = entry("the input the MF is on: q_j or dq_j")
    mf: int = entry("which of the input's MFs, from 1", low=1)
    centre: float = entry("the Gaussian's centre, on the input scaled to [-1, 1]")
    spread: float = entry("the Gaussian's spread, on the scaled input")


@dataclass(frozen=True, kw_only=True)
class RuleEntry:
    premise: dict[str, int] = entry("the MF (from 1) of each input of the FLS", key="if")
    weight: float = entry("the rule's weight")
    then: dict[str, float] = entry("the first-order consequent: bias and one coefficient per input")


@dataclass(frozen=True, kw_only=True)
class FLSEntry:
    scale: float = entry("the FLS's output times scale is added to the constant")
    inputs: list[str] = entry("the inputs the FLS depends on")
    mfs: list[MembershipEntry] = entry("the MFs switched on")
    rules: list[RuleEntry] = entry("the active rules")


@dataclass(frozen=True, kw_only=True)
class FunctionEntry:
    constant: float = entry("the unknown's constant (eq. 5)")
    fls: FLSEntry | None = entry("its FLS term, or null", default=None)


@dataclass(frozen=True, kw_only=True)
class URDFEntry:
    name: str | None = entry("the URDF's name (default: the backbone's robot)", default=None, omit_none=True)
    text: str = entry("the URDF itself")
    sha256: str = entry("the digest of text")
    locked_joints: list[str] = entry("joints locked in the backbone", default=[])


@dataclass(frozen=True, kw_only=True)
class RigidBodyEntry:
    robot: str = entry("the backbone's robot: a name of gfid_moo.robots or a URDF")
    columns: list[int] = entry("its base columns of the rigid-body regressor (the B_i)", nonempty=True, low=0)
    parameters: list[str] = entry("the inertial parameters of those columns", default=[])
    urdf: URDFEntry | None = entry("the URDF, so that no file is needed", default=None, omit_none=True)


@dataclass(frozen=True, kw_only=True)
class StructureEntry:
    label: str = entry("the structure's name", default="model")
    n_joints: int = entry("joints p", low=1)
    velocity_terms: str = entry("independent or christoffel (eq. 3)", default="independent")
    unknowns: list[str] = entry("the unknowns D_i of eqs. (1)-(3)", nonempty=True)
    rigid_body: RigidBodyEntry | None = entry("the rigid-body backbone, if any", default=None, omit_none=True)
    fls_only: list[str] | None = entry("unknowns without a constant (residual terms)", default=None, omit_none=True)


@dataclass(frozen=True, kw_only=True)
class InputsEntry:
    joints: list[str] = entry("the FLS inputs shared by the candidates", nonempty=True)
    q_lower: list[float] = entry("each joint's lower limit of the scaling to [-1, 1]", nonempty=True)
    q_upper: list[float] = entry("each joint's upper limit", nonempty=True)
    mfs_per_input: list[int] = entry("MFs per input", nonempty=True, low=1, high=MAX_MFS)
    per_candidate: dict[str, list[str]] | None = entry("each candidate's own inputs", default=None, omit_none=True)
    dq_lower: list[float] | None = entry("each joint's lower velocity limit of the scaling", default=None,
                                         omit_none=True)
    dq_upper: list[float] | None = entry("each joint's upper velocity limit", default=None, omit_none=True)


@dataclass(frozen=True, kw_only=True)
class ModelFile:
    """A model file: eq. (1)-(3)'s unknowns, each a constant plus an optional FLS term."""

    format: str = entry(f"always {FORMAT}")
    equation: str = entry("how a function is evaluated", default=EQUATION)
    structure: StructureEntry = entry("the grey-box structure")
    fls_candidates: list[str] = entry("the unknowns that may have an FLS", nonempty=True)
    inputs: InputsEntry = entry("the FLS inputs")
    functions: dict[str, FunctionEntry] = entry("each unknown's function")
    meta: dict = entry("what the model was made from (free form)", default={})


def constant_model(structure: GreyBoxStructure, constants, q_lower, q_upper) -> FuzzyGreyBoxModel:
    """The constants-only model of eq. (5) (no FLS candidates) as a FuzzyGreyBoxModel, e.g. to save it.

    q_lower, q_upper (p,) are the joint ranges written to the model file (the data's, for lsq).
    """
    constants = np.asarray(constants, dtype=float)
    if constants.shape != (structure.n_unknowns,):
        raise UsageError(f"constants must have shape ({structure.n_unknowns},) for {structure.label!r}, "
                         f"got {constants.shape}")
    # The model needs one FLS candidate (switched off): the first unknown that may be one.
    candidates = [structure.index(name) for name in structure.fls_candidates][:1]
    if not candidates:
        raise UsageError(f"structure {structure.label!r} has only friction and base-parameter unknowns; "
                         "no model file for it")
    q_lower = np.asarray(q_lower, dtype=float)
    q_upper = np.asarray(q_upper, dtype=float)
    q_upper = np.where(q_upper > q_lower, q_upper, q_lower + 1.0)  # a joint that did not move: any range
    tsk = TSKLayout((1,), -np.ones(1), np.ones(1))
    layout = FuzzyGreyBoxLayout(structure, tuple(candidates), (0,), q_lower, q_upper, tsk, np.ones(1))
    shape = (1, tsk.n_inputs, tsk.kmax)
    fls = TSKPopulation(tsk, np.zeros(shape), np.ones(shape), np.zeros(shape, bool), np.zeros((1, tsk.n_rules)),
                        np.zeros((1, tsk.n_rules, tsk.n_inputs + 1)))
    return FuzzyGreyBoxModel(layout, constants.copy(), fls, np.zeros(1, bool))


def model_to_dict(model: FuzzyGreyBoxModel, meta: dict | None = None) -> dict:
    return write(model_file(model, meta))


def model_file(model: FuzzyGreyBoxModel, meta: dict | None = None) -> ModelFile:
    layout, tsk, fls = model.layout, model.layout.tsk, model.fls
    functions = {}
    candidate_of = {u: c for c, u in enumerate(layout.candidates)}
    for u, name in enumerate(layout.structure.names):
        c, term = candidate_of.get(u), None
        if c is not None and model.fls_on[c]:
            inputs = layout.input_names(c)
            relevant = fls.input_relevant[c]
            mfs = [MembershipEntry(input=inputs[i], mf=j + 1, centre=float(fls.centres[c, i, j]),
                                   spread=float(fls.spreads[c, i, j]))
                   for i in range(tsk.n_inputs) for j in range(tsk.n_mfs[i]) if fls.mf_on[c, i, j]]
            rules = []
            for rule in np.flatnonzero(fls.rule_active[c]):
                grid, cons = tsk.rule_grid[rule], fls.consequents[c, rule]
                rules.append(RuleEntry(
                    premise={inputs[i]: int(grid[i]) + 1 for i in range(tsk.n_inputs) if relevant[i]},
                    weight=float(fls.rule_weight[c, rule]),
                    then={"bias": float(cons[0]), **{inputs[i]: float(cons[i + 1])
                                                     for i in range(tsk.n_inputs) if relevant[i]}}))
            term = FLSEntry(scale=float(layout.output_scale[c]),
                            inputs=[inputs[i] for i in range(tsk.n_inputs) if relevant[i]], mfs=mfs, rules=rules)
        functions[name] = FunctionEntry(constant=float(model.constants[u]), fls=term)
    structure = layout.structure
    rigid_body = _rigid_body_entry(structure)
    return ModelFile(
        format=FORMAT,
        structure=StructureEntry(label=structure.label, n_joints=structure.n_joints,
                                 velocity_terms=structure.velocity_terms, unknowns=list(structure.names),
                                 rigid_body=rigid_body,
                                 fls_only=None if rigid_body is None else list(structure.fls_only)),
        fls_candidates=list(layout.candidate_names), inputs=_inputs_entry(layout), functions=functions,
        meta=meta or {})


def _inputs_entry(layout: FuzzyGreyBoxLayout) -> InputsEntry:
    """The FLS inputs (shared, or per candidate), their ranges and MF counts."""
    per_candidate = None if layout.candidate_inputs is None else {
        name: layout.input_names(c) for c, name in enumerate(layout.candidate_names)}
    dq = (None, None) if layout.dq_lower is None else (layout.dq_lower.tolist(), layout.dq_upper.tolist())
    return InputsEntry(joints=layout.input_names(0), q_lower=layout.q_lower.tolist(), q_upper=layout.q_upper.tolist(),
                       mfs_per_input=list(layout.tsk.n_mfs), per_candidate=per_candidate, dq_lower=dq[0],
                       dq_upper=dq[1])


def _rigid_body_entry(structure: GreyBoxStructure) -> RigidBodyEntry | None:
    """The backbone's robot and base columns (the B_i of the unknowns), if the structure has one."""
    if structure.rigid_body is None:
        return None
    urdf = structure.rigid_body.urdf()
    return RigidBodyEntry(robot=structure.rigid_body.robot if urdf is None else urdf["name"],
                          columns=list(structure.rigid_body.columns),
                          parameters=list(structure.rigid_body.column_names),
                          urdf=None if urdf is None else URDFEntry(**urdf))


def _rigid_body_of(backbone: RigidBodyEntry | None, source: str) -> RigidBody | None:
    """The backbone a model file names, checked against the robot it is rebuilt from."""
    if backbone is None:
        return None
    robot = backbone.robot
    if backbone.urdf is not None:  # the URDF travels with the model: no file needed
        if urdf_digest(backbone.urdf.text) != backbone.urdf.sha256:
            raise ModelFileError(f"{source}: key 'structure.rigid_body.urdf.text' does not match its sha256: "
                                 "the URDF in the model file was changed")
        robot = embedded_spec(backbone.urdf.name or robot, backbone.urdf.text, tuple(backbone.urdf.locked_joints))
    rigid_body = RigidBody.of(robot)
    if list(rigid_body.columns) != backbone.columns:
        raise ModelFileError(f"{source}: the base columns of robot {rigid_body.robot!r} are "
                             f"{list(rigid_body.columns)}, the model was identified with {backbone.columns}")
    return rigid_body


def _check_fls_inputs(fls: FLSEntry, allowed, source: str, where: str) -> None:
    """An FLS's "inputs" are inputs of its candidate (`allowed`), those its MFs are on and that each rule's
    "if" and "then" name."""
    inputs = set(fls.inputs)
    if not inputs <= set(allowed):
        raise ModelFileError(f"{source}: key '{where}.inputs': {sorted(inputs)} must be inputs of {list(allowed)}")
    used = {mf.input for mf in fls.mfs}
    if used != inputs:
        raise ModelFileError(f"{source}: key '{where}.inputs': {sorted(inputs)} are not the inputs of its MFs "
                             f"{sorted(used, key=str)}")
    for k, rule in enumerate(fls.rules):
        for key, part, names in (("if", rule.premise, inputs), ("then", rule.then, inputs | {"bias"})):
            if set(part) != names:
                raise ModelFileError(f"{source}: key '{where}.rules[{k}].{key}' must name {sorted(names)} "
                                     f"(the FLS's inputs), got {part!r}")


def _within(value: int, high: int, source: str, where: str) -> int:
    if not 1 <= value <= high:
        raise ModelFileError(f"{source}: key {where!r} must be an integer in [1, {high}], got {value!r}")
    return value


def model_from_dict(spec: dict, source: str = "<model>") -> FuzzyGreyBoxModel:
    if not isinstance(spec, dict) or "format" not in spec:
        raise ModelFileError(f"{source}: missing key 'format'")
    if spec["format"] != FORMAT:
        raise ModelFileError(f"{source}: format {spec['format']!r} is not {FORMAT!r}")
    file = read(ModelFile, spec, source, error=ModelFileError)
    st, inputs = file.structure, file.inputs
    try:
        structure = GreyBoxStructure.from_names(st.n_joints, st.unknowns, st.label, st.velocity_terms,
                                                _rigid_body_of(st.rigid_body, source), st.fls_only or [])
        p = structure.n_joints
        allowed = [f"q{j + 1}" for j in range(p)] + [f"dq{j + 1}" for j in range(p)]

        def signals(names, where):
            if not all(n in allowed for n in names) or len(set(names)) < len(names):
                raise ModelFileError(f"{source}: key {where!r}: {names!r} must be distinct names of {allowed}")
            return tuple(allowed.index(n) for n in names)

        shared = signals(inputs.joints, "inputs.joints")
        input_joints = tuple(j % p for j in shared)
        q_lower, q_upper = np.array(inputs.q_lower), np.array(inputs.q_upper)
        n_mfs = tuple(inputs.mfs_per_input)
        if len(n_mfs) != len(inputs.joints):  # the rule grid is their product: bounded before anything is allocated
            raise ModelFileError(f"{source}: key 'inputs.mfs_per_input': {list(n_mfs)} must be one integer in "
                                 f"[1, {MAX_MFS}] per input joint ({len(inputs.joints)})")
        names = file.fls_candidates
        if len(set(names)) < len(names):
            raise ModelFileError(f"{source}: key 'fls_candidates': {names!r} must be distinct unknown names")
        candidates = tuple(structure.index(n) for n in names)
        per_candidate = inputs.per_candidate
        candidate_inputs = (shared,) * len(names) if any(j >= p for j in shared) else None
        if per_candidate is not None:
            if sorted(per_candidate) != sorted(names):
                raise ModelFileError(f"{source}: key 'inputs.per_candidate' must give the inputs of {names}")
            candidate_inputs = tuple(signals(per_candidate[n], f"inputs.per_candidate.{n}") for n in names)
        dq_bounds = [None if b is None else np.array(b) for b in (inputs.dq_lower, inputs.dq_upper)]
        if (dq_bounds[0] is None) != (dq_bounds[1] is None) or (dq_bounds[0] is not None and not (
                dq_bounds[0].shape == dq_bounds[1].shape == (p,) and (dq_bounds[1] > dq_bounds[0]).all())):
            raise ModelFileError(f"{source}: keys 'inputs.dq_lower', 'inputs.dq_upper' must give {p} ranges, upper > lower")
        layout_names = [per_candidate[n] if per_candidate else inputs.joints for n in names]
        functions = file.functions
        missing = [n for n in structure.names if n not in functions]
        if missing:
            raise ModelFileError(f"{source}: functions miss {missing}")
        if q_lower.shape != (p,) or q_upper.shape != (p,):
            raise ModelFileError(f"{source}: q_lower/q_upper must have {p} entries")
        if not (q_upper > q_lower).all():
            raise ModelFileError(f"{source}: key 'inputs.q_upper' must exceed 'inputs.q_lower' for every joint")
        tsk = TSKLayout(n_mfs, -np.ones(len(n_mfs)), np.ones(len(n_mfs)))
        n_c, n, kmax, m = len(candidates), tsk.n_inputs, tsk.kmax, tsk.n_rules
        centres, spreads = np.zeros((n_c, n, kmax)), np.ones((n_c, n, kmax))
        mf_on = np.zeros((n_c, n, kmax), bool)
        weights, consequents = np.zeros((n_c, m)), np.zeros((n_c, m, n + 1))
        scale, fls_on = np.ones(n_c), np.zeros(n_c, bool)
        constants = np.array([functions[name].constant for name in structure.names])
        for c, u in enumerate(candidates):
            position = {name: i for i, name in enumerate(layout_names[c])}
            fls, where = functions[structure.names[u]].fls, f"functions.{structure.names[u]}.fls"
            if fls is None:
                continue
            _check_fls_inputs(fls, position, source, where)
            fls_on[c], scale[c] = True, fls.scale
            for k, mf in enumerate(fls.mfs):
                i = position[mf.input]
                j = _within(mf.mf, n_mfs[i], source, f"{where}.mfs[{k}].mf") - 1
                centres[c, i, j], spreads[c, i, j], mf_on[c, i, j] = mf.centre, mf.spread, True
            for k, rule in enumerate(fls.rules):
                index = [0] * n
                for name, j in rule.premise.items():
                    index[position[name]] = _within(j, n_mfs[position[name]], source,
                                                    f"{where}.rules[{k}].if.{name}") - 1
                flat = int(np.ravel_multi_index(index, n_mfs))
                weights[c, flat] = rule.weight
                for name, value in rule.then.items():
                    consequents[c, flat, 0 if name == "bias" else position[name] + 1] = value
        layout = FuzzyGreyBoxLayout(structure, candidates, input_joints, q_lower, q_upper, tsk, scale,
                                    candidate_inputs, *dq_bounds)
        population = TSKPopulation(tsk, centres, spreads, mf_on, weights, consequents)
        return FuzzyGreyBoxModel(layout, constants, population, fls_on)
    except ModelFileError:
        raise
    except (StructureError, KeyError, IndexError, TypeError, ValueError, AttributeError) as err:
        raise ModelFileError(f"{source}: invalid model: {type(err).__name__}: {err}") from err


def save_model(model: FuzzyGreyBoxModel, path, meta: dict | None = None) -> Path:
    """Write atomically, so an interrupted save never leaves a half-written model."""
    return write_text_atomic(path, json_text(model_to_dict(model, meta), indent=2) + "\n")


def recorded_robot(path) -> tuple[str, str] | None:
    """(key, robot) of the robot a model file records (load it with load_model first): meta.robot, the robot
    its data came from (baseline, identify of a simulated robot, the control study), else its backbone's
    (a nominal backbone may stand for drawn variants of its robot); None if it records none."""
    spec = json.loads(Path(path).read_text(encoding="utf-8"))
    meta, rigid_body = spec.get("meta"), spec["structure"].get("rigid_body")
    for key, robot in (("meta.robot", meta.get("robot") if isinstance(meta, dict) else None),
                       ("structure.rigid_body.robot", rigid_body["robot"] if rigid_body is not None else None)):
        if isinstance(robot, str):
            return key, robot
    return None


def load_model(path) -> FuzzyGreyBoxModel:
    path = Path(path)
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except OSError as err:
        raise ModelFileError(f"{path}: cannot read: {err}") from err
    except UnicodeDecodeError as err:
        raise ModelFileError(f"{path}: not UTF-8 text: {err}") from err
    except json.JSONDecodeError as err:
        raise ModelFileError(f"{path}: not valid JSON: {err}") from err
    return model_from_dict(spec, source=str(path))
