"""Identified models as readable JSON: structure, constants and, per FLS, its inputs, MFs and rules."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gfid_moo.atomic import json_text, write_text_atomic
from gfid_moo.fuzzy import TSKLayout, TSKPopulation
from gfid_moo.fuzzy.layout import MAX_MFS
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout, FuzzyGreyBoxModel
from gfid_moo.greybox.rigid_body import RigidBody, embedded_spec, urdf_digest
from gfid_moo.greybox.structure import GreyBoxStructure, StructureError
from gfid_moo.errors import GfidMooError, UsageError


FORMAT = "gfid_moo.fuzzy_greybox_model/1"


class ModelFileError(GfidMooError, ValueError):
    """A model file that is corrupt, incomplete or does not fit the data it is used with."""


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
    layout, tsk, fls = model.layout, model.layout.tsk, model.fls
    functions = {}
    candidate_of = {u: c for c, u in enumerate(layout.candidates)}
    for u, name in enumerate(layout.structure.names):
        entry = {"constant": float(model.constants[u]), "fls": None}
        c = candidate_of.get(u)
        if c is not None and model.fls_on[c]:
            inputs = layout.input_names(c)
            relevant = fls.input_relevant[c]
            mfs = [
                {"input": inputs[i], "mf": j + 1, "centre": float(fls.centres[c, i, j]),
                 "spread": float(fls.spreads[c, i, j])}
                for i in range(tsk.n_inputs) for j in range(tsk.n_mfs[i]) if fls.mf_on[c, i, j]
            ]
            rules = []
            for rule in np.flatnonzero(fls.rule_active[c]):
                grid = tsk.rule_grid[rule]
                cons = fls.consequents[c, rule]
                rules.append({
                    "if": {inputs[i]: int(grid[i]) + 1 for i in range(tsk.n_inputs) if relevant[i]},
                    "weight": float(fls.rule_weight[c, rule]),
                    "then": {"bias": float(cons[0]), **{inputs[i]: float(cons[i + 1])
                                                        for i in range(tsk.n_inputs) if relevant[i]}},
                })
            entry["fls"] = {"scale": float(layout.output_scale[c]),
                            "inputs": [inputs[i] for i in range(tsk.n_inputs) if relevant[i]],
                            "mfs": mfs, "rules": rules}
        functions[name] = entry
    return {
        "format": FORMAT,
        "equation": "D(q) = constant + scale * FLS(x), x = 2 (q - q_lower) / (q_upper - q_lower) - 1",
        "structure": {"label": layout.structure.label, "n_joints": layout.structure.n_joints,
                      "velocity_terms": layout.structure.velocity_terms, "unknowns": layout.structure.names,
                      **_rigid_body_entry(layout.structure)},
        "fls_candidates": layout.candidate_names,
        "inputs": _inputs_entry(layout),
        "functions": functions,
        "meta": meta or {},
    }


def _inputs_entry(layout: FuzzyGreyBoxLayout) -> dict:
    """The FLS inputs (shared, or per candidate), their ranges and MF counts."""
    entry = {"joints": layout.input_names(0), "q_lower": layout.q_lower.tolist(), "q_upper": layout.q_upper.tolist(),
             "mfs_per_input": list(layout.tsk.n_mfs)}
    if layout.candidate_inputs is not None:
        entry["per_candidate"] = {name: layout.input_names(c) for c, name in enumerate(layout.candidate_names)}
    if layout.dq_lower is not None:
        entry.update(dq_lower=layout.dq_lower.tolist(), dq_upper=layout.dq_upper.tolist())
    return entry


def _rigid_body_entry(structure: GreyBoxStructure) -> dict:
    """The backbone's robot and base columns (the B_i of the unknowns), if the structure has one."""
    if structure.rigid_body is None:
        return {}
    urdf = structure.rigid_body.urdf()
    entry = {"robot": structure.rigid_body.robot if urdf is None else urdf["name"],
             "columns": list(structure.rigid_body.columns), "parameters": list(structure.rigid_body.column_names)}
    if urdf is not None:
        entry["urdf"] = urdf
    return {"rigid_body": entry, "fls_only": list(structure.fls_only)}


