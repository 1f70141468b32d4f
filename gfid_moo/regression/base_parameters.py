"""The classical baseline: least squares on the base inertial parameters.

What a robotics user would fit instead of the paper's grey-box functions: tau is
linear in the 10 inertial parameters of every body (Pinocchio's
`computeJointTorqueRegressor`, nv x 10 n_bodies), in the reflected rotor
inertias (diag(ddq) columns: the armature is not in Pinocchio's regressor) and
in the viscous frictions (diag(dq) columns, eq. (1)):

    tau = [Y_inertial(q, dq, ddq) | diag(ddq) | diag(dq)] theta.

Many columns are zero or linearly dependent; the fit is that of the rigid_body structure
(gfid_moo.greybox.rigid_body: its structural base columns) with viscous friction, by the constant
model's least squares. With the true model this is exact, so it is the accuracy floor for every
grey-box model.
"""
from __future__ import annotations

import numpy as np

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.rigid_body import independent_columns
from gfid_moo.greybox.structure import RIGID_BODY, load_structure
from gfid_moo.regression.least_squares import ConstantModel, fit_constants
from gfid_moo.robots.regressor import (  # noqa: F401 (INERTIAL_NAMES: part of this module's API)
    INERTIAL_NAMES, rigid_body_column_names, rigid_body_parameters, rigid_body_regressor,
)
from gfid_moo.robots.robot import Robot

DEFAULT_RANK_RTOL = 1e-8


def column_names(robot: Robot) -> list[str]:
    """Names of the full regressor's columns: body inertial parameters, then Jr_j, then f_j."""
    return rigid_body_column_names(robot) + [f"f_{b}" for b in robot.joint_names]


def true_parameters(robot: Robot) -> np.ndarray:
    """The full parameter vector theta of the robot's own model (same order as column_names)."""
    return np.concatenate([rigid_body_parameters(robot), robot.viscous])


def full_regressor(robot: Robot, q, dq, ddq) -> np.ndarray:
    """(K, p, 10 n_bodies + 2 p) regressor with tau = Y theta (theta as true_parameters)."""
    q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
    k, p = q.shape
    if p != robot.n_joints or dq.shape != q.shape or ddq.shape != q.shape:
        raise DataError(f"q, dq, ddq must have shape (K, {robot.n_joints}) for {robot.name!r}, "
                        f"got {q.shape}, {dq.shape}, {ddq.shape}")
    viscous = np.zeros((k, p, p))
    viscous[:, np.arange(p), np.arange(p)] = dq
    return np.concatenate([rigid_body_regressor(robot, q, dq, ddq), viscous], axis=2)


def base_columns(regressor: np.ndarray, rtol: float = DEFAULT_RANK_RTOL) -> np.ndarray:
    """Indices (sorted) of a maximal independent set of columns of the stacked regressor (K, p, n).

    QR with column pivoting of the unit-norm-scaled matrix; a column counts while its
    |R_ii| > rtol * |R_00|.
    """
    a = regressor.reshape(-1, regressor.shape[-1])
    if not np.any(a):
        raise DataError("the regressor is zero: the data do not excite any parameter")
    return independent_columns(a, rtol)


def fit_base_parameters(robot: str, data: JointData) -> ConstantModel:
    """The classical fit: the rigid_body structure of `robot` (a name of gfid_moo.robots.load_robot or a URDF
    path) with viscous friction, its constants by least squares on every sample of `data`, eqs. (7)-(9)."""
    if not isinstance(robot, str):
        raise TypeError(f"robot must be a robot name or URDF path, got {type(robot).__name__}")
    if not isinstance(data, JointData):
        raise TypeError(f"data must be JointData, got {type(data).__name__}")
    structure = load_structure(RIGID_BODY, data.n_joints, robot, ("viscous",))
    return fit_constants(structure, data.with_weight(None))
