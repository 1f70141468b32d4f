"""The classical baseline: least squares on the base inertial parameters.

What a robotics user would fit instead of the paper's grey-box functions: tau is
linear in the 10 inertial parameters of every body (Pinocchio's
`computeJointTorqueRegressor`, nv x 10 n_bodies), in the reflected rotor
inertias (diag(ddq) columns: the armature is not in Pinocchio's regressor) and
in the viscous frictions (diag(dq) columns, eq. (1)):

    tau = [Y_inertial(q, dq, ddq) | diag(ddq) | diag(dq)] theta.

Many columns are zero or linearly dependent; the base columns are chosen by QR
with column pivoting on a random subset of the samples (columns scaled to unit
norm, rank with a relative tolerance), and theta restricted to them is found by
least squares over all samples (chunked QR, like eq. (7)). With the true model
this is exact, so it is the accuracy floor for every grey-box model.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_triangular

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.rigid_body import independent_columns
from gfid_moo.regression.least_squares import condition_number, triangular_factor
from gfid_moo.robots.regressor import (  # noqa: F401 (INERTIAL_NAMES: part of this module's API)
    INERTIAL_NAMES, rigid_body_column_names, rigid_body_parameters, rigid_body_regressor,
)
from gfid_moo.robots.robot import Robot

DEFAULT_RANK_RTOL = 1e-8
DEFAULT_SELECTION_SAMPLES = 2000
CHUNK_SAMPLES = 4096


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


@dataclass(frozen=True, eq=False)
class BaseParameterModel:
    """Least-squares base parameters x_ on the regressor columns columns_ (names in names_)."""

    robot: Robot
    columns_: np.ndarray
    names_: list
    x_: np.ndarray
    rank_: int
    n_columns_: int
    cond_: float
    residual_rms_: np.ndarray
    n_samples_: int

    def predict(self, data: JointData) -> np.ndarray:
        """(K, p) torques [N m | N] along `data`'s q, dq, ddq."""
        _check_data(self.robot, data)
        out = np.empty_like(data.q)
        for start in range(0, data.n_samples, CHUNK_SAMPLES):
            rows = slice(start, start + CHUNK_SAMPLES)
            y = full_regressor(self.robot, data.q[rows], data.dq[rows], data.ddq[rows])
            out[rows] = y[:, :, self.columns_] @ self.x_
        return out


def _check_data(robot: Robot, data: JointData) -> None:
    if not isinstance(data, JointData):
        raise TypeError(f"data must be JointData, got {type(data).__name__}")
    if data.n_joints != robot.n_joints:
        raise DataError(f"{data.source}: {data.n_joints} joints, robot {robot.name!r} has {robot.n_joints}")


def fit_base_parameters(robot: Robot, data: JointData, *, rtol: float = DEFAULT_RANK_RTOL,
                        selection_samples: int = DEFAULT_SELECTION_SAMPLES, seed: int = 0) -> BaseParameterModel:
    """Base columns by pivoted QR on `selection_samples` random samples (Generator(seed)), then LSQ on all."""
    if not isinstance(robot, Robot):
        raise TypeError(f"robot must be a gfid_moo.robots.Robot, got {type(robot).__name__}")
    _check_data(robot, data)
    rng = np.random.default_rng(seed)
    k = data.n_samples
    subset = np.sort(rng.choice(k, size=min(k, int(selection_samples)), replace=False))
    sample = full_regressor(robot, data.q[subset], data.dq[subset], data.ddq[subset])
    columns = base_columns(sample, rtol)
    n = len(columns)
    if k * robot.n_joints < n:
        raise DataError(f"{data.source}: {k * robot.n_joints} equations for {n} base parameters")
    scale = np.linalg.norm(sample[:, :, columns].reshape(-1, n), axis=0) / np.sqrt(sample.shape[0])

    def chunks():  # the regressor of CHUNK_SAMPLES samples at a time: memory independent of K
        for start in range(0, k, CHUNK_SAMPLES):
            rows = slice(start, start + CHUNK_SAMPLES)
            yield full_regressor(robot, data.q[rows], data.dq[rows], data.ddq[rows])[:, :, columns], data.tau[rows]

    r, qtb = triangular_factor(chunks(), scale)
    x = solve_triangular(r, qtb) / scale
    s = np.linalg.svd(r, compute_uv=False)
    model = BaseParameterModel(
        robot=robot, columns_=columns, names_=[column_names(robot)[c] for c in columns], x_=x, rank_=n,
        n_columns_=sample.shape[2], cond_=condition_number(s), residual_rms_=np.zeros(robot.n_joints),
        n_samples_=k,
    )
    residual = data.tau - model.predict(data)
    object.__setattr__(model, "residual_rms_", np.sqrt(np.mean(residual**2, axis=0)))
    return model


