"""The rigid-body regressor of a Pinocchio robot: tau = Y(q, dq, ddq) theta, theta linear parameters."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from gfid_moo.robots.robot import Robot, RobotError

INERTIAL_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def rigid_body_column_names(robot: Robot) -> list[str]:
    """Names of the rigid_body_regressor's columns: 10 inertial parameters per body, then Jr_j."""
    bodies = robot.joint_names
    return [f"{b}.{n}" for b in bodies for n in INERTIAL_NAMES] + [f"Jr_{b}" for b in bodies]


def rigid_body_parameters(robot: Robot) -> np.ndarray:
    """The robot's own theta of rigid_body_regressor (body inertial parameters, then armature)."""
    inertial = [robot.model.inertias[j].toDynamicParameters() for j in range(1, robot.model.njoints)]
    return np.concatenate(inertial + [robot.armature])


def rigid_body_regressor(robot: Robot, q, dq, ddq) -> np.ndarray:
    """(K, p, 10 n_bodies + p): Pinocchio's joint-torque regressor with the armature columns diag(ddq)
    (the rotor inertias are not in Pinocchio's regressor), so rnea(q, dq, ddq) = Y theta."""
    q, dq, ddq = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (q, dq, ddq))
    p = robot.n_joints
    if q.ndim != 2 or q.shape[1] != p or dq.shape != q.shape or ddq.shape != q.shape:
        raise RobotError(f"robot {robot.name!r}: q, dq, ddq must have shape (K, {p}), "
                         f"got {q.shape}, {dq.shape}, {ddq.shape}")
    model = robot.model
    data = model.createData()
    n_inertial = 10 * (model.njoints - 1)
    y = np.zeros((len(q), p, n_inertial + p))
    configuration = robot.configuration(q)
    for i in range(len(q)):
        y[i, :, :n_inertial] = pin.computeJointTorqueRegressor(model, data, configuration[i], dq[i], ddq[i])
    diagonal = np.arange(p)
    y[:, diagonal, n_inertial + diagonal] = ddq
    return y
