"""The rigid-body backbone fitted physically consistent: every body's inertial parameters (not only the
base parameters), the armatures and the friction, regularised toward the URDF's values, the strength
chosen by blocked cross-validation (gfid_moo.regression.consistent).

The priors: each body's inertial parameters from the URDF (the nearest real body where the URDF's is
not one), the armatures as the backbone robot has them, friction and offsets 0. Their scales come from
the robot alone (random states over its ranges, never the data): armature by the mean joint inertia,
Coulomb friction and offsets by the RMS torque, viscous friction by that torque over the speed limit.
Viscous and Coulomb friction and the armatures stay >= 0.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.regressor import multipliers
from gfid_moo.greybox.rigid_body import backbone_robot
from gfid_moo.greybox.structure import GreyBoxStructure
from gfid_moo.regression.consistent import (
    GAMMAS, ConsistentPrior, CrossValidation, Determination, FoldGrams, choose_gamma, determination,
    solve_consistent,
)
from gfid_moo.regression.least_squares import ConstantModel
from gfid_moo.regression.least_squares import joint_weights as torque_weights
from gfid_moo.robots.inertia import N_INERTIAL, is_consistent, nearest_consistent, pseudo_inertia
from gfid_moo.robots.regressor import rigid_body_column_names, rigid_body_parameters
from gfid_moo.errors import UsageError

CHUNK_SAMPLES = 4096
MASS_FLOOR = 1e-3  # of the heaviest body: a massless URDF body's prior mass
MOMENT_FLOOR = 1e-2  # of a body's largest second moment (or the robot's): its smallest in the prior
DEFAULT_FOLDS = 5
DEFAULT_GUARD = 25  # samples left out each side of a boundary between two folds of one log (filter support)
DEFAULT_TORQUE_FLOOR = 0.05
MIN_FILE_FOLDS = 3  # with this many files or more, leave one file out
JOINT_WEIGHTS = ("residual", "error", "none")


@dataclass(frozen=True, eq=False)
class PhysicalPrior:
    """The priors of a backbone structure's physical unknowns (module docstring): `consistent` for
    [inertial parameters | armatures | the structure's non-base unknowns], `projected` the bodies whose
    URDF parameters were replaced by the nearest real body."""

    consistent: ConsistentPrior
    projected: tuple[str, ...]
    n_physical: int  # inertial parameters and armatures
    other: tuple[int, ...]  # the structure's unknowns after them (friction, offsets), by index


def _joint_scales(spec: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mean joint inertia, RMS torque, speed limit) per joint over the backbone's random states."""
    from gfid_moo.greybox.rigid_body import random_states

    robot = backbone_robot(spec)
    q, dq, ddq = random_states(robot)
    tau = robot.true_torque(q, dq, ddq) - robot.viscous * dq
    mean_h = np.mean([np.diag(robot.mass_matrix(qk)) for qk in q[:64]], axis=0)
    return mean_h, np.sqrt(np.mean(tau**2, axis=0)), np.asarray(robot.dq_max, dtype=float)


@lru_cache(maxsize=8)
def _prior_of(spec: str, names: tuple[str, ...], kinds: tuple[str, ...], joints: tuple[int, ...]):
    robot = backbone_robot(spec)
    physical = rigid_body_parameters(robot)
    nb = robot.model.njoints - 1
    inertial = physical[:N_INERTIAL * nb].reshape(nb, N_INERTIAL).copy()
    mass_floor = MASS_FLOOR * max(inertial[:, 0].max(), 1e-12)
    moments = np.array([np.linalg.eigvalsh(pseudo_inertia(b)[:3, :3]).max() for b in inertial])
    projected = []
    for b in range(nb):
        floor = MOMENT_FLOOR * max(moments[b], 1e-6 * moments.max(), 1e-12)
        fixed = nearest_consistent(inertial[b], mass_floor, floor)
        if not np.array_equal(fixed, inertial[b]) or not is_consistent(fixed):
            projected.append(robot.joint_names[b])
        inertial[b] = fixed
    mean_h, tau_scale, dq_max = _joint_scales(spec)
    tau_scale = np.where(tau_scale > 0, tau_scale, 1.0)
    armature = physical[N_INERTIAL * nb:]
    values, scales, positive = list(armature), list(mean_h), [True] * len(armature)
    for kind, j in zip(kinds, joints):
        values.append(0.0)
        scales.append(tau_scale[j] / dq_max[j] if kind == "viscous" else tau_scale[j])
        positive.append(kind in ("viscous", "coulomb"))
    physical_names = tuple(rigid_body_column_names(robot))
    prior = ConsistentPrior(inertial, np.array(values), np.array(scales), np.array(positive), physical_names + names)
    return prior, tuple(projected)


def physical_prior(structure: GreyBoxStructure) -> PhysicalPrior:
    """The prior of the structure's physical unknowns: its backbone's bodies and armatures, then every
    unknown with a constant that is not a base parameter (friction, offsets)."""
    if structure.rigid_body is None:
        raise DataError(f"structure {structure.label!r} has no rigid-body backbone to fit physically")
    other = tuple(u for u in structure.constant_indices if structure.unknowns[u].kind != "rigid_body")
    names = tuple(structure.names[u] for u in other)
    kinds = tuple(structure.unknowns[u].kind for u in other)
    joints = tuple(structure.unknowns[u].joints[0] for u in other)
    prior, projected = _prior_of(structure.rigid_body.robot, names, kinds, joints)
    n_physical = prior.n - len(other)
    return PhysicalPrior(prior, projected, n_physical, other)


def urdf_torque(structure: GreyBoxStructure, data: JointData) -> np.ndarray:
    """(K, p) the rigid-body torque of the backbone robot as described (URDF inertias and armatures)."""
    robot = backbone_robot(structure.rigid_body.robot)
    out = np.empty_like(data.q)
    for start in range(0, data.n_samples, CHUNK_SAMPLES):
        rows = slice(start, start + CHUNK_SAMPLES)
        out[rows] = robot.true_torque(data.q[rows], data.dq[rows], data.ddq[rows]) - robot.viscous * data.dq[rows]
    if robot.has_nonlinear_friction:
        out -= robot.nonlinear_friction(data.dq)
    return out


def mark_unmeasured(structure: GreyBoxStructure, data: JointData, torque_floor: float = DEFAULT_TORQUE_FLOOR) -> JointData:
    """The data with the joints whose torque column holds no measurement marked (named in the notes): a
    column constant over the data or, on a backbone, one whose standard deviation is below torque_floor of
    the URDF model's on the same motion."""
    std = data.tau.std(axis=0)
    measured = std > 0
    reference = None
    if structure.rigid_body is not None and torque_floor > 0:
        reference = urdf_torque(structure, data).std(axis=0)
        measured &= ~(std < torque_floor * reference)
    if measured.all():
        return data
    if not measured.any():
        raise DataError(f"{data.source}: no torque column holds a measurement (all constant"
                        f"{'' if reference is None else ' or far below the URDF model'})")
    notes = []
    for j in np.flatnonzero(~measured):
        what = "constant" if std[j] == 0 else (
            f"standard deviation {std[j]:.3g} over the data, {100 * std[j] / reference[j]:.2g} % of the URDF "
            f"model's {reference[j]:.3g}")
        notes.append(f"tau{j + 1}: no torque measurement ({what}): left out of every fit and error")
    meta = {**data.meta, "notes": data.meta.get("notes", []) + notes,
            "unmeasured_torques": [f"tau{j + 1}" for j in np.flatnonzero(~measured)]}
    return replace(data.with_measured(measured), meta=meta)


def physical_design(structure: GreyBoxStructure, prior: PhysicalPrior, data: JointData) -> np.ndarray:
    """(K, p, n): what every physical unknown of the prior multiplies in each torque equation."""
    y = structure.rigid_body.physical_multipliers(data.q, data.dq, data.ddq)
    w = multipliers(structure, data.q, data.dq, data.ddq)[:, :, list(prior.other)]
    return np.concatenate([y, w], axis=2)


def structure_constants(structure: GreyBoxStructure, prior: PhysicalPrior, theta: np.ndarray) -> np.ndarray:
    """(n_unknowns,) the structure's constants of physical parameters theta: base parameters P theta, the
    other unknowns as they are (FLS-only unknowns 0)."""
    x = np.zeros(structure.n_unknowns)
    base = [u for u, unknown in enumerate(structure.unknowns) if unknown.kind == "rigid_body"]
    x[base] = structure.rigid_body.base_map()[[structure.unknowns[u].joints[0] for u in base]] \
        @ theta[:prior.n_physical]
    x[list(prior.other)] = theta[prior.n_physical:prior.n_physical + len(prior.other)]
    return x


class Folds(NamedTuple):
    """The fold of every sample (K,): labels 0..n_held-1 are held out in turn; label n_held, where present,
    marks samples left out of every fold (guards), used only by the final fit."""

    labels: np.ndarray
    n_held: int

    @property
    def n_groups(self) -> int:
        return int(self.labels.max()) + 1


def blocked_folds(data: JointData, n_folds: int = DEFAULT_FOLDS, guard: int = 0) -> Folds:
    """One fold per file where there are MIN_FILE_FOLDS files or more, otherwise n_folds contiguous
    stretches of the samples with `guard` samples left out on each side of every boundary between two."""
    if n_folds < 2:
        raise DataError(f"cross-validation needs at least 2 folds, got {n_folds}")
    k = data.n_samples
    if data.experiment is not None and len(np.unique(data.experiment)) >= MIN_FILE_FOLDS:
        labels = np.unique(data.experiment, return_inverse=True)[1]
        return Folds(labels, int(labels.max()) + 1)
    if k < 2 * n_folds * (1 + guard):
        raise DataError(f"{data.source}: {k} samples cannot hold {n_folds} folds with {guard} guard samples")
    labels = np.minimum(np.arange(k) * n_folds // k, n_folds - 1)
    for edge in np.flatnonzero(np.diff(labels)) + 1:
        labels[max(edge - guard, 0):edge + guard] = n_folds
    return Folds(labels, n_folds)


def accumulate(design_of, data: JointData, folds: Folds) -> FoldGrams:
    """FoldGrams of design_of(chunk) (K, p, n) against the data's torque, by fold label."""
    def chunks():
        for start in range(0, data.n_samples, CHUNK_SAMPLES):
            rows = slice(start, start + CHUNK_SAMPLES)
            chunk = data.subset(rows)
            yield design_of(chunk), chunk.tau, folds.labels[rows], chunk.weight

    return FoldGrams.accumulate(chunks(), folds.n_groups)


@dataclass(frozen=True, eq=False)
class BackboneFit:
    """The physically consistent backbone: structure constants x_ and the physical parameters theta_
    (names in prior.consistent.names), with what chose them and what the data determine."""

    structure: GreyBoxStructure
    prior: PhysicalPrior
    x_: np.ndarray
    theta_: np.ndarray
    gamma_: float
    cv_: CrossValidation
    weights_: np.ndarray
    measured_: np.ndarray
    determination_: Determination
    std_: np.ndarray  # of x_
    grams: FoldGrams = field(repr=False)

    @property
    def cond_(self) -> float:
        """Condition number of the column-scaled base regressor (the structure's constants), weighted."""
        mapping, _ = constants_map(self.structure, self.prior)
        left = np.linalg.pinv(mapping.T)
        gram = left @ self.grams.system(self.weights_).gram @ left.T
        d = 1.0 / np.sqrt(np.maximum(np.diag(gram), 1e-300))
        eig = np.linalg.eigvalsh(gram * np.outer(d, d))
        return float(np.sqrt(eig[-1] / eig[0])) if eig[0] > 0 else float("inf")

    def residual_rms(self) -> np.ndarray:
        return self.grams.rms_error(self.theta_)

    def constant_model(self) -> ConstantModel:
        """The backbone as the structure's constant model."""
        n = self.structure.n_unknowns
        return ConstantModel(self.structure, self.x_, self.std_, self.cond_, float("nan"), np.zeros(0), np.ones(n),
                             len(self.structure.constant_indices), int(self.grams.counts[:, 0].sum()), self.residual_rms())

    def physical_parameters(self) -> dict:
        """{name: value}: every body's inertial parameters, the armatures, then friction and offsets."""
        return {name: float(v) for name, v in zip(self.prior.consistent.names, self.theta_)}

    def report(self) -> dict:
        """What the data determine, for summaries: the undetermined combinations and the relative standard
        deviation of every constant."""
        rel = {self.structure.names[u]: float(self.std_[u] / abs(self.x_[u])) if self.x_[u] != 0 else None
               for u in self.structure.constant_indices}
        return {"gamma": self.gamma_, "cv_error": self.cv_.mean, "cv_spread": self.cv_.spread,
                "folds": int(len(self.cv_.fold_errors)), "prior_projected_bodies": list(self.prior.projected),
                "undetermined": self.determination_.undetermined, "relative_std": rel}


def fit_backbone(structure: GreyBoxStructure, data: JointData, *, joint_weights: str = "none",
                 folds: Folds | None = None, gammas=GAMMAS) -> BackboneFit:
    """The consistent backbone of a rigid_body structure on `data`, gamma by leave-one-fold-out
    (default folds: blocked_folds of the data)."""
    if joint_weights not in JOINT_WEIGHTS:
        raise UsageError(f"joint_weights must be one of {JOINT_WEIGHTS}, got {joint_weights!r}")
    prior = physical_prior(structure)
    folds = blocked_folds(data) if folds is None else folds
    grams = accumulate(lambda chunk: physical_design(structure, prior, chunk), data, folds)
    measured = data.measured
    weights = measured.astype(float)
    if joint_weights == "error":
        weights = weights * torque_weights(data.tau)
    held = np.arange(folds.n_held)
    cv = choose_gamma(prior.consistent, grams, weights, measured, gammas, held=held)
    solution = solve_consistent(prior.consistent, *grams.system(weights)[:2], cv.gamma)
    if joint_weights == "residual":
        residual = grams.rms_error(solution.theta)
        weights = measured / np.maximum(residual, 1e-9 * max(residual.max(), 1e-300))
        cv = choose_gamma(prior.consistent, grams, weights, measured, gammas, held=held)
        solution = solve_consistent(prior.consistent, *grams.system(weights)[:2], cv.gamma, start=solution.theta)
    mapping, names = constants_map(structure, prior)
    found = determination(prior.consistent, grams.system(weights), solution, mapping, names)
    x = structure_constants(structure, prior, solution.theta)
    std = np.zeros(structure.n_unknowns)
    std[structure.constant_indices] = found.std
    return BackboneFit(structure, prior, x, solution.theta, cv.gamma, cv, weights, measured, found, std, grams)


def constants_map(structure: GreyBoxStructure, prior: PhysicalPrior) -> tuple[np.ndarray, list[str]]:
    """(M, names): the structure's constants (constant_indices order) are M theta of the physical parameters;
    base parameters named by the physical parameter they stand for."""
    constant = structure.constant_indices
    rows = np.zeros((len(constant), prior.consistent.n))
    names = []
    p_map = structure.rigid_body.base_map()
    physical = structure.rigid_body.physical_names()
    other = {u: prior.n_physical + i for i, u in enumerate(prior.other)}
    for r, u in enumerate(constant):
        unknown = structure.unknowns[u]
        if unknown.kind == "rigid_body":
            column = structure.rigid_body.columns[unknown.joints[0]]
            rows[r, :prior.n_physical] = p_map[unknown.joints[0]]
            names.append(f"{structure.names[u]} ({physical[column]})")
        else:
            rows[r, other[u]] = 1.0
            names.append(structure.names[u])
    return rows, names
