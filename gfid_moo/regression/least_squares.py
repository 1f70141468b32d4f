"""The constant model: every unknown of eq. (5) as a constant, by SVD least squares."""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pandas as pd

from gfid_moo.data.joint_data import DataError, JointData
from gfid_moo.greybox.regressor import check_enough_rows, regressor_blocks
from gfid_moo.greybox.structure import GreyBoxStructure
from gfid_moo.errors import UsageError

CHUNK_SAMPLES = 8192


@dataclass(frozen=True)
class ConstantModel:
    """Least-squares constants x_ of eq. (5) with their diagnostics."""

    structure: GreyBoxStructure
    x_: np.ndarray
    std_: np.ndarray
    cond_: float
    cond_unscaled_: float
    singular_values_: np.ndarray
    column_scale_: np.ndarray
    rank_: int
    n_samples_: int
    residual_rms_: np.ndarray

    def predict(self, data: JointData) -> np.ndarray:
        return regressor_blocks(self.structure, data) @ self.x_

    def table(self) -> pd.DataFrame:
        with np.errstate(divide="ignore", invalid="ignore"):
            relative = np.abs(self.std_ / self.x_)
        return pd.DataFrame(
            {"value": self.x_, "std": self.std_, "rel_std": relative},
            index=pd.Index(self.structure.names, name="unknown"),
        )


def singular_values(a: np.ndarray) -> np.ndarray:
    return np.linalg.svd(a, compute_uv=False)


def condition_number(s: np.ndarray) -> float:
    """eq. (8): sigma_1 / sigma_n (inf when sigma_n is zero)."""
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def column_rms(blocks: np.ndarray) -> np.ndarray:
    """RMS of each column of the stacked matrix over all K*p rows, shape (n,)."""
    return np.sqrt(np.einsum("kpn,kpn->n", blocks, blocks) / (blocks.shape[0] * blocks.shape[1]))


def relative_rms_error(predicted, measured) -> np.ndarray:
    """rms(e_j) / rms(tau_j) per joint: (..., p) for predicted (..., K, p), measured (K, p)."""
    predicted, measured = np.asarray(predicted), np.asarray(measured)
    return np.sqrt(np.mean((predicted - measured) ** 2, axis=-2) / np.mean(measured**2, axis=0))


def joint_weights(tau: np.ndarray, scale: str = "rms") -> np.ndarray:
    """(p,) weights 1 / each joint's scale of tau (K, p): rms(tau_j) ("rms"; of residuals: the weighted least
    squares of robot identification) or sqrt(max |tau_j|) ("max": eq. (11)); at most 1e6 times apart."""
    size = np.sqrt(np.mean(tau**2, axis=0)) if scale == "rms" else np.sqrt(np.abs(tau).max(axis=0))
    if not size.max() > 0:
        return np.ones(tau.shape[1])
    return 1.0 / np.maximum(size, 1e-6 * size.max())


def triangular_factor(chunks, scale: np.ndarray):
    """R and Q^T b of the stacked, column-scaled system given in chunks (blocks (k, p, n), targets (k, p)),
    one chunk at a time (TSQR): memory of one chunk and R, whatever the number of samples."""
    n = len(scale)
    r = np.zeros((0, n))
    qtb = np.zeros(0)
    for blocks, targets in chunks:
        q, r = np.linalg.qr(np.vstack([r, blocks.reshape(-1, n) / scale]))
        qtb = q.T @ np.concatenate([qtb, targets.reshape(-1)])
    return r, qtb


def sample_chunks(blocks: np.ndarray, targets: np.ndarray, size: int = CHUNK_SAMPLES):
    """(blocks, targets) of `size` samples at a time, for triangular_factor."""
    for start in range(0, blocks.shape[0], size):
        yield blocks[start:start + size], targets[start:start + size]


class BlockSolution(NamedTuple):
    x: np.ndarray
    std: np.ndarray
    singular_values: np.ndarray
    right_vectors: np.ndarray
    scale: np.ndarray
    rank: int
    residual: np.ndarray


