"""Robust weights: a few bad samples (glitches, dropped packets, transients) must not set the model.

The weight of each equation (sample k, joint j) is Tukey's biweight of its residual under a fit,
w = (1 - (r / (c s_j))^2)^2 for |r| < c s_j and 0 beyond, s_j the joint's robust scale
(1.4826 times the median absolute deviation of its residuals), c = 4.685 (95 % efficiency for
Gaussian noise). Refitting with these weights is one step of iteratively reweighted least squares;
the first fit is Huber's M-estimate (convex, so it converges however large the outliers are). The
weights that every fit of an identification uses come from its constants, whose model error (friction
the constants lack, which the FLS terms are to learn) widens the residuals' bulk but leaves no tail:
with loss "reject" they are 0 beyond OUTLIER_C scales and 1 within (outlier_weights), so that the
bulk keeps its full weight and the model error its say; with "tukey", Tukey's biweight at OUTLIER_C
scales (the bulk's larger residuals weighed down too).
"""
from __future__ import annotations

import numpy as np

TUKEY_C = 4.685
MAD_TO_STD = 1.4826
TUKEY_STEPS = 2
OUTLIER_C = 8.0  # with_robust_weights: the constants' model error widens the residuals' bulk, not their tails
HUBER_C = 1.345  # 95 % efficiency for Gaussian noise
HUBER_STEPS = 30
HUBER_TOLERANCE = 1e-3
NORMAL_RCOND = 1e-14  # eigenvalues of the normal equations kept: singular values above 1e-7 of the largest
ROBUST_LOSSES = ("reject", "tukey", "off")


def tukey_weights(residual: np.ndarray, measured: np.ndarray | None = None, c: float = TUKEY_C) -> np.ndarray:
    """(K, p) weights in [0, 1] of residuals (K, p); joints not `measured` (and joints whose residuals do not
    vary) get 1."""
    residual = np.asarray(residual, dtype=float)
    centre = np.median(residual, axis=0)
    scale = MAD_TO_STD * np.median(np.abs(residual - centre), axis=0)
    ok = scale > 0 if measured is None else (scale > 0) & np.asarray(measured, bool)
    u = (residual - centre) / np.where(ok, c * scale, 1.0)
    weight = np.where(np.abs(u) < 1.0, (1.0 - u**2) ** 2, 0.0)
    return np.where(ok[None, :], weight, 1.0)


def outlier_weights(residual: np.ndarray, measured: np.ndarray | None = None, c: float = OUTLIER_C) -> np.ndarray:
    """(K, p) weights: 0 for residuals beyond c robust scales of their joint's median, 1 within."""
    return (tukey_weights(residual, measured, c) > 0).astype(float)


def weight_report(weight: np.ndarray | None, loss: str = "reject") -> dict:
    """How many equations the weights left out (0) and down-weighted (below 1/2), of how many."""
    if weight is None:
        return {"loss": "off"}
    return {"loss": loss, "equations": int(weight.size), "left_out": int(np.sum(weight == 0)),
            "down_weighted": int(np.sum(weight < 0.5)),
            "samples_left_out": int(np.sum((weight == 0).any(axis=1)))}


def huber_weights(residual: np.ndarray, measured: np.ndarray | None = None, c: float = HUBER_C) -> np.ndarray:
    """(K, p) Huber weights min(1, c s_j / |r|) of residuals (K, p), s_j the joint's robust scale."""
    residual = np.asarray(residual, dtype=float)
    scale = MAD_TO_STD * np.median(np.abs(residual - np.median(residual, axis=0)), axis=0)
    ok = scale > 0 if measured is None else (scale > 0) & np.asarray(measured, bool)
    size = np.abs(residual) / np.where(ok, c * scale, 1.0)
    return np.where(ok[None, :], np.minimum(1.0, 1.0 / np.maximum(size, 1e-300)), 1.0)


def with_robust_weights(structure, data, loss: str = "reject"):
    """The data with outlier_weights of the residuals under the structure's constants fitted robustly: Huber's
    M-estimate by iteratively reweighted least squares (convex: it converges from plain least squares however
    large the outliers), then refitted without the outliers. A note says what they leave out."""
    from dataclasses import replace

    from gfid_moo.greybox.regressor import regressor_blocks

    measured = data.measured
    blocks = regressor_blocks(structure, data)[:, :, structure.constant_indices]
    rows = blocks.reshape(-1, blocks.shape[-1])
    scale = np.sqrt(np.mean(rows**2, axis=0))
    rows = rows / np.where(scale > 0, scale, 1.0)
    weight = np.ones_like(data.tau)

    def residual(weight):  # weighted least squares by its normal equations (minimum norm): cheap, to weigh
        w = (weight * measured).reshape(-1)
        values, vectors = np.linalg.eigh(rows.T @ (rows * w[:, None]))
        keep = values > NORMAL_RCOND * values[-1]
        x = vectors[:, keep] @ ((vectors[:, keep].T @ (rows.T @ (w * data.tau.reshape(-1)))) / values[keep])
        return data.tau - (rows @ x).reshape(data.tau.shape)

    for _ in range(HUBER_STEPS):
        new = huber_weights(residual(weight), measured)
        done = np.max(np.abs(new - weight)) < HUBER_TOLERANCE
        weight = new
        if done:
            break
    final = outlier_weights if loss == "reject" else tukey_weights
    for _ in range(TUKEY_STEPS):
        weight = final(residual(weight), measured, OUTLIER_C)
    report = weight_report(weight, loss)
    shape = "0 beyond" if loss == "reject" else "Tukey's biweight at"
    note = (f"robust weights ({shape} {OUTLIER_C:g} scales of the residuals of a Huber fit): {report['left_out']} "
            f"of {report['equations']} equations left out ({report['samples_left_out']} samples), "
            f"{report['down_weighted']} below 1/2")
    meta = {**data.meta, "notes": data.meta.get("notes", []) + [note], "robust": report}
    return replace(data.with_weight(weight), meta=meta)
