"""Robust weights: a few bad samples (glitches, dropped packets, transients) must not set the model.

The weight of each equation (sample k, joint j) is Tukey's biweight of its residual under a fit,
w = (1 - (r / (c s_j))^2)^2 for |r| < c s_j and 0 beyond, s_j the joint's robust scale
(1.4826 times the median absolute deviation of its residuals), c = 4.685 (95 % efficiency for
Gaussian noise). Refitting with these weights is one step of iteratively reweighted least squares.
`outlier_weights` applies it to what stands out locally in time, so that the slow error of a model
that is not yet the final one is not taken for outliers.
"""
from __future__ import annotations

import numpy as np

TUKEY_C = 4.685
MAD_TO_STD = 1.4826
LOCAL_WINDOW_S = 0.25  # residuals are compared with their running median over this long
ROBUST_LOSSES = ("tukey", "off")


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


def weight_report(weight: np.ndarray | None) -> dict:
    """How many equations the weights left out (0) and down-weighted (below 1/2), of how many."""
    if weight is None:
        return {"loss": "off"}
    return {"loss": "tukey", "equations": int(weight.size), "left_out": int(np.sum(weight == 0)),
            "down_weighted": int(np.sum(weight < 0.5)),
            "samples_left_out": int(np.sum((weight == 0).any(axis=1)))}


def outlier_weights(residual: np.ndarray, data, window_s: float = LOCAL_WINDOW_S) -> np.ndarray:
    """(K, p) robust weights of the data's residuals (K, p) under some fit: Tukey's biweight of each residual
    minus its running median over window_s within its segment (JointData.segment), so that what stands out
    is local in time (a glitch, a spike, a transient), not the slow error of an imperfect model."""
    from scipy.ndimage import median_filter

    residual = np.asarray(residual, dtype=float)
    local = np.empty_like(residual)
    labels = np.zeros(data.n_samples, int) if data.segment is None else data.segment
    for label in np.unique(labels):
        rows = np.flatnonzero(labels == label)
        dt = float(np.median(np.diff(data.t_s[rows]))) if len(rows) > 1 else 1.0
        size = max(3, int(round(window_s / dt)) | 1) if dt > 0 else 3
        local[rows] = residual[rows] - median_filter(residual[rows], size=(min(size, len(rows) | 1), 1),
                                                     mode="nearest")
    return tukey_weights(local, data.measured)


def with_robust_weights(structure, data):
    """The data with outlier_weights of the residuals under the structure's constants fitted by least squares
    (minimum norm; unweighted), and a note of what they leave out."""
    from dataclasses import replace

    from gfid_moo.identification.least_squares import fit_constants

    measured = data.measured
    prelim = fit_constants(structure, data, joint_weights=measured.astype(float), min_norm=True)
    weight = outlier_weights(data.tau - prelim.predict(data), data)
    report = weight_report(weight)
    note = (f"robust weights (Tukey, residuals against their {LOCAL_WINDOW_S:g} s running median): "
            f"{report['left_out']} of {report['equations']} equations left out "
            f"({report['samples_left_out']} samples), {report['down_weighted']} below 1/2")
    meta = {**data.meta, "notes": data.meta.get("notes", []) + [note], "robust": report}
    return replace(data.with_weight(weight), meta=meta)