def solve_blocks(blocks: np.ndarray, targets: np.ndarray, scale_columns: bool = True, rcond: float = 1e-10):
    """x minimising ||A x - b|| by eq. (9), x = V S^+ U^T b, on columns scaled to unit RMS.

    Singular values and right vectors are those of the scaled A; std from the residual variance.
    """
    k, p, n = blocks.shape
    if k * p < n:
        raise DataError(f"{k} samples x {p} joints = {k * p} equations for {n} unknowns: need at least {n}")
    rms = column_rms(blocks)
    scale = np.where(rms > 0, rms, 1.0) if scale_columns else np.ones(n)
    r, qtb = triangular_factor(sample_chunks(blocks, targets), scale)
    u, s, vt = np.linalg.svd(r, full_matrices=False)
    keep = s > rcond * s[0]
    s_inv = np.where(keep, 1.0 / np.where(keep, s, 1.0), 0.0)
    x = vt.T @ (s_inv * (u.T @ qtb)) / scale
    residual = targets - blocks @ x
    rank = int(keep.sum())
    sigma2 = float(np.sum(residual**2)) / max(k * p - rank, 1)
    std = np.sqrt(sigma2 * np.sum((vt.T * s_inv) ** 2, axis=1)) / scale
    return BlockSolution(x, std, s, vt, scale, rank, residual)


def fit_constants(
    structure: GreyBoxStructure, data: JointData, scale_columns: bool = True, rcond: float = 1e-10,
    blocks: np.ndarray | None = None, joint_weights: np.ndarray | None = None, min_norm: bool = False,
) -> ConstantModel:
    """The constant model of section 4 by eqs. (7)-(9), with the condition number of eq. (8); `blocks`:
    regressor_blocks(structure, data) when the caller has them already; joint_weights (p,) multiply each
    joint's equations (weighted least squares; None: the paper's plain least squares). Data that cannot
    separate the unknowns are refused, unless min_norm: then the minimum-norm solution (eq. 9 on the
    rank's singular values) is returned, its rank_ below the number of constants."""
    check_enough_rows(structure, data)
    constant = structure.constant_indices  # FLS-only unknowns are zero in the constant model
    blocks = (regressor_blocks(structure, data) if blocks is None else blocks)[:, :, constant]
    weights = np.ones(data.n_joints) if joint_weights is None else np.asarray(joint_weights, dtype=float)
    if weights.shape != (data.n_joints,) or not (np.isfinite(weights).all() and (weights >= 0).all()
                                                 and (weights > 0).any()):
        raise UsageError(f"joint_weights must be {data.n_joints} numbers >= 0, not all 0, got {joint_weights!r}")
    rows = np.broadcast_to(weights, data.tau.shape)
    if data.weight is not None:  # each equation's weight (robust weights): rows times its square root
        rows = rows * np.sqrt(data.weight)
    if joint_weights is not None or data.weight is not None:
        blocks = blocks * rows[:, :, None]
    solution = solve_blocks(blocks, data.tau * rows, scale_columns, rcond)
    if solution.rank < len(constant) and not min_norm:
        null = np.abs(solution.right_vectors[solution.rank:]).max(axis=0)
        involved = [structure.names[constant[i]] for i in np.flatnonzero(null > 1e-6)]
        raise DataError(
            f"{data.source}: the data cannot separate the unknowns {involved} of structure "
            f"{structure.label!r} (regressor rank {solution.rank} < {len(constant)})"
        )
    s_unscaled = singular_values(triangular_factor(sample_chunks(blocks, data.tau), np.ones(len(constant)))[0])
    x, std, scale = (np.zeros(structure.n_unknowns) for _ in range(3))
    x[constant], std[constant], scale[constant] = solution.x, solution.std, solution.scale
    solution = solution._replace(x=x, std=std, scale=scale)
    return ConstantModel(
        structure=structure, x_=solution.x, std_=solution.std, cond_=condition_number(solution.singular_values),
        cond_unscaled_=condition_number(s_unscaled), singular_values_=solution.singular_values,
        column_scale_=solution.scale, rank_=solution.rank, n_samples_=data.n_samples,
        residual_rms_=np.where(weights > 0, np.sqrt(np.mean((solution.residual / np.where(rows > 0, rows, 1.0))
                                                            ** 2 * (rows > 0), axis=0)), np.nan),
    )


def fit_constants_weighted(structure: GreyBoxStructure, data: JointData, plain: ConstantModel | None = None,
                           min_norm: bool = False) -> ConstantModel:
    """The weighted least squares of robot identification: each joint's equations divided by its RMS residual
    under the plain fit (`plain`, or fitted here), then fitted again (joints without a measurement: weight 0)."""
    blocks = regressor_blocks(structure, data)  # built once for both fits
    measured = data.measured.astype(float)
    plain = fit_constants(structure, data, blocks=blocks, joint_weights=measured, min_norm=min_norm) \
        if plain is None else plain
    residual = data.tau - blocks @ plain.x_
    return fit_constants(structure, data, blocks=blocks, joint_weights=joint_weights(residual) * measured,
                         min_norm=min_norm)