def _rigid_body_of(st: dict, source: str) -> RigidBody | None:
    """The backbone a model file names, checked against the robot it is rebuilt from."""
    entry = st.get("rigid_body")
    if entry is None:
        return None
    robot = _string(_require(entry, "robot", source), source, "structure.rigid_body.robot")
    urdf = entry.get("urdf")
    if urdf is not None:  # the URDF travels with the model: no file needed
        text = _require(urdf, "text", source)
        if not isinstance(text, str) or urdf_digest(text) != _require(urdf, "sha256", source):
            raise ModelFileError(f"{source}: key 'structure.rigid_body.urdf.text' does not match its sha256: "
                                 "the URDF in the model file was changed")
        locked = urdf.get("locked_joints", [])
        if not isinstance(locked, list) or not all(isinstance(n, str) for n in locked):
            raise ModelFileError(f"{source}: key 'structure.rigid_body.urdf.locked_joints' must list joint names")
        robot = embedded_spec(str(urdf.get("name", robot)), text, tuple(locked))
    rigid_body = RigidBody.of(robot)
    columns = [_integer(c, source, "structure.rigid_body.columns") for c in _list(entry, "columns", source,
                                                                                  "structure.rigid_body.columns")]
    if list(rigid_body.columns) != columns:
        raise ModelFileError(f"{source}: the base columns of robot {rigid_body.robot!r} are "
                             f"{list(rigid_body.columns)}, the model was identified with {entry['columns']}")
    return rigid_body


def _require(mapping, key, where):
    if not isinstance(mapping, dict) or key not in mapping:
        raise ModelFileError(f"{where}: missing key {key!r}")
    return mapping[key]


def _list(mapping, key, source, where) -> list:
    value = _require(mapping, key, source)
    if not isinstance(value, list) or not value:
        raise ModelFileError(f"{source}: key {where!r} must be a non-empty list, got {value!r}")
    return value


def _number(value, source: str, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):  # json: true is a bool, "5.43" a string
        raise ModelFileError(f"{source}: key {where!r} must be a number, got {value!r}")
    return float(value)


