"""The block regressor of eqs. (4)-(6): what each unknown multiplies in each torque equation."""
from __future__ import annotations

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.rigid_body import joint_multiplier
from gfid_moo.greybox.structure import GreyBoxStructure
from gfid_moo.errors import UsageError


def multipliers(structure: GreyBoxStructure, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
    """W (K, p, n) with tau = sum_u D_u(q) W[:, :, u], eq. (1).

    With every D_u constant, W is the block matrix A of eq. (6): block l is W[l].
    """
    k, p = dq.shape
    if p != structure.n_joints:
        raise DataError(f"structure {structure.label!r} is for {structure.n_joints} joints, data has {p}")
    w = np.zeros((k, p, structure.n_unknowns))
    base = [u for u, unknown in enumerate(structure.unknowns) if unknown.kind == "rigid_body"]
    if base:
        columns = [structure.unknowns[u].joints[0] for u in base]
        w[:, :, base] = structure.rigid_body.multipliers(q, dq, ddq)[:, :, columns]
    for u, unknown in enumerate(structure.unknowns):
        j = unknown.joints
        if unknown.kind == "inertia":
            w[:, j[0], u] = ddq[:, j[1]]
            if j[0] != j[1]:
                w[:, j[1], u] = ddq[:, j[0]]
        elif unknown.kind == "velocity":
            w[:, j[0], u] = dq[:, j[1]] * dq[:, j[2]]
        elif unknown.kind in ("offset", "coulomb", "viscous"):
            w[:, j[0], u] = joint_multiplier(unknown.kind, dq[:, j[0]])
    return w


def gradient_multipliers(structure: GreyBoxStructure, dq: np.ndarray) -> np.ndarray:
    """V (K, p, n, p): tau += sum_u grad_q D_u(q) . V[:, :, u, :] (zero unless velocity_terms = christoffel).

    For an inertia function H_ab(q): C qd = Hdot qd - 1/2 grad_q(qd' H qd) (Christoffel symbols of H).
    """
    k, p = dq.shape
    v = np.zeros((k, p, structure.n_unknowns, p))
    if structure.velocity_terms != "christoffel":
        return v
    for u, unknown in enumerate(structure.unknowns):
        if unknown.kind != "inertia":
            continue
        a, b = unknown.joints
        v[:, a, u, :] += dq * dq[:, b:b + 1]
        if a != b:
            v[:, b, u, :] += dq * dq[:, a:a + 1]
        quadratic = (1.0 if a == b else 2.0) * dq[:, a] * dq[:, b]
        v[:, np.arange(p), u, np.arange(p)] -= 0.5 * quadratic[:, None]
    return v


def check_enough_rows(structure: GreyBoxStructure, data: JointData) -> None:
    """DataError naming the data's source unless its K*p equations can determine the n unknowns."""
    k, p, n = data.n_samples, data.n_joints, structure.n_unknowns
    if k * p < n:
        raise DataError(f"{data.source}: {k} samples x {p} joints give K*p = {k * p} equations, fewer than the "
                        f"{n} unknowns of structure {structure.label!r}")


def regressor_blocks(structure: GreyBoxStructure, data: JointData) -> np.ndarray:
    """A as K blocks of shape (p, n), eq. (6)."""
    return multipliers(structure, data.q, data.dq, data.ddq)


def torques(structure: GreyBoxStructure, data: JointData, x) -> np.ndarray:
    """tau (K, p) of the constant model x of eq. (5)."""
    x = np.asarray(x, dtype=float)
    if x.shape != (structure.n_unknowns,):
        raise UsageError(f"x must have shape ({structure.n_unknowns},) for {structure.label!r}, got {x.shape}")
    return regressor_blocks(structure, data) @ x
