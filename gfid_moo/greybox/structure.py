"""The unknown functions of the grey-box dynamic model, eqs. (1)-(3).

tau_i = sum_k D_ik(q) ddq_k + sum_{j<=k} D_ijk(q) dq_j dq_k + D_i(q) + f_i dq_i [+ fc_i sign(dq_i)]

Names follow the paper with 1-based joint numbers: D12 (inertia, H_12 = H_21),
D112 (velocity term of joint 1 multiplying dq1 dq2), D3 (gravity on joint 3),
f1 (viscous friction of joint 1). For j < k, D_ijk stands for the sum of the
paper's D_ijk and D_ikj, which multiply the same product dq_j dq_k. Joints
above 9 are written with underscores: D_1_10_2. Beyond the paper: fc1 (Coulomb
friction of joint 1) and, on a rigid-body backbone (gfid_moo.greybox.rigid_body),
B1..Bn (the robot's base parameters) with D_i as offsets / residual FLSs.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gfid_moo.greybox.rigid_body import RigidBody, independent_columns, joint_multiplier
from gfid_moo.toml_file import read_toml
from gfid_moo.errors import GfidMooError

# the kinds of unknowns: D_ik, D_ijk, the offset D_i (the gravity function, constant or FLS), the friction terms
# viscous f_i dq_i and Coulomb fc_i sign(dq_i), the backbone's rigid-body parameters B_i
KINDS = ("inertia", "velocity", "offset", "viscous", "coulomb", "rigid_body")
CONSTANT_KINDS = ("viscous", "coulomb", "rigid_body")  # never an FLS
FRICTION_TERMS = ("viscous", "coulomb", "offset")  # the terms a structure's friction list may add
RIGID_BODY = "rigid_body"  # the structure name of the backbone
RESIDUALS = ("inertia",)  # FLS-only terms a backbone may add
# independent: the paper's D_ijk of eq. (1); christoffel: C qd = Hdot qd - 1/2 grad_q(qd' H qd) from H(q).
VELOCITY_TERMS = ("independent", "christoffel")
# The structure used when none is named (CLI, problem files, Python API): O(p^2) functions, physically consistent.
DEFAULT_STRUCTURE = "generic_lagrangian"


class StructureError(GfidMooError, ValueError):
    """A grey-box structure definition that is inconsistent or cannot be parsed."""


@dataclass(frozen=True)
class Unknown:
    """One unknown function of eq. (2); `joints` are 0-based."""

    kind: str
    joints: tuple[int, ...]

    def name(self, n_joints: int) -> str:
        if self.kind == "rigid_body":
            return f"B{self.joints[0] + 1}"
        labels = [str(j + 1) for j in self.joints]
        sep = "_" if n_joints > 9 else ""
        prefix = {"viscous": "f", "coulomb": "fc"}.get(self.kind, "D")
        return prefix + (sep + sep.join(labels) if sep else "".join(labels))

    @property
    def equation(self) -> int:
        """The joint whose torque equation this unknown appears in first."""
        return self.joints[0]


def _parse_name(name: str, n_joints: int) -> Unknown:
    base = re.fullmatch(r"B([1-9][0-9]*)", name.strip())
    if base:
        return Unknown("rigid_body", (int(base.group(1)) - 1,))
    match = re.fullmatch(r"(D|fc|f)(_?)([0-9_]+)", name.strip())
    if not match:
        raise StructureError(f"cannot parse unknown {name!r}: expected e.g. D11, D112, D3, f1, fc1 or B1")
    prefix, sep, digits = match.groups()
    parts = [p for p in digits.split("_") if p] if (sep or n_joints > 9) else list(digits)
    joints = tuple(int(p) - 1 for p in parts)
    if any(j < 0 or j >= n_joints for j in joints):
        raise StructureError(f"unknown {name!r} refers to a joint outside 1..{n_joints}")
    if prefix in ("f", "fc"):
        if len(joints) != 1:
            raise StructureError(f"friction {name!r} must name one joint, e.g. {prefix}2")
        return Unknown("viscous" if prefix == "f" else "coulomb", joints)
    kind = {1: "offset", 2: "inertia", 3: "velocity"}.get(len(joints))
    if kind is None:
        raise StructureError(f"unknown {name!r} must have 1 (D_i), 2 (D_ik) or 3 (D_ijk) joint indices")
    if kind == "inertia" and joints[0] > joints[1]:
        raise StructureError(f"{name!r} equals D{joints[1] + 1}{joints[0] + 1} by symmetry, eq. (3); name that one")
    if kind == "velocity" and joints[1] > joints[2]:
        raise StructureError(
            f"{name!r} multiplies the same dq product as D{joints[0] + 1}{joints[2] + 1}{joints[1] + 1}; name that one"
        )
    return Unknown(kind, joints)


@dataclass(frozen=True)
class GreyBoxStructure:
    """An ordered set of unknowns of eq. (5) for a p-joint robot (immutable)."""

    n_joints: int
    unknowns: tuple[Unknown, ...]
    label: str = "custom"
    velocity_terms: str = "independent"
    rigid_body: RigidBody | None = None
    fls_only: tuple[str, ...] = ()  # unknowns that are zero unless an FLS: residuals on the backbone

    def __post_init__(self):
        if self.n_joints < 1:
            raise StructureError(f"n_joints must be >= 1, got {self.n_joints}")
        if self.velocity_terms not in VELOCITY_TERMS:
            raise StructureError(f"velocity_terms must be one of {VELOCITY_TERMS}, got {self.velocity_terms!r}")
        if self.velocity_terms == "christoffel" and any(u.kind == "velocity" for u in self.unknowns):
            raise StructureError(
                f"structure {self.label!r}: with velocity_terms = 'christoffel' the velocity terms follow from "
                "the inertia functions; list no D_ijk"
            )
        names = self.names
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise StructureError(f"structure {self.label!r} lists {duplicates} more than once")
        if not self.unknowns:
            raise StructureError(f"structure {self.label!r} has no unknowns")
        n_base = 0 if self.rigid_body is None else len(self.rigid_body.columns)
        beyond = [u.name(self.n_joints) for u in self.unknowns if u.kind == "rigid_body" and u.joints[0] >= n_base]
        if beyond:
            raise StructureError(f"structure {self.label!r}: {beyond} need a rigid-body backbone with that many "
                                 f"base parameters (it has {n_base})")
        bad = [n for n in self.fls_only if n not in names or self.unknowns[names.index(n)].kind in CONSTANT_KINDS]
        if bad:
            raise StructureError(f"structure {self.label!r}: fls_only {bad} must name unknowns that may be FLSs")
        if self.rigid_body is not None and self.rigid_body.n_joints != self.n_joints:
            raise StructureError(f"structure {self.label!r} is for {self.n_joints} joints, its robot "
                                 f"{self.rigid_body.robot!r} has {self.rigid_body.n_joints}")

    @property
    def names(self) -> list[str]:
        return [u.name(self.n_joints) for u in self.unknowns]

    @property
    def n_unknowns(self) -> int:
        return len(self.unknowns)

    @property
    def constant_indices(self) -> list[int]:
        """The unknowns that have a constant (all but fls_only)."""
        return [u for u, name in enumerate(self.names) if name not in self.fls_only]

    def index(self, name: str) -> int:
        return self.names.index(name)

    @classmethod
    def from_names(cls, n_joints: int, names, label: str = "custom", velocity_terms: str = "independent",
                   rigid_body: RigidBody | None = None, fls_only=()):
        return cls(n_joints, tuple(_parse_name(n, n_joints) for n in names), label, velocity_terms, rigid_body,
                   tuple(fls_only))

    @classmethod
    def generic(cls, n_joints: int, velocity_terms: str = "independent") -> "GreyBoxStructure":
        """Every function of eq. (2) after the symmetry D_ik = D_ki (eq. 3)."""
        p = range(n_joints)
        unknowns = [Unknown("inertia", (i, k)) for i in p for k in p if i <= k]
        if velocity_terms == "independent":
            unknowns += [Unknown("velocity", (i, j, k)) for i in p for j in p for k in p if j <= k]
        unknowns += [Unknown("offset", (i,)) for i in p]
        unknowns += [Unknown("viscous", (i,)) for i in p]
        suffix = "" if velocity_terms == "independent" else "_lagrangian"
        return cls(n_joints, tuple(unknowns), f"generic{n_joints}{suffix}", velocity_terms)

    @classmethod
    def on_rigid_body(cls, robot: str, friction=FRICTION_TERMS, residuals: str | None = None) -> "GreyBoxStructure":
        """The backbone B1..Bn of `robot` (name or URDF path) plus the friction terms (offsets D_i) and, with
        residuals = "inertia", the inertia functions D_ik(q) as FLS-only residuals (Christoffel velocity terms)."""
        rigid_body = RigidBody.of(robot)
        p = rigid_body.n_joints
        n_base = len(rigid_body.columns)
        full = GreyBoxStructure(p, tuple(Unknown("rigid_body", (b,)) for b in range(n_base)), RIGID_BODY,
                                rigid_body=rigid_body).with_friction(friction)
        q, dq, ddq = rigid_body.states()
        y = np.zeros((len(q), p, full.n_unknowns))
        y[:, :, :n_base] = rigid_body.multipliers(q, dq, ddq)
        for u, unknown in enumerate(full.unknowns[n_base:], start=n_base):
            y[:, unknown.joints[0], u] = joint_multiplier(unknown.kind, dq[:, unknown.joints[0]])
        keep = independent_columns(y.reshape(-1, full.n_unknowns), first=n_base)  # e.g. a prismatic joint's gravity
        unknowns = tuple(full.unknowns[u] for u in keep)
        if residuals is None:
            return GreyBoxStructure(p, unknowns, RIGID_BODY, rigid_body=rigid_body)
        if residuals not in RESIDUALS:
            raise StructureError(f"residuals must be one of {RESIDUALS} or None, got {residuals!r}")
        inertia = tuple(Unknown("inertia", (i, k)) for i in range(p) for k in range(i, p))
        names = [u.name(p) for u in inertia]
        return GreyBoxStructure(p, unknowns + inertia, f"{RIGID_BODY}_{residuals}", "christoffel", rigid_body,
                                tuple(names))

    def with_friction(self, terms) -> "GreyBoxStructure":
        """This structure with the friction terms (FRICTION_TERMS) it lacks added, per joint."""
        unknown = [t for t in terms if t not in FRICTION_TERMS]
        if unknown:
            raise StructureError(f"friction terms {unknown} are not among {FRICTION_TERMS}")
        extra = [Unknown(t, (i,)) for t in FRICTION_TERMS if t in terms for i in range(self.n_joints)]
        extra = [u for u in extra if u not in self.unknowns]
        if not extra:
            return self
        return GreyBoxStructure(self.n_joints, self.unknowns + tuple(extra), self.label, self.velocity_terms,
                                self.rigid_body, self.fls_only)

    @property
    def fls_candidates(self) -> list[str]:
        """Names of the unknowns that may become FLSs (every one but friction and base parameters)."""
        return [n for n, u in zip(self.names, self.unknowns) if u.kind not in CONSTANT_KINDS]

    @classmethod
    def from_toml(cls, path) -> "GreyBoxStructure":
        return cls.from_spec(read_toml(path, StructureError, "structure"), source=str(path))

    @classmethod
    def from_spec(cls, spec: dict, source: str = "<spec>") -> "GreyBoxStructure":
        for key in ("n_joints", "unknowns"):
            if key not in spec:
                raise StructureError(f"{source}: missing key {key!r}")
        velocity_terms = spec.get("velocity_terms", "independent")
        friction = spec.get("friction", ["viscous"])
        if not isinstance(friction, list) or not all(isinstance(t, str) for t in friction):
            raise StructureError(f"{source}: friction must be a list of {FRICTION_TERMS}, got {friction!r}")
        if spec["unknowns"] == "generic":
            return cls.generic(int(spec["n_joints"]), velocity_terms).with_friction(friction)
        structure = cls.from_names(int(spec["n_joints"]), spec["unknowns"], spec.get("label", Path(source).stem),
                                   velocity_terms)
        return structure.with_friction(friction)


# Inside the package (declared as package data), so a normal install finds the named structures.
STRUCTURE_DIR = Path(__file__).resolve().parent / "structures"


def load_structure(name_or_file: str | None, n_joints: int, robot: str | None = None,
                   friction=None, residuals: str | None = None) -> GreyBoxStructure:
    """A structure by file path, by name of a file in gfid_moo/greybox/structures/, `generic`,
    `generic_lagrangian` (DEFAULT_STRUCTURE, also for None) or `rigid_body` (the backbone of `robot`,
    a robot name or URDF path; `residuals` see GreyBoxStructure.on_rigid_body). `friction` (FRICTION_TERMS)
    adds terms the structure lacks."""
    if name_or_file in (None, ""):
        name_or_file = DEFAULT_STRUCTURE
    if name_or_file == RIGID_BODY:
        if robot is None:
            raise StructureError("structure 'rigid_body' needs the robot: a robot name or URDF file "
                                 "(structure.robot in a problem file, --urdf on the command line)")
        structure = GreyBoxStructure.on_rigid_body(robot, FRICTION_TERMS if friction is None else friction, residuals)
        if structure.n_joints != n_joints:
            raise StructureError(f"robot {robot!r} has {structure.n_joints} joints, the data has {n_joints}")
        return structure
    if residuals is not None:
        raise StructureError(f"residuals apply to structure 'rigid_body' only, not {name_or_file!r}")
    structure = _named_structure(name_or_file, n_joints)
    return structure if friction is None else structure.with_friction(friction)


def _named_structure(name_or_file: str, n_joints: int) -> GreyBoxStructure:
    if name_or_file == "generic":
        return GreyBoxStructure.generic(n_joints)
    if name_or_file == "generic_lagrangian":
        return GreyBoxStructure.generic(n_joints, "christoffel")
    path = Path(name_or_file)
    if not path.suffix:
        path = STRUCTURE_DIR / f"{name_or_file}.toml"
    if not path.exists():
        known = sorted(p.stem for p in STRUCTURE_DIR.glob("*.toml"))
        raise StructureError(
            f"structure {name_or_file!r} not found (known: generic, generic_lagrangian, rigid_body, {', '.join(known)})"
        )
    structure = GreyBoxStructure.from_toml(path)
    if structure.n_joints != n_joints:
        raise StructureError(
            f"structure {structure.label!r} is for {structure.n_joints} joints, the data has {n_joints}"
        )
    return structure