def _integer(value, source: str, where: str, low: int | None = None, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or (low is not None and not low <= value <= high):
        bounds = "" if low is None else f" in [{low}, {high}]"
        raise ModelFileError(f"{source}: key {where!r} must be an integer{bounds}, got {value!r}")
    return value


def _string(value, source: str, where: str) -> str:
    if not isinstance(value, str):
        raise ModelFileError(f"{source}: key {where!r} must be a string, got {value!r}")
    return value


def _strings(values, source: str, where: str) -> list:
    if not isinstance(values, list):
        raise ModelFileError(f"{source}: key {where!r} must be a list of names, got {values!r}")
    return [_string(v, source, where) for v in values]


def _numbers(values: list, source: str, where: str) -> np.ndarray:
    return np.array([_number(v, source, where) for v in values], dtype=float)


def _check_fls_inputs(fls: dict, allowed, source: str, where: str) -> None:
    """An FLS's "inputs" are inputs of its candidate (`allowed`), those its MFs are on and that each rule's
    "if" and "then" name."""
    missing = [key for key in ("inputs", "mfs", "rules") if key not in fls]
    if missing:
        raise ModelFileError(f"{source}: missing key '{where}.{missing[0]}'")
    inputs = set(_strings(fls["inputs"], source, f"{where}.inputs"))
    if not inputs <= set(allowed):
        raise ModelFileError(f"{source}: key '{where}.inputs': {sorted(inputs)} must be inputs of {list(allowed)}")
    for key in ("mfs", "rules"):
        if not isinstance(fls[key], list) or not all(isinstance(item, dict) for item in fls[key]):
            raise ModelFileError(f"{source}: key '{where}.{key}' must be a list of objects, got {fls[key]!r}")
    used = {mf.get("input") for mf in fls["mfs"]}
    if used != inputs:
        raise ModelFileError(f"{source}: key '{where}.inputs': {sorted(inputs)} are not the inputs of its MFs "
                             f"{sorted(used, key=str)}")
    for k, rule in enumerate(fls["rules"]):
        for key, names in (("if", inputs), ("then", inputs | {"bias"})):
            part = rule.get(key)
            if not isinstance(part, dict) or set(part) != names:
                raise ModelFileError(f"{source}: key '{where}.rules[{k}].{key}' must name {sorted(names)} "
                                     f"(the FLS's inputs), got {part!r}")


def _check_finite(value, source: str, where: str = "") -> None:
    """Every number below `value` is finite (json reads NaN, Infinity and 1e999 without complaint)."""
    if isinstance(value, dict):
        for key, item in value.items():
            _check_finite(item, source, f"{where}.{key}" if where else str(key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _check_finite(item, source, f"{where}[{i}]")
    elif isinstance(value, float) and not np.isfinite(value):
        raise ModelFileError(f"{source}: key {where!r}: {value} is not a finite number")


def model_from_dict(spec: dict, source: str = "<model>") -> FuzzyGreyBoxModel:
    if _require(spec, "format", source) != FORMAT:
        raise ModelFileError(f"{source}: format {spec['format']!r} is not {FORMAT!r}")
    _check_finite({k: v for k, v in spec.items() if k != "meta"}, source)
    st = _require(spec, "structure", source)
    try:
        structure = GreyBoxStructure.from_names(
            _integer(_require(st, "n_joints", source), source, "structure.n_joints"),
            _strings(_list(st, "unknowns", source, "structure.unknowns"), source, "structure.unknowns"),
            _string(st.get("label", "model"), source, "structure.label"),
            _string(st.get("velocity_terms", "independent"), source, "structure.velocity_terms"),
            _rigid_body_of(st, source), _strings(st.get("fls_only", []), source, "structure.fls_only"))
        inputs = _require(spec, "inputs", source)
        joint_names = _list(inputs, "joints", source, "inputs.joints")
        p = structure.n_joints
        allowed = [f"q{j + 1}" for j in range(p)] + [f"dq{j + 1}" for j in range(p)]

        def signals(names, where):
            if (not isinstance(names, list) or not all(isinstance(n, str) and n in allowed for n in names)
                    or len(set(names)) < len(names)):
                raise ModelFileError(f"{source}: key {where!r}: {names!r} must be distinct names of {allowed}")
            return tuple(allowed.index(n) for n in names)

        shared = signals(joint_names, "inputs.joints")
        input_joints = tuple(j % p for j in shared)
        q_lower = _numbers(_list(inputs, "q_lower", source, "inputs.q_lower"), source, "inputs.q_lower")
        q_upper = _numbers(_list(inputs, "q_upper", source, "inputs.q_upper"), source, "inputs.q_upper")
        n_mfs = tuple(_integer(k, source, "inputs.mfs_per_input")
                      for k in _list(inputs, "mfs_per_input", source, "inputs.mfs_per_input"))
        if len(n_mfs) != len(joint_names) or not all(1 <= k <= MAX_MFS for k in n_mfs):
            # the rule grid is their product: bounded before anything is allocated
            raise ModelFileError(f"{source}: key 'inputs.mfs_per_input': {list(n_mfs)} must be one integer in "
                                 f"[1, {MAX_MFS}] per input joint ({len(joint_names)})")
        names = _list(spec, "fls_candidates", source, "fls_candidates")
        if not all(isinstance(n, str) for n in names) or len(set(names)) < len(names):
            raise ModelFileError(f"{source}: key 'fls_candidates': {names!r} must be distinct unknown names")
        candidates = tuple(structure.index(n) for n in names)
        per_candidate = inputs.get("per_candidate")
        candidate_inputs = (shared,) * len(names) if any(j >= p for j in shared) else None
        if per_candidate is not None:
            if not isinstance(per_candidate, dict) or sorted(per_candidate) != sorted(names):
                raise ModelFileError(f"{source}: key 'inputs.per_candidate' must give the inputs of {names}")
            candidate_inputs = tuple(signals(per_candidate[n], f"inputs.per_candidate.{n}") for n in names)
        dq_bounds = [_numbers(_list(inputs, k, source, f"inputs.{k}"), source, f"inputs.{k}") if k in inputs else None
                     for k in ("dq_lower", "dq_upper")]
        if dq_bounds[0] is not None and not (dq_bounds[0].shape == dq_bounds[1].shape == (p,)
                                             and (dq_bounds[1] > dq_bounds[0]).all()):
            raise ModelFileError(f"{source}: keys 'inputs.dq_lower', 'inputs.dq_upper' must give {p} ranges, upper > lower")
        layout_names = [per_candidate[n] if per_candidate else joint_names for n in names]
        functions = _require(spec, "functions", source)
        if not isinstance(functions, dict) or not all(isinstance(f, dict) for f in functions.values()):
            raise ModelFileError(f"{source}: key 'functions' must map each unknown to {{constant, fls}}")
        missing = [n for n in structure.names if n not in functions]
        if missing:
            raise ModelFileError(f"{source}: functions miss {missing}")
        if q_lower.shape != (structure.n_joints,) or q_upper.shape != (structure.n_joints,):
            raise ModelFileError(f"{source}: q_lower/q_upper must have {structure.n_joints} entries")
        if not (q_upper > q_lower).all():
            raise ModelFileError(f"{source}: key 'inputs.q_upper' must exceed 'inputs.q_lower' for every joint")
        tsk = TSKLayout(n_mfs, -np.ones(len(n_mfs)), np.ones(len(n_mfs)))
        n_c, n, kmax, m = len(candidates), tsk.n_inputs, tsk.kmax, tsk.n_rules
        centres, spreads = np.zeros((n_c, n, kmax)), np.ones((n_c, n, kmax))
        mf_on = np.zeros((n_c, n, kmax), bool)
        weights, consequents = np.zeros((n_c, m)), np.zeros((n_c, m, n + 1))
        scale, fls_on = np.ones(n_c), np.zeros(n_c, bool)
        constants = np.array([_number(_require(functions[name], "constant", source), source,
                                      f"functions.{name}.constant") for name in structure.names])
        for c, u in enumerate(candidates):
            position = {name: i for i, name in enumerate(layout_names[c])}
            fls, where = functions[structure.names[u]].get("fls"), f"functions.{structure.names[u]}.fls"
            if fls is None:
                continue
            if not isinstance(fls, dict):
                raise ModelFileError(f"{source}: key {where!r} must be an object or null, got {fls!r}")
            _check_fls_inputs(fls, position, source, where)
            fls_on[c], scale[c] = True, _number(_require(fls, "scale", source), source, f"{where}.scale")
            for k, mf in enumerate(fls["mfs"]):
                i = position[mf["input"]]
                j = _integer(mf.get("mf"), source, f"{where}.mfs[{k}].mf", 1, n_mfs[i]) - 1
                centres[c, i, j] = _number(mf.get("centre"), source, f"{where}.mfs[{k}].centre")
                spreads[c, i, j] = _number(mf.get("spread"), source, f"{where}.mfs[{k}].spread")
                mf_on[c, i, j] = True
            for k, rule in enumerate(fls["rules"]):
                index = [0] * n
                for name, j in rule["if"].items():
                    index[position[name]] = _integer(j, source, f"{where}.rules[{k}].if.{name}", 1,
                                                     n_mfs[position[name]]) - 1
                flat = int(np.ravel_multi_index(index, n_mfs))
                weights[c, flat] = _number(rule.get("weight"), source, f"{where}.rules[{k}].weight")
                for name, value in rule["then"].items():
                    consequents[c, flat, 0 if name == "bias" else position[name] + 1] = _number(
                        value, source, f"{where}.rules[{k}].then.{name}")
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
