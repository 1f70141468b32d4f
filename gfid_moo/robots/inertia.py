"""Physical consistency of a link's 10 inertial parameters, through its pseudo-inertia matrix.

theta = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz), Pinocchio's order
(`Inertia.toDynamicParameters`), I about the body frame's origin. The pseudo-inertia
J = [[Sigma, h], [h', m]], Sigma = tr(I)/2 1 - I, h = m c, is linear in theta; the parameters are
those of a real body (a density distribution) iff J is positive semidefinite (Wensing, Kim and
Slotine 2017), so J > 0 is the consistency condition used here.
"""
from __future__ import annotations

import numpy as np

N_INERTIAL = 10


def _inertia_matrix(i6: np.ndarray) -> np.ndarray:
    """(..., 3, 3) symmetric matrices of (..., 6) entries (xx, xy, yy, xz, yz, zz)."""
    xx, xy, yy, xz, yz, zz = np.moveaxis(np.asarray(i6, dtype=float), -1, 0)
    return np.stack([np.stack([xx, xy, xz], -1), np.stack([xy, yy, yz], -1), np.stack([xz, yz, zz], -1)], -2)


def pseudo_inertia(theta: np.ndarray) -> np.ndarray:
    """(..., 4, 4) pseudo-inertia matrices of (..., 10) inertial parameters."""
    theta = np.asarray(theta, dtype=float)
    inertia = _inertia_matrix(theta[..., 4:10])
    trace = np.trace(inertia, axis1=-2, axis2=-1)
    sigma = 0.5 * trace[..., None, None] * np.eye(3) - inertia
    j = np.zeros(theta.shape[:-1] + (4, 4))
    j[..., :3, :3] = sigma
    j[..., :3, 3] = theta[..., 1:4]
    j[..., 3, :3] = theta[..., 1:4]
    j[..., 3, 3] = theta[..., 0]
    return j


# J = sum_k theta_k PSEUDO_BASIS[k]: the pseudo-inertia is linear in the parameters
PSEUDO_BASIS = pseudo_inertia(np.eye(N_INERTIAL))


def parameters_of(mass: float, com: np.ndarray, inertia_com: np.ndarray) -> np.ndarray:
    """(10,) parameters of a body of mass m, centre of mass c and rotational inertia (3, 3) about c."""
    com = np.asarray(com, dtype=float)
    origin = inertia_com + mass * (com @ com * np.eye(3) - np.outer(com, com))  # parallel axes
    return np.array([mass, *(mass * com), origin[0, 0], origin[0, 1], origin[1, 1], origin[0, 2], origin[1, 2],
                     origin[2, 2]])


def is_consistent(theta: np.ndarray, rtol: float = 0.0) -> np.ndarray:
    """(...,) True where the pseudo-inertia is positive definite (smallest eigenvalue > rtol * largest)."""
    eig = np.linalg.eigvalsh(pseudo_inertia(theta))
    return eig[..., 0] > rtol * np.abs(eig[..., -1])


def nearest_consistent(theta: np.ndarray, mass_floor: float, moment_floor: float) -> np.ndarray:
    """(10,) parameters of a real body near `theta`: the mass at least mass_floor [kg], the centre of mass
    kept, and the second moments about it (eigenvalues of Sigma_c = tr(I_c)/2 1 - I_c) at least
    moment_floor [kg m^2]; a body already consistent with those margins is returned as it is."""
    theta = np.asarray(theta, dtype=float)
    mass = max(float(theta[0]), mass_floor)
    com = theta[1:4] / theta[0] if theta[0] > 0 else np.zeros(3)
    shift = mass * (com @ com * np.eye(3) - np.outer(com, com))
    inertia_com = _inertia_matrix(theta[4:10]) - (theta[0] if theta[0] > 0 else 0.0) / mass * shift
    sigma = 0.5 * np.trace(inertia_com) * np.eye(3) - inertia_com
    values, vectors = np.linalg.eigh(sigma)
    if mass == theta[0] and values[0] >= moment_floor:
        return theta.copy()
    sigma = vectors @ np.diag(np.maximum(values, moment_floor)) @ vectors.T
    return parameters_of(mass, com, np.trace(sigma) * np.eye(3) - sigma)
