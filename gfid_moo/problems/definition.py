"""Problem definitions (TOML files in problems/): data, structure, reduction, FLS limits, encoding, mode."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gfid_moo.data.joint_data import JointData
from gfid_moo.fuzzy import TSKLayout
from gfid_moo.greybox.fuzzy_model import FuzzyGreyBoxLayout
from gfid_moo.greybox.regressor import regressor_blocks
from gfid_moo.greybox.structure import GreyBoxStructure, load_structure
from gfid_moo.identification.least_squares import ConstantModel, fit_constants
from gfid_moo.problems.greybox_fuzzy import GreyBoxFuzzyProblem
from gfid_moo.toml_file import read_toml

SCHEMA = {
    "label": str,
    "data": {"robot": str, "file": str, "test_file": str, "samples": int, "test_samples": int, "seed": int,
             "noise": bool},
    "structure": {"name": str},
    "reduction": {"enabled": bool, "sn": float, "tol": float},
    "fuzzy": {"candidates": (list, str), "inputs": (list, str), "mfs_per_input": (int, list),
              "spread": list, "consequent_range": float, "fls_switch": bool},
    "encoding": {"type": str, "bits": int},
    "identification": {"consequents": str, "error": str, "max_column_fraction": float, "ridge": float,
                       "error_estimate": str},
}


class ProblemFileError(ValueError):
    """A problem definition that cannot be used, naming the file and the key."""


def _check(spec: dict, schema: dict, source: str, prefix: str = "") -> None:
    for key, value in spec.items():
        where = f"{prefix}{key}"
        if key not in schema:
            raise ProblemFileError(f"{source}: unknown key {where!r} (known: {', '.join(sorted(schema))})")
        expected = schema[key]
        if isinstance(expected, dict):
            if not isinstance(value, dict):
                raise ProblemFileError(f"{source}: [{where}] must be a table")
            _check(value, expected, source, f"{where}.")
            continue
        types = expected if isinstance(expected, tuple) else (expected,)
        if float in types and isinstance(value, int) and not isinstance(value, bool):
            continue
        if not isinstance(value, types) or (bool not in types and isinstance(value, bool)):
            names = " or ".join(t.__name__ for t in types)
            raise ProblemFileError(f"{source}: {where} must be {names}, got {value!r}")


@dataclass(frozen=True)
class ProblemDefinition:
    """What to identify and how; the defaults are the project's recommended settings."""

    label: str = "problem"
    robot: str | None = "scara"
    data_file: str | None = None
    test_file: str | None = None
    samples: int = 55_000
    test_samples: int = 10_000
    seed: int = 0
    noise: bool = True
    structure: str = "generic_lagrangian"
    reduce: bool = True
    sn: float = 4.0
    tol: float = 5e-4
    candidates: tuple[str, ...] | str = "all"
    inputs: tuple[str, ...] | str = "all"
    mfs_per_input: tuple[int, ...] | int = 2
    spread: tuple[float, float] = (0.05, 1.0)
    consequent_range: float = 0.5
    fls_switch: bool = True
    encoding: str = "real"
    bits: int = 12
    consequents: str = "lsq"
    error: str = "relative_rms"
    max_column_fraction: float = 0.5
    ridge: float = 1e-6
    error_estimate: str = "loo"
    source: str = field(default="<defaults>", compare=False)

    @classmethod
    def from_toml(cls, path) -> "ProblemDefinition":
        path = Path(path)
        spec = read_toml(path, ProblemFileError, "problem")
        _check(spec, SCHEMA, str(path))
        data, fuzzy = spec.get("data", {}), spec.get("fuzzy", {})
        encoding, ident, reduction = spec.get("encoding", {}), spec.get("identification", {}), spec.get("reduction", {})
        base = cls()
        tuple_or = lambda v: tuple(v) if isinstance(v, list) else v  # noqa: E731
        definition = cls(
            label=spec.get("label", path.stem),
            robot=data.get("robot", None if "file" in data else base.robot),
            data_file=_relative(data.get("file"), path), test_file=_relative(data.get("test_file"), path),
            samples=data.get("samples", base.samples), test_samples=data.get("test_samples", base.test_samples),
            seed=data.get("seed", base.seed), noise=data.get("noise", base.noise),
            structure=spec.get("structure", {}).get("name", base.structure),
            reduce=reduction.get("enabled", True), sn=float(reduction.get("sn", base.sn)),
            tol=float(reduction.get("tol", base.tol)),
            candidates=tuple_or(fuzzy.get("candidates", base.candidates)),
            inputs=tuple_or(fuzzy.get("inputs", base.inputs)),
            mfs_per_input=tuple_or(fuzzy.get("mfs_per_input", base.mfs_per_input)),
            spread=tuple(fuzzy.get("spread", base.spread)),
            consequent_range=float(fuzzy.get("consequent_range", base.consequent_range)),
            fls_switch=fuzzy.get("fls_switch", base.fls_switch),
            encoding=encoding.get("type", base.encoding), bits=encoding.get("bits", base.bits),
            consequents=ident.get("consequents", base.consequents), error=ident.get("error", base.error),
            max_column_fraction=float(ident.get("max_column_fraction", base.max_column_fraction)),
            ridge=float(ident.get("ridge", base.ridge)),
            error_estimate=ident.get("error_estimate", base.error_estimate), source=str(path),
        )
        definition.validate()
        return definition

    def validate(self) -> None:
        src = self.source
        if self.robot is None and self.data_file is None:
            raise ProblemFileError(f"{src}: [data] needs robot or file")
        if self.samples < 10 or self.test_samples < 10:
            raise ProblemFileError(f"{src}: data.samples and data.test_samples must be >= 10")
        if not self.sn > 1 or self.tol < 0:
            raise ProblemFileError(f"{src}: reduction.sn must be > 1 and reduction.tol >= 0")
        if len(self.spread) != 2 or not 0 < self.spread[0] < self.spread[1]:
            raise ProblemFileError(f"{src}: fuzzy.spread must be [min, max] with 0 < min < max, got {self.spread}")
        if not 1 <= self.bits <= 32:
            raise ProblemFileError(f"{src}: encoding.bits must be in [1, 32], got {self.bits}")
        for key, value, allowed in (("encoding.type", self.encoding, ("binary", "real")),
                                    ("identification.consequents", self.consequents, ("lsq", "evolve")),
                                    ("identification.error", self.error, ("relative_rms", "paper")),
                                    ("identification.error_estimate", self.error_estimate, ("loo", "fit"))):
            if value not in allowed:
                raise ProblemFileError(f"{src}: {key} must be one of {allowed}, got {value!r}")

    def load_data(self) -> tuple[JointData, JointData | None]:
        """(training data, test path or None) as the definition says."""
        from gfid_moo.data.files import read_joint_data

        if self.data_file is not None:
            data = read_joint_data(self.data_file)
            test = read_joint_data(self.test_file, n_joints=data.n_joints) if self.test_file else None
            return data, test
        from gfid_moo.data.simulation import NoiseModel, random_test_path, simulate_pid
        from gfid_moo.robots import load_robot

        robot = load_robot(self.robot)
        noise = NoiseModel() if self.noise else NoiseModel.none()
        data = simulate_pid(robot, n_samples=self.samples, seed=self.seed, noise=noise)
        test = random_test_path(robot, n_samples=self.test_samples, seed=self.seed + 1)
        return data, test

    def build(self, data: JointData | None = None, test: JointData | None = None) -> "BuiltProblem":
        """Reduce the data, fit the constants and make the problem. Data given here replace the file's."""
        if data is None:
            data, default_test = self.load_data()
            test = test if test is not None else default_test
        structure = self._structure(data.n_joints)
        selected = np.arange(data.n_samples)
        reduction = None
        if self.reduce:
            from gfid_moo.identification.reduction import reduce_training_set

            reduction = reduce_training_set(regressor_blocks(structure, data), sn=self.sn, tol=self.tol,
                                            column_names=structure.names)
            selected = np.sort(reduction.selected_)
        training = data.subset(selected)
        constants = fit_constants(structure, training)
        layout = self._layout(structure, data, constants)
        problem = GreyBoxFuzzyProblem(
            layout, training, constants.x_, consequents=self.consequents, encoding=self.encoding,
            n_bits=self.bits, fls_switch=self.fls_switch, error_measure=self.error,
            max_column_fraction=self.max_column_fraction, ridge=self.ridge,
            error_estimate=self.error_estimate, label=self.label,
        )
        return BuiltProblem(self, problem, data, training, test, constants, reduction)

    def _structure(self, n_joints: int) -> GreyBoxStructure:
        name = self.structure
        if name.endswith(".toml") and not Path(name).is_absolute() and self.source != "<defaults>":
            name = str(Path(self.source).parent / name)
        return load_structure(name, n_joints)

    def _names(self, value, allowed: list[str], key: str) -> list[str]:
        if value == "all":
            return allowed
        unknown = [v for v in value if v not in allowed]
        if unknown or isinstance(value, str):
            raise ProblemFileError(f"{self.source}: {key} names {unknown or value!r}, allowed: {allowed} or 'all'")
        return list(value)

    def _layout(self, structure: GreyBoxStructure, data: JointData, constants: ConstantModel) -> FuzzyGreyBoxLayout:
        fls_kinds = [n for n, u in zip(structure.names, structure.unknowns) if u.kind != "friction"]
        candidates = tuple(structure.index(n) for n in self._names(self.candidates, fls_kinds, "fuzzy.candidates"))
        if not candidates:
            raise ProblemFileError(f"{self.source}: fuzzy.candidates is empty")
        joint_names = [f"q{j + 1}" for j in range(data.n_joints)]
        inputs = tuple(joint_names.index(n) for n in self._names(self.inputs, joint_names, "fuzzy.inputs"))
        mfs = self.mfs_per_input
        mfs = tuple(mfs) if isinstance(mfs, tuple) else (int(mfs),) * len(inputs)
        if len(mfs) != len(inputs) or min(mfs) < 1:
            raise ProblemFileError(f"{self.source}: fuzzy.mfs_per_input needs {len(inputs)} values >= 1, got {mfs}")
        span = data.q.max(axis=0) - data.q.min(axis=0)
        span = np.where(span > 0, span, 1.0)
        q_lower, q_upper = data.q.min(axis=0) - 0.01 * span, data.q.max(axis=0) + 0.01 * span
        tsk = TSKLayout(mfs, -np.ones(len(inputs)), np.ones(len(inputs)), spread_min_frac=self.spread[0],
                        spread_max_frac=self.spread[1])
        return FuzzyGreyBoxLayout(structure, candidates, inputs, q_lower, q_upper, tsk,
                                  self._output_scale(structure, data, constants, candidates))

    def _output_scale(self, structure, data, constants, candidates) -> np.ndarray:
        """Evolved consequents span consequent_range x max(|constant|, the value that explains its joint's RMS torque)."""
        blocks = regressor_blocks(structure, data)
        scale = []
        for u in candidates:
            row = structure.unknowns[u].equation
            torque_share = np.sqrt(np.mean(data.tau[:, row] ** 2) / max(np.mean(blocks[:, row, u] ** 2), 1e-300))
            scale.append(self.consequent_range * max(abs(constants.x_[u]), torque_share))
        return np.array(scale)


@dataclass(frozen=True, eq=False)
class BuiltProblem:
    definition: ProblemDefinition
    problem: GreyBoxFuzzyProblem
    data: JointData
    training: JointData
    test: JointData | None
    constants: ConstantModel
    reduction: object | None


def _relative(value: str | None, path: Path) -> str | None:
    if value is None:
        return None
    candidate = Path(value)
    return str(candidate if candidate.is_absolute() else (path.parent / candidate))


def load_problem(path, data: JointData | None = None, test: JointData | None = None) -> BuiltProblem:
    """Read a problem file and build its problem (on `data` when given)."""
    return ProblemDefinition.from_toml(path).build(data, test)
